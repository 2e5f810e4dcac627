"""``reference``: the scenario's knee and actuator reference (Eq 6.24) as trajectory segments
that reach ahead, on ``reference_trajectory``, around
:meth:`csea_ros.model.scenario.Scenario.build_reference` and :mod:`csea_ros.model.trajectory`.

    ros2 run csea_ros reference --ros-args --params-file config/nodes/reference.yaml

Behaviour, parameters, QoS, the high-level interface (``high_level.enabled``, a
:class:`csea_ros.gait.session.Session`): ``docs/nodes/reference.md``.
"""
from __future__ import annotations

import math
import time
from typing import Any

import numpy as np
from csea_msgs.msg import KneeReferenceTrajectory
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, ParameterType
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState

from ..gait.reference import GaitShape
from ..gait.session import Session, SessionParams
from ..model.params import ParameterError
from ..model.scenario import Scenario
from ..model.simulation import ground_contact_signal
from ..model.trajectory import ReferenceSegment, segment_from_samples
from .common import (
    LOCKSTEP_DEPTH,
    Component,
    ModelParameters,
    ReadyMarker,
    clock_period_steps,
    declare_realtime_priority,
    latest_only,
    period_ns,
    reference_specs,
    reliable,
    stamp_ns,
    system_specs,
)
from .common import (
    scenario_from_values as _scenario,
)
from .high_level import HighLevelInterface
from .law_msgs import segment_message

NODE_NAME = 'reference'
RUNTIME_SETTABLE = {'reference.cycle_period_s', 'reference.subject_mass_kg',
                    'reference.amplitude_rad', 'reference.frequency_hz',
                    'reference.hold_angle_rad'}


