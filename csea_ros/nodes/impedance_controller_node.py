"""``impedance_controller``: brake FSM (section 6.3), impedance law (Eq 6.3, 6.19), friction
compensation (Eq 7.3) and torque limit, around :class:`csea_ros.model.control.ImpedanceController`;
it sends the law for the device to evaluate (:mod:`csea_ros.model.device_law`), not a torque.

    ros2 run csea_ros impedance_controller --ros-args --params-file \
        config/nodes/impedance_controller.yaml

Topics, QoS, faults and safe state, parameters: ``docs/nodes/impedance_controller.md``.
"""
from __future__ import annotations

import math
import time
from typing import Any

import numpy as np
from csea_msgs.msg import (
    ActuatorCommand,
    ControllerState,
    GroundContact,
    KneeReference,
    KneeReferenceTrajectory,
)
from csea_msgs.srv import ResetFault
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import ParameterDescriptor, ParameterType
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool

from ..model.control import ControlOutput, ImpedanceController, Measurement, ReferencePoint
from ..model.electrical import power_series
from ..model.fsm import FsmState
from ..model.latency import is_stale, sample_age_s
from ..model.params import ParameterError, SystemParams, system_from_mapping
from ..model.trajectory import ReferenceBuffer
from ..safety.faults import Fault, Reaction
from ..safety.supervised import SupervisedController
from ..safety.supervisor import Supervisor
from .common import (
    LOCKSTEP_DEPTH,
    REALTIME_DEPTH,
    Component,
    ModelParameters,
    ReadyMarker,
    StampMatcher,
    declare_realtime_priority,
    latest_only,
    reliable,
    set_stamp,
    stamp_ns,
    system_specs,
    unflatten,
)
from .law_msgs import clear_law, fill_command, segment_from_message

NODE_NAME = 'impedance_controller'
_SETTABLE_PREFIXES = ('params.controller.swing_flexion.', 'params.controller.swing_extension.',
                      'params.controller.fsm.')
_SETTABLE = {'params.controller.friction_compensation',
             'params.controller.friction_compensation_velocity',
             'params.controller.max_state_age_s'}
FAULT_BRAKE_POLICIES = ('release', 'engage', 'hold')
REFERENCE_ECHO_NS = 10_000_000  # real time: the sample used goes out at 100 Hz


def runtime_settable(name: str) -> bool:
    """Whether the parameter ``name`` may be changed while the node runs."""
    return name in _SETTABLE or name.startswith(_SETTABLE_PREFIXES)


def reference_message(msg: KneeReference, rp: ReferencePoint, contact_expected: bool) -> None:
    """Fill a KneeReference with the sample the controller used (header is the caller's)."""
    msg.knee_angle, msg.knee_velocity, msg.knee_acceleration = rp.knee
    msg.knee_torque, msg.knee_torque_rate, msg.knee_torque_accel = rp.torque
    msg.actuator_angle, msg.actuator_velocity, msg.actuator_acceleration = rp.actuator
    msg.progress = rp.progress
    msg.cycle_period_s = rp.cycle_period_s if math.isfinite(rp.cycle_period_s) else 0.0
    msg.ground_contact_expected = bool(contact_expected)


STATUS_PREFIX = 'status: '


def format_status(t_ns: int, fsm_state: int, knee_error_max_rad: float,
                  actuator_error_max_rad: float, fault_code: int) -> str:
    """The status log line (parsed by csea-run's progress display, cli/progress.py)."""
    return (f'{STATUS_PREFIX}t={t_ns * 1e-9:.3f} fsm={int(fsm_state)} '
            f'knee_error_max_deg={math.degrees(knee_error_max_rad):.3f} '
            f'actuator_error_max_deg={math.degrees(actuator_error_max_rad):.3f} '
            f'fault={int(fault_code)}')


