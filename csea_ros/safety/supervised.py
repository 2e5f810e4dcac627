"""The controller under the supervisor: one period of :class:`ImpedanceController` with the
supervisor's check and reaction, the same for the in-process loop, the controller node and the
fault suite.

Order within a period: the reaction latched so far sets the controller's mode (NO_BRAKE: stance
held by impedance; CURRENT_LIMITED: the torque limit lowered); the controller steps (a lock the
FSM commands asks the supervisor first); the supervisor checks this period's signals; a PASSIVE
reaction replaces this period's law by none (the device's passive fallback).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from ..model.control import ControlOutput, ImpedanceController, Measurement, ReferencePoint
from ..model.trajectory import GridSamples
from .faults import Fault, Reaction
from .supervisor import Supervisor, SupervisorInput


@dataclass
class SupervisedOutput:
    out: ControlOutput | None  # None: no finite measurement has come yet
    reaction: Reaction
    passive: bool  # send no law: the device goes passive


class SupervisedController:
    def __init__(self, controller: ImpedanceController, supervisor: Supervisor) -> None:
        self.controller = controller
        self.supervisor = supervisor
        controller.lock_guard = supervisor.check_brake_lock
        self._input = SupervisorInput(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, False)
        self._last: ControlOutput | None = None
        self.apply_reaction()

    def apply_reaction(self) -> Reaction:
        """The latched faults' reaction onto the controller's mode."""
        reaction = self.supervisor.reaction
        self.controller.brake_allowed = reaction < Reaction.NO_BRAKE
        self.controller.torque_limit_override = self.supervisor.torque_limit_nm
        return reaction

    def step(self, t_s: float, meas: Measurement, ref: ReferencePoint, ground_contact: bool,
             ahead: GridSamples | None = None, t_ns: int = 0) -> SupervisedOutput:
        if not (math.isfinite(meas.actuator_angle) and math.isfinite(meas.actuator_velocity)
                and math.isfinite(meas.knee_angle)):
            # never into the controller (its filters would keep the NaN): latched, passive
            self.supervisor.latch(Fault.BAD_INPUT, 'measurement not finite', t_s)
            return SupervisedOutput(self._last, self.apply_reaction(), True)
        self.supervisor.clear_cause(Fault.BAD_INPUT)
        controlling = self.apply_reaction() < Reaction.PASSIVE
        out = self.controller.step(t_s, meas, ref, ground_contact, ahead, t_ns)
        self._last = out
        x = self._input
        x.t_s = t_s
        x.knee_angle = meas.knee_angle
        x.actuator_angle = meas.actuator_angle
        x.actuator_velocity = meas.actuator_velocity
        x.spring_torque = out.spring_torque_estimate
        x.torque_command = out.torque_nm
        x.actuator_error = out.actuator_error
        x.brake_holding = out.brake_engage
        x.controlling = controlling
        reaction = self.supervisor.check(x)
        self.apply_reaction()
        return SupervisedOutput(out, reaction, reaction >= Reaction.PASSIVE)