class ReferenceNode(Node):
    """The ``reference`` node (``docs/nodes/reference.md``)."""
    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self.realtime_priority = declare_realtime_priority(self)
        self.declare_parameter('lockstep', True, ParameterDescriptor(
            description='true: one sample per /clock tick at k T; false: wall-clock timer',
            type=ParameterType.PARAMETER_BOOL, read_only=True))
        self.declare_parameter('realtime_rate_hz', 50.0, ParameterDescriptor(
            description='real time: segments per second (Hz); each reaches '
            'params.controller.reference_horizon_s ahead',
            type=ParameterType.PARAMETER_DOUBLE, read_only=True,
            floating_point_range=[FloatingPointRange(from_value=1.0, to_value=10000.0,
                                                     step=0.0)]))
        self.declare_parameter('scenario.duration_s', 0.0, ParameterDescriptor(
            description='lockstep: run length (s), the last sample published ahead is at this '
            'time; 0 = unknown (samples ahead without end)', type=ParameterType.PARAMETER_DOUBLE,
            read_only=True))
        self.declare_parameter('clock_period_s', 0.01, ParameterDescriptor(
            description='lockstep: the period of /clock ticks (s; sim_plant clock_period_s); '
            'each tick publishes the samples up to twice this ahead',
            type=ParameterType.PARAMETER_DOUBLE, read_only=True))
        self.lockstep = bool(self.get_parameter('lockstep').value)
        hl = declare_high_level(self)
        self.high_level_enabled = bool(hl['enabled'])
        self.specs = system_specs() + reference_specs()
        self.params = ModelParameters(
            self, self.specs,
            lambda n: self.high_level_enabled or n not in RUNTIME_SETTABLE,
            self._build, self._apply)
        self._apply(self.params.model, {})
        self.period_ns = period_ns(self.scenario.params.controller.rate_hz)
        self.period_s = self.scenario.params.controller.period_s
        self.ahead_steps = 2 * clock_period_steps(
            float(self.get_parameter('clock_period_s').value), self.period_ns)
        self.pub = self.create_publisher(KneeReferenceTrajectory, 'reference_trajectory',
                                         reliable(LOCKSTEP_DEPTH if self.lockstep else 100))
        self.t0_ns: int | None = None
        duration = float(self.get_parameter('scenario.duration_s').value)
        self.last_k = int(round(duration / self.period_s)) if duration > 0 else None
        self.next_k = 0  # lockstep: the next sample to publish
        self._system_time = not bool(self.get_parameter('use_sim_time').value)
        if self.lockstep:
            self.sub = self.create_subscription(ClockMsg, '/clock', self._on_clock,
                                                reliable(LOCKSTEP_DEPTH))
        else:
            self.sub = self.create_subscription(JointState, 'joint_states', self._on_state,
                                                latest_only())
            rate = float(self.get_parameter('realtime_rate_hz').value)
            self.timer = self.create_timer(1.0 / rate, self._on_timer,
                                           clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.hl: HighLevelInterface | None = None
        self._ticks: list[int] = []  # lockstep: /clock ticks waiting for gait_phase
        self.margin_s = float(hl['realtime_margin_s'])
        if self.high_level_enabled:
            self.session = make_session(self.scenario, self.gait, hl)
            self.hl = HighLevelInterface(self, self.session, self.lockstep, self._earliest_s,
                                         float(hl['state_rate_hz']))
        self.ready = ReadyMarker(self, {'reference_trajectory': self.pub},
                                 {'/clock' if self.lockstep else 'joint_states': self.sub,
                                  **({'gait_phase': self.hl.sub} if self.hl else {})})
        self.get_logger().info(f'reference {self.scenario.reference.trajectory} / '
                               f'{self.scenario.reference.torque}, '
                               f'{"lockstep" if self.lockstep else "real time"}')

    def _build(self, values: dict[str, Any]) -> Scenario:
        sc = _scenario(values, self.specs)
        sc.build_reference(None)  # every check of the reference runs here, once
        return sc

    def _apply(self, scenario: Scenario, _changed: dict[str, Any]) -> None:
        self.scenario = scenario
        self.reference = scenario.build_reference(None)
        tr = self.reference.trajectory
        self.gait = getattr(tr, 'model', None) or getattr(
            getattr(self.reference, 'torque_model', None), 'model', None)

    def segment(self, t_s: np.ndarray, start_ns: int, spacing_ns: int) -> ReferenceSegment:
        """The reference at the times ``t_s`` (1-D, one vectorised evaluation) as a segment
        whose sample i is stamped start_ns + i spacing_ns."""
        r = self.session.evaluate(t_s) if self.hl is not None else self.reference.evaluate(t_s)
        contact = np.asarray(ground_contact_signal(self.scenario, self.gait, r, t_s)).reshape(-1)
        return segment_from_samples(start_ns, spacing_ns, r, contact)

    def _earliest_s(self) -> float:
        """Reference time of the first sample a command may still change (s)."""
        if self.lockstep:
            return self.next_k * self.period_s
        if self.t0_ns is None:
            return 0.0
        return (self._now_ns() - self.t0_ns) * 1e-9 + self.margin_s

    def _now_ns(self) -> int:
        return time.time_ns() if self._system_time else self.get_clock().now().nanoseconds

    def on_gait_phase(self) -> None:
        if self.lockstep:
            self._drain()

    def _drain(self) -> None:
        """Lockstep with the high-level interface: each tick waits for the gait phase of its
        stamp (so every run acts on the same heel strikes at the same sample)."""
        while self._ticks and self.hl is not None and self.hl.ready_for(self._ticks[0]):
            ns = self._ticks.pop(0)
            self.hl.update(self.next_k * self.period_s, ns * 1e-9, ns)
            self._publish_tick(ns)

    def _on_clock(self, msg: ClockMsg) -> None:
        if self.hl is None:
            self._publish_tick(stamp_ns(msg.clock))
            return
        self._ticks.append(stamp_ns(msg.clock))
        self._drain()

    def _publish_tick(self, clock_ns: int) -> None:
        """Tick k: publish the samples up to k + 2 n (n = control periods per tick: the next
        tick comes at k + n, so the controller never waits for a /clock -> reference hop),
        never past the run's last step."""
        k = int(round(clock_ns / self.period_ns))
        # on the tick grid (a tick published again off it, e.g. after a resend, groups the
        # samples no differently: two lockstep runs give the same segments)
        tick = self.ahead_steps // 2
        upto = (k // tick) * tick + self.ahead_steps
        if self.last_k is not None:
            upto = min(upto, self.last_k)
        if self.next_k > upto + 1:  # time jumped back (a new run on the same graph)
            self.next_k = k
        if self.next_k > upto:
            return
        ks = range(self.next_k, upto + 1)
        # j T as the in-process loop has it (float product per sample: bit-identical)
        t = np.array([j * self.period_s for j in ks])
        self.pub.publish(segment_message(self.segment(t, self.next_k * self.period_ns,
                                                      self.period_ns)))
        self.next_k = upto + 1

    def _on_state(self, msg: JointState) -> None:
        if self.t0_ns is None:
            self.t0_ns = stamp_ns(msg.header.stamp)

    def _on_timer(self) -> None:
        if self.t0_ns is None:
            return
        now = self._now_ns()
        if self.hl is not None:
            t_now = (now - self.t0_ns) * 1e-9
            self.hl.update(t_now + self.margin_s, t_now, now)
        c = self.scenario.params.controller
        spacing = int(round(c.reference_knot_spacing_s * 1e9))
        count = int(math.ceil(c.reference_horizon_s / c.reference_knot_spacing_s - 1e-9)) + 1
        first = (now - self.t0_ns) // spacing  # on the knot grid: segments share their knots
        t = (first + np.arange(count)) * (spacing * 1e-9)
        self.pub.publish(segment_message(self.segment(t, self.t0_ns + first * spacing, spacing)))


def declare_high_level(node: Node) -> dict[str, Any]:
    """The ``high_level.*`` parameters (read-only) and their values."""
    specs = [('enabled', False, ParameterType.PARAMETER_BOOL,
              'true: the high-level interface drives the reference (a session)'),
             ('follow_person', True, ParameterType.PARAMETER_BOOL,
              'the cadence follows the heel strikes of gait_phase (else the commanded one)'),
             ('transition_s', 1.0, ParameterType.PARAMETER_DOUBLE,
              'default blend between two modes (s), [0.05, 10]'),
             ('state_rate_hz', 10.0, ParameterType.PARAMETER_DOUBLE,
              'high_level/state and walk feedback per second of reference time (Hz)'),
             ('realtime_margin_s', 0.1, ParameterType.PARAMETER_DOUBLE,
              'real time: a command changes the reference from now + this (s)')]
    out = {}
    for name, default, kind, text in specs:
        node.declare_parameter(f'high_level.{name}', default, ParameterDescriptor(
            description=text, type=kind, read_only=True))
        out[name] = node.get_parameter(f'high_level.{name}').value
    if not 0.5 <= float(out['state_rate_hz']) <= 100:
        raise ParameterError('high_level.state_rate_hz: must lie in [0.5, 100] Hz')
    if not 0.0 <= float(out['realtime_margin_s']) <= 0.5:
        raise ParameterError('high_level.realtime_margin_s: must lie in [0, 0.5] s')
    return out


def make_session(scenario: Scenario, gait: Any, hl: dict[str, Any]) -> Session:
    """The session of a gait scenario (its reference section: mass, period, locked stance)."""
    r = scenario.reference
    if r.trajectory != 'gait' or r.torque != 'gait' or gait is None:
        raise ParameterError('high_level.enabled: needs reference trajectory: gait and '
                             'torque: gait')
    k_model = scenario.params.actuator.stiffness_nm_per_rad * \
        scenario.params.controller.parameter_error_factor
    try:
        params = SessionParams(transition_s=float(hl['transition_s']),
                               initial_cycle_period_s=r.cycle_period_s,
                               follow_person=bool(hl['follow_person'])).validate()
        shape = GaitShape(gait, r.subject_mass_kg, k_model, r.stance_lock_fraction)
    except ValueError as exc:
        raise ParameterError(f'high_level: {exc}') from None
    return Session(params, shape)


# how this node runs, alone (main) or composed (knee_container)
COMPONENT = Component(ReferenceNode, NODE_NAME, __doc__)


def main(args: list[str] | None = None) -> int:
    """Entry point of the ``reference`` executable; returns the exit status."""
    return COMPONENT.main(args)


if __name__ == '__main__':
    import sys
    sys.exit(main())