class ImpedanceControllerNode(Node):
    """The ``impedance_controller`` node (``docs/nodes/impedance_controller.md``)."""
    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self.realtime_priority = declare_realtime_priority(self)
        self.declare_parameter('lockstep', True, ParameterDescriptor(
            description='true: step on matching stamps (deterministic); false: real time',
            type=ParameterType.PARAMETER_BOOL, read_only=True))
        self.declare_parameter('fault_brake', 'release', ParameterDescriptor(
            description='brake in the safe state: release (fail-safe, = power loss), engage, '
            'hold (last commanded)', type=ParameterType.PARAMETER_STRING, read_only=True,
            additional_constraints='one of: release, engage, hold'))
        self.declare_parameter('max_contact_age_s', 0.1, ParameterDescriptor(
            description='real time: a ground_contact older than this (s) is stale.  The plant '
            'publishes contact on change plus a heartbeat (sim_plant: 20 ms), not every period',
            type=ParameterType.PARAMETER_DOUBLE, read_only=True))
        self.declare_parameter('status_period_s', 1.0, ParameterDescriptor(
            description='wall-clock seconds between status log lines (sim time, FSM state, '
            'the worst errors so far, fault code; csea-run shows them); 0 = none',
            type=ParameterType.PARAMETER_DOUBLE, read_only=True))
        self.lockstep = bool(self.get_parameter('lockstep').value)
        self.status_period_s = float(self.get_parameter('status_period_s').value)
        if not (math.isfinite(self.status_period_s) and self.status_period_s >= 0):
            raise ParameterError(f'status_period_s: must be a finite number >= 0, got '
                                 f'{self.status_period_s!r}')
        self._next_status = 0.0
        self._worst_knee_rad = 0.0
        self._worst_actuator_rad = 0.0
        self.max_contact_age = float(self.get_parameter('max_contact_age_s').value)
        if not (math.isfinite(self.max_contact_age) and self.max_contact_age > 0):
            raise ParameterError(f'max_contact_age_s: must be a finite number > 0, got '
                                 f'{self.max_contact_age!r}')
        self._system_time = not bool(self.get_parameter('use_sim_time').value)
        self._names: list[str] | None = None
        self._name_index = (0, 1)
        self.fault_brake = str(self.get_parameter('fault_brake').value)
        if self.fault_brake not in FAULT_BRAKE_POLICIES:
            raise ParameterError(f'fault_brake: expected one of {FAULT_BRAKE_POLICIES}, got '
                                 f'{self.fault_brake!r}')
        self.specs = system_specs()
        self.params = ModelParameters(self, self.specs, lambda n: not runtime_settable(n),
                                      self._build, self._apply)
        self.system: SystemParams = self.params.model
        self.controller = ImpedanceController(self.system)
        self.supervisor = Supervisor(self.system)
        self.supervised = SupervisedController(self.controller, self.supervisor)
        self.supervisor.check_brake_slip = self.lockstep
        self._stale_limit_s = self.system.safety.stale_input_limit_s
        self._ref_missing_since: int | None = None
        self._last_state_arrival: float | None = None
        self._latched_seen: tuple[int, ...] = ()
        self._limits()
        self.last_brake = False
        self.estop = False
        self.latest_state: JointState | None = None
        self.latest_contact: GroundContact | None = None
        self.buffer = ReferenceBuffer()
        self.matcher = StampMatcher(('joint_states', 'ground_contact'))
        self.answered: dict[int, tuple[ActuatorCommand, ControllerState]] = {}
        self.last_stepped_ns = -1
        # outputs built once and refilled (publish serialises synchronously)
        self._cmd_msg = ActuatorCommand()
        self._state_msg = ControllerState()
        self._safe_state_msg = ControllerState()
        self._ref_msg = KneeReference()
        self._next_echo_ns = 0
        self._skipped_stale = 0
        self.last_output_ns = 0
        qos_in = reliable(LOCKSTEP_DEPTH) if self.lockstep else latest_only()
        depth = LOCKSTEP_DEPTH if self.lockstep else REALTIME_DEPTH
        self.pub_cmd = self.create_publisher(ActuatorCommand, 'actuator_command', reliable(depth))
        self.pub_state = self.create_publisher(ControllerState, 'controller_state',
                                               reliable(depth))
        self.pub_ref = self.create_publisher(KneeReference, 'reference', reliable(depth))
        subs = {
            'joint_states': self.create_subscription(JointState, 'joint_states', self._on_state,
                                                     qos_in),
            'reference_trajectory': self.create_subscription(
                KneeReferenceTrajectory, 'reference_trajectory', self._on_reference,
                reliable(LOCKSTEP_DEPTH if self.lockstep else 10)),
            'ground_contact': self.create_subscription(GroundContact, 'ground_contact',
                                                       self._on_contact, qos_in)}
        self.ready = ReadyMarker(self, {'actuator_command': self.pub_cmd,
                                        'controller_state': self.pub_state,
                                        'reference': self.pub_ref}, subs)
        self.create_subscription(Bool, 'estop', self._on_estop, reliable(10))
        self.create_service(ResetFault, '~/reset_fault', self._on_reset)
        self.pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics', reliable(10))
        self._diag_stamp_ns = 0
        if not self.lockstep:  # lockstep: on change only, stamped with the sample (repeatable)
            self.create_timer(1.0, self._publish_diagnostics,
                              clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.watchdog = None
        if not self.lockstep:
            self.watchdog = self.create_timer(self.max_state_age, self._on_watchdog,
                                              clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(f'impedance controller at {self.system.controller.rate_hz:g} Hz, '
                               f'{"lockstep" if self.lockstep else "real time"}, fault brake '
                               f'{self.fault_brake}')

    # -- parameters ---------------------------------------------------------------------------
    def _build(self, values: dict[str, Any]) -> SystemParams:
        return system_from_mapping(unflatten(values, self.specs, 'params'))

    def _apply(self, system: SystemParams, _changed: dict[str, Any]) -> None:
        """New gains / FSM triggers; FSM state and filter states carry over."""
        old = self.controller
        new = ImpedanceController(system)
        new.fsm.state = old.fsm.state
        new.fsm._last_contact = old.fsm._last_contact
        new.fsm._stance_start_s = old.fsm._stance_start_s
        new.fsm.transitions = old.fsm.transitions
        for f_new, f_old in ((new.velocity_filter, old.velocity_filter),
                             (new.spring_filter, old.spring_filter)):
            f_new.y, f_new.initialised = f_old.y, f_old.initialised
        # the passivity tank and the applied gains carry over: a gain change is blended in and
        # paid from the tank like an FSM switch
        new.tank = old.tank
        new.blend.tank = old.tank
        new.blend.stiffness, new.blend.damping = old.blend.stiffness, old.blend.damping
        self.system = system
        self.controller = new
        self.supervised = SupervisedController(new, self.supervisor)
        self._limits()

    def _limits(self) -> None:
        c = self.system.controller
        self.max_state_age = c.max_state_age_s
        # real time: law knots over the horizon (lockstep: knot 0, evaluated at age 0)
        self.knots_ahead = 0 if self.lockstep else c.command_knots_ahead

    # -- inputs -------------------------------------------------------------------------------
    def _on_estop(self, msg: Bool) -> None:
        self.estop = bool(msg.data)
        if self.estop:
            if self.supervisor.latch(Fault.ESTOP, 'estop received', self._now_ns() * 1e-9):
                self.get_logger().error('estop: latched, passive until ~/reset_fault')
                self._note_latches(self._diag_stamp_ns)
        else:
            self.supervisor.clear_cause(Fault.ESTOP)

    def _on_reset(self, request: ResetFault.Request, response: ResetFault.Response
                  ) -> ResetFault.Response:
        """Clear the latched faults; refused (nothing changes) while a cause persists."""
        response.success, response.message = self.supervisor.reset()
        self._latched_seen = tuple(int(f) for f in self.supervisor.latched)
        text = f'reset_fault ({request.reason or "no reason given"}): {response.message}'
        if response.success:  # (rclpy: one severity per call site)
            self.get_logger().info(text)
        else:
            self.get_logger().warning(text)
        self._publish_diagnostics()
        return response

    def _publish_diagnostics(self) -> None:
        sup = self.supervisor
        st = DiagnosticStatus()
        st.name = f'{self.get_name()}: safety supervisor'
        st.hardware_id = 'knee'
        reaction = sup.reaction
        st.level = DiagnosticStatus.OK if not sup.latched else (
            DiagnosticStatus.ERROR if reaction >= Reaction.PASSIVE else DiagnosticStatus.WARN)
        st.message = 'ok' if not sup.latched else \
            f'{reaction.name.lower()}: ' + '; '.join(f'{f.name.lower()}: {r}'
                                                    for f, r in sup.latched.items())
        st.values = [KeyValue(key='reaction', value=reaction.name.lower()),
                     KeyValue(key='tank_energy_j', value=f'{self.controller.tank.energy_j:.4f}'),
                     KeyValue(key='motor_thermal_load', value=f'{sup.thermal.load:.4f}'),
                     KeyValue(key='persisting', value=', '.join(
                         f.name.lower() for f in sup.persisting()))]
        arr = DiagnosticArray()
        set_stamp(arr.header.stamp, self._diag_stamp_ns if self.lockstep else self._now_ns())
        arr.status = [st]
        self.pub_diag.publish(arr)

    def _on_contact(self, msg: GroundContact) -> None:
        self.latest_contact = msg
        if self.lockstep:
            self.matcher.add('ground_contact', stamp_ns(msg.header.stamp), msg)
            self._try_lockstep(stamp_ns(msg.header.stamp))

    def _on_reference(self, msg: KneeReferenceTrajectory) -> None:
        try:
            self.buffer.insert(segment_from_message(msg))
        except ValueError as exc:  # a bad segment is dropped; the held reference stays
            self.get_logger().error(f'reference_trajectory rejected: {exc}',
                                    throttle_duration_sec=1.0)
            return
        if self.lockstep:
            pending = self.matcher.data['joint_states']
            if pending:
                self._try_lockstep(min(pending))

    def _on_state(self, msg: JointState) -> None:
        ns = stamp_ns(msg.header.stamp)
        self.latest_state = msg
        self._last_state_arrival = time.monotonic()
        self.supervisor.clear_cause(Fault.STALE_STATE)
        if self.lockstep:
            if ns in self.answered:  # a repeated sample: answer it again, do not step twice
                cmd, st = self.answered[ns]
                self.pub_cmd.publish(cmd)
                self.pub_state.publish(st)
                return
            self.matcher.add('joint_states', ns, msg)
            self._try_lockstep(ns)
        else:
            self._step(msg, self.latest_contact)

    def _try_lockstep(self, ns: int) -> None:
        if ns <= self.last_stepped_ns:
            return
        got = self.matcher.complete(ns)
        if got is None or not self.buffer.covers(ns):
            return
        self.matcher.drop_through(ns)
        self.last_stepped_ns = ns
        self._step(got['joint_states'], got['ground_contact'])

    def _now_ns(self) -> int:
        """Node clock (ns): without sim time the system clock, read directly (cheaper than an
        rclpy Time per call)."""
        if self._system_time:
            return time.time_ns()
        return self.get_clock().now().nanoseconds

    def _on_watchdog(self) -> None:
        arrival = self._last_state_arrival
        if arrival is not None and time.monotonic() - arrival > self._stale_limit_s:
            if self.supervisor.latch(Fault.STALE_STATE, f'no joint state for more than '
                                     f'{self._stale_limit_s:g} s', self._now_ns() * 1e-9):
                self.get_logger().error('joint states stopped: latched, passive until '
                                        '~/reset_fault')
        if time.monotonic_ns() - self.last_output_ns < self.max_state_age * 1e9:
            return
        # no command: the device keeps evaluating the last law while it is valid, then goes
        # passive by itself; only the state reports the silence
        now = self._now_ns()
        reason = 'no joint state received' if self.latest_state is None else \
            'joint state older than max_state_age_s'
        st = self._safe_state_msg
        set_stamp(st.header.stamp, now)
        st.fsm_state = int(self.controller.fsm.state)
        st.brake_engaged = self.last_brake
        st.fault_code = ControllerState.FAULT_STALE_STATE
        st.fault_reason = reason
        self._fill_safety(st)
        self.pub_state.publish(st)
        self.last_output_ns = time.monotonic_ns()

    # -- the step -----------------------------------------------------------------------------
    def _measurement(self, msg: JointState) -> Measurement | None:
        try:
            names = msg.name
            if names != self._names:  # the joint order rarely changes: look it up once
                self._name_index = (names.index('knee'), names.index('actuator'))
                self._names = list(names)
            ik, ia = self._name_index
            m = Measurement(float(msg.position[ia]), float(msg.velocity[ia]),
                            float(msg.position[ik]))
        except (ValueError, IndexError):
            return None
        if not all(math.isfinite(v) for v in (m.actuator_angle, m.actuator_velocity,
                                              m.knee_angle)):
            return None
        return m

    def _step(self, state: JointState, contact: GroundContact | None) -> None:
        t_ns = stamp_ns(state.header.stamp)
        # lockstep: inputs are paired by stamp and the plant waits for this answer, so sim time
        # is the sample's stamp (every age 0; no /clock subscription needed)
        now = t_ns if self.lockstep else self._now_ns()
        age = sample_age_s(now, t_ns)
        if is_stale(age, self.max_state_age):
            # woke from a stall: answering an old sample helps nobody; the device's law holds
            self._skipped_stale += 1
            self.get_logger().warning(f'joint state {age * 1e3:.1f} ms old: not answered '
                                      f'({self._skipped_stale} so far)',
                                      throttle_duration_sec=1.0)
            return None
        meas = self._measurement(state)
        if meas is None:
            # a defect, not a stall: latched at once
            if self.supervisor.latch(Fault.BAD_INPUT, 'joint state not finite / malformed',
                                     t_ns * 1e-9):
                self.get_logger().error('joint state not finite / malformed: latched')
            return self._publish_safe(t_ns, ControllerState.FAULT_BAD_INPUT,
                                      'joint state not finite / malformed', None)
        self.supervisor.clear_cause(Fault.BAD_INPUT)
        rp = self.buffer.sample(t_ns)
        if rp is None:
            end = self.buffer.end_ns
            reason = 'no reference received' if end is None else \
                f'reference ended {(t_ns - end) * 1e-6:.1f} ms before this sample'
            # a gap degrades (passive for this sample); one longer than the stale limit latches
            if self._ref_missing_since is None:
                self._ref_missing_since = now
            if (now - self._ref_missing_since) * 1e-9 > self._stale_limit_s:
                self.supervisor.latch(Fault.STALE_REFERENCE, reason, t_ns * 1e-9)
            return self._publish_safe(t_ns, ControllerState.FAULT_STALE_REFERENCE, reason, None)
        self._ref_missing_since = None
        self.supervisor.clear_cause(Fault.STALE_REFERENCE)
        if contact is None:
            return self._publish_safe(t_ns, ControllerState.FAULT_STALE_STATE,
                                      'no ground contact received', None)
        if is_stale(sample_age_s(now, stamp_ns(contact.header.stamp)),
                    max(self.max_contact_age, self.max_state_age)):
            # woke from a stall with the joint state first in the queue: like an old joint
            # state, not answered (the device's law holds; the next contact comes within its
            # heartbeat)
            self._skipped_stale += 1
            return None
        ahead = self.buffer.knots_after(t_ns, self.knots_ahead) if self.knots_ahead else None
        so = self.supervised.step(t_ns * 1e-9 if not self.lockstep else self._t_s(t_ns), meas,
                                  rp, bool(contact.contact), ahead, t_ns)
        if so.passive:
            self._publish_safe(t_ns, int(self.supervisor.fault_code),
                               self.supervisor.fault_reason, None)
        elif so.out is not None:  # (None only for a non-finite measurement: passive above)
            self._publish(t_ns, so.out, meas)
        # the sample used: every step in lockstep; in real time every REFERENCE_ECHO_NS (the
        # recorded trajectory segments hold every sample; a 1 kHz echo cost the recorder)
        if self.lockstep or t_ns >= self._next_echo_ns:
            self._next_echo_ns = t_ns + REFERENCE_ECHO_NS
            ref = self._ref_msg
            set_stamp(ref.header.stamp, t_ns)
            reference_message(ref, rp, self.buffer.contact_expected(t_ns))
            self.pub_ref.publish(ref)
        return None

    def _t_s(self, t_ns: int) -> float:
        """Sample time as the in-process loop has it: k T (float) for integer k."""
        period_ns = int(round(1e9 / self.system.controller.rate_hz))
        return int(round(t_ns / period_ns)) * self.system.controller.period_s

    def _publish(self, t_ns: int, out: ControlOutput, meas: Measurement) -> None:
        mode = ActuatorCommand.MODE_BRAKE if out.fsm_state == FsmState.STANCE else \
            ActuatorCommand.MODE_IMPEDANCE
        cmd = self._cmd_msg
        sec, nsec = divmod(t_ns, 1_000_000_000)
        cmd.header.stamp.sec, cmd.header.stamp.nanosec = sec, nsec
        cmd.motor_torque = float(out.torque_nm)
        cmd.brake_engage = bool(out.brake_engage)
        cmd.mode = mode
        cmd.fsm_state = int(out.fsm_state)
        assert out.law is not None  # the controller's step always plans a law
        fill_command(cmd, out.law)
        self.pub_cmd.publish(cmd)
        st = self._state_msg  # every field set below (fault_reason stays empty)
        st.header.stamp.sec, st.header.stamp.nanosec = sec, nsec
        st.fsm_state = int(out.fsm_state)
        st.brake_engaged = bool(out.brake_engage)
        st.knee_error = float(out.knee_error)
        st.actuator_error = float(out.actuator_error)
        st.actuator_velocity_error = float(out.actuator_velocity_error)
        st.control_input = float(out.control_input)
        st.torque_command = float(out.torque_nm)
        st.torque_impedance = float(out.torque_impedance)
        st.torque_friction_compensation = float(out.torque_friction)
        st.torque_inertia_shaping = float(out.torque_inertia_shaping)
        st.spring_torque_estimate = float(out.spring_torque_estimate)
        p = power_series(self.system, np.array([out.torque_nm]),
                         np.array([meas.actuator_velocity]), np.array([out.brake_engage]))
        st.mechanical_power = float(p.mechanical_w[0])
        st.electrical_power = float(p.total_w[0])
        st.storage_function = float(out.storage_function)
        st.fault_code = int(self.supervisor.fault_code)
        st.fault_reason = self.supervisor.fault_reason
        self._fill_safety(st)
        self.pub_state.publish(st)
        self._remember(t_ns, cmd, st)
        self.last_brake = cmd.brake_engage

    def _publish_safe(self, t_ns: int, code: int, reason: str, _unused: Any) -> None:
        """A command without a law: the device goes passive (``docs/nodes/impedance_controller.md``,
        "Faults and safe state")."""
        brake = {'release': False, 'engage': True, 'hold': self.last_brake}[self.fault_brake]
        cmd = self._cmd_msg
        clear_law(cmd)
        sec, nsec = divmod(t_ns, 1_000_000_000)
        cmd.header.stamp.sec, cmd.header.stamp.nanosec = sec, nsec
        cmd.motor_torque = 0.0
        cmd.brake_engage = bool(brake)
        cmd.mode = ActuatorCommand.MODE_FAULT
        cmd.fsm_state = int(self.controller.fsm.state)
        self.pub_cmd.publish(cmd)
        st = self._safe_state_msg  # the figures stay 0 in the safe state
        st.header.stamp.sec, st.header.stamp.nanosec = sec, nsec
        st.fsm_state = cmd.fsm_state
        st.brake_engaged = cmd.brake_engage
        st.fault_code = int(code)
        st.fault_reason = reason
        self._fill_safety(st)
        self.pub_state.publish(st)
        self._remember(t_ns, cmd, st)
        self.get_logger().warning(f'safe state: {reason}', throttle_duration_sec=1.0)

    def _fill_safety(self, st: ControllerState) -> None:
        sup = self.supervisor
        st.faults_latched = [int(f) for f in sup.latched]
        st.reaction = int(sup.reaction)
        st.tank_energy = float(self.controller.tank.energy_j)
        st.motor_current = float(sup.current_a)
        st.motor_thermal_load = float(sup.thermal.load)

    def _note_latches(self, t_ns: int) -> None:
        """A fault latched in this step: logged once and on /diagnostics at once."""
        self._diag_stamp_ns = t_ns
        latched = self.supervisor.latched
        # every period: latches only grow between resets, so the count tells a change
        if len(latched) == len(self._latched_seen):
            return
        now = tuple(int(f) for f in latched)
        if now != self._latched_seen:
            new = [f for f in self.supervisor.latched if int(f) not in self._latched_seen]
            self._latched_seen = now
            for f in new:
                self.get_logger().error(f'fault latched: {f.name.lower()}: '
                                        f'{self.supervisor.latched[f]} (reaction '
                                        f'{self.supervisor.reaction.name.lower()})')
            self._publish_diagnostics()

    def _remember(self, t_ns: int, cmd: ActuatorCommand, st: ControllerState) -> None:
        self.last_output_ns = time.monotonic_ns()
        self._note_latches(t_ns)
        if st.fault_code == ControllerState.FAULT_NONE:  # the safe state's errors are 0
            self._worst_knee_rad = max(self._worst_knee_rad, abs(st.knee_error))
            self._worst_actuator_rad = max(self._worst_actuator_rad, abs(st.actuator_error))
        if self.status_period_s > 0 and self.last_output_ns * 1e-9 >= self._next_status:
            self._next_status = self.last_output_ns * 1e-9 + self.status_period_s
            self.get_logger().info(format_status(t_ns, st.fsm_state, self._worst_knee_rad,
                                                 self._worst_actuator_rad, st.fault_code))
        if self.lockstep:
            # the plant repeats only the sample it waits for, the one answered last; the message
            # objects are reused, so only the last answer is kept
            self.answered = {t_ns: (cmd, st)}


# how this node runs, alone (main) or composed (knee_container)
COMPONENT = Component(ImpedanceControllerNode, NODE_NAME, __doc__)


def main(args: list[str] | None = None) -> int:
    """Entry point of the ``impedance_controller`` executable; returns the exit status."""
    return COMPONENT.main(args)


if __name__ == '__main__':
    import sys
    sys.exit(main())
