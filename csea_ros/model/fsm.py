"""Brake finite state machine of section 6.3 (Figure 6.3, Eq 6.33, 6.34).

State 1 (stance): brake on, impedance control off (u = 0).  State 2 (first half of swing, knee
flexing): brake off, low damping.  State 3 (after full flexion): brake off, higher damping.

Trigger sets (``FsmParams.trigger``):

* ``reference`` (thesis simulation): heel strike (rising edge of ground contact) -> 1; a rise of
  theta_a,d (velocity above ``rise_velocity_rad_per_s``, no earlier than
  ``min_stance_fraction`` of a cycle after heel strike) -> 2; theta_a,d velocity < 0 -> 3.
  The thesis warns that these ignore the real knee; the safety layer must watch the knee.
* ``cycle_time`` (thesis test bench, section 7.5): 0-50 % -> 1, 50-75 % -> 2, 75-100 % -> 3.
* ``off``: state 2 throughout, brake never used (the Table 7.3 experiments).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

from .params import FsmParams


class FsmState(IntEnum):
    NONE = 0
    STANCE = 1
    SWING_FLEXION = 2
    SWING_EXTENSION = 3


@dataclass
class BrakeStateMachine:
    params: FsmParams
    state: FsmState = FsmState.NONE
    _last_contact: bool = False
    _stance_start_s: float = -math.inf
    transitions: int = 0

    def reset(self, state: FsmState = FsmState.NONE) -> None:
        self.state = state
        self._last_contact = False
        self._stance_start_s = -math.inf
        self.transitions = 0

    def update(self, t_s: float, progress: float, cycle_period_s: float,
               actuator_velocity_d: float, ground_contact: bool) -> FsmState:
        """Advance the FSM with the inputs of one control period and return the state."""
        p = self.params
        new = self.state
        if p.trigger == 'off':
            new = FsmState.SWING_FLEXION
        elif p.trigger == 'cycle_time':
            if progress < p.stance_end_fraction:
                new = FsmState.STANCE
            elif progress < p.swing_extension_fraction:
                new = FsmState.SWING_FLEXION
            else:
                new = FsmState.SWING_EXTENSION
        else:
            heel_strike = ground_contact and not self._last_contact
            if heel_strike or (self.state == FsmState.NONE and ground_contact):
                new = FsmState.STANCE
                self._stance_start_s = t_s
            elif self.state == FsmState.STANCE:
                guard = p.min_stance_fraction * (cycle_period_s if math.isfinite(cycle_period_s)
                                                 else 0.0)
                if (t_s - self._stance_start_s >= guard
                        and actuator_velocity_d > p.rise_velocity_rad_per_s):
                    new = FsmState.SWING_FLEXION
            elif self.state == FsmState.SWING_FLEXION:
                if actuator_velocity_d < 0.0:
                    new = FsmState.SWING_EXTENSION
            elif self.state == FsmState.NONE:
                new = FsmState.SWING_FLEXION
        self._last_contact = ground_contact
        if new != self.state:
            self.transitions += 1
            self.state = new
        return self.state
