"""``reference``: the scenario's knee and actuator reference (Eq 6.24) as trajectory segments
that reach ahead, on ``reference_trajectory``, around
:meth:`csea_ros.model.scenario.Scenario.build_reference` and :mod:`csea_ros.model.trajectory`.

    ros2 run csea_ros reference --ros-args --params-file config/nodes/reference.yaml

Lockstep and real-time behaviour, runtime-settable parameters, QoS: ``docs/nodes/reference.md``.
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
        self.specs = system_specs() + reference_specs()
        self.params = ModelParameters(self, self.specs, lambda n: n not in RUNTIME_SETTABLE,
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
        self.ready = ReadyMarker(self, {'reference_trajectory': self.pub},
                                 {'/clock' if self.lockstep else 'joint_states': self.sub})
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
        r = self.reference.evaluate(t_s)
        contact = np.asarray(ground_contact_signal(self.scenario, self.gait, r, t_s)).reshape(-1)
        return segment_from_samples(start_ns, spacing_ns, r, contact)

    def _on_clock(self, msg: ClockMsg) -> None:
        """Tick k: publish the samples up to k + 2 n (n = control periods per tick: the next
        tick comes at k + n, so the controller never waits for a /clock -> reference hop),
        never past the run's last step."""
        k = int(round(stamp_ns(msg.clock) / self.period_ns))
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
        now = time.time_ns() if self._system_time else self.get_clock().now().nanoseconds
        c = self.scenario.params.controller
        spacing = int(round(c.reference_knot_spacing_s * 1e9))
        count = int(math.ceil(c.reference_horizon_s / c.reference_knot_spacing_s - 1e-9)) + 1
        first = (now - self.t0_ns) // spacing  # on the knot grid: segments share their knots
        t = (first + np.arange(count)) * (spacing * 1e-9)
        self.pub.publish(segment_message(self.segment(t, self.t0_ns + first * spacing, spacing)))


# how this node runs, alone (main) or composed (knee_container)
COMPONENT = Component(ReferenceNode, NODE_NAME, __doc__)


def main(args: list[str] | None = None) -> int:
    """Entry point of the ``reference`` executable; returns the exit status."""
    return COMPONENT.main(args)


if __name__ == '__main__':
    import sys
    sys.exit(main())
