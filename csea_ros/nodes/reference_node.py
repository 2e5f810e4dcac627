"""``reference``: the knee / actuator reference (csea_msgs/KneeReference) of a scenario.

    ros2 run csea_ros reference --ros-args --params-file config/nodes/reference.yaml

Thin wrapper of :meth:`csea_ros.model.scenario.Scenario.build_reference`: the Fourier gait
reference scaled by body mass and cycle time (section 4.1), sine / scaled gait / hold test
trajectories (section 7.1), the pendulum's own torque (section 7.5), and the desired actuator
trajectory theta_a,d = theta_ext,d + tau_ext,d / k_s (Eq 6.24) with analytic derivatives
(the adjusted locked-stance trajectories of section 4.3 when ``reference.stance_lock_fraction``
is set).  Each message carries the sample's time derivatives, so a consumer can carry it forward
by its age (:func:`csea_ros.model.latency.advance_reference`).

Timing (``lockstep``, read-only):

* lockstep (true): on ``/clock`` tick k the samples up to k + 2 n (n = ``clock_period_s`` / T
  control periods between ticks, 10 by default; at tick 0 samples 0 to 2 n; never past
  ``scenario.duration_s``), each evaluated at exactly j T (integer ns) and stamped j T: the
  sample the controller needs for step j, bit-identical to the in-process loop, already there
  when the joint state of step j arrives (no /clock -> reference hop per step).  A runtime
  parameter change therefore applies from up to 2 n samples later.
* real time (false): a wall-clock timer at ``realtime_rate_hz`` (default 200 Hz; the
  controller carries each sample forward by its derivatives, and ``max_reference_age_s``, 20 ms
  by default, bounds how far) publishes the reference for "now"; time 0 of the reference is the
  stamp of the first ``joint_states`` sample (the start
  of the plant), before that nothing is published.

Runtime-settable (validated by the model; the trajectory is rebuilt, time keeps running):
``reference.cycle_period_s``, ``reference.subject_mass_kg``, ``reference.amplitude_rad``,
``reference.frequency_hz``, ``reference.hold_angle_rad``.  Everything else is read-only.

``cycle_period_s`` in the message is 0 for a non-periodic reference (hold);
``ground_contact_expected`` is the scenario's contact signal at that time.

QoS: ``reference`` reliable keep-last 100, lockstep 5000 (the controller and the recorder need
every sample in lockstep; in real time the controller subscribes best-effort keep-last-1).
``/clock`` reliable keep-last 100 (every tick); ``joint_states`` (real time, first sample only)
best-effort.
"""
from __future__ import annotations

import math
import time
from typing import Any

import numpy as np
from csea_msgs.msg import KneeReference
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, ParameterType
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState

from ..model.scenario import Scenario
from ..model.simulation import ground_contact_signal
from .common import (
    LOCKSTEP_DEPTH,
    ModelParameters,
    ReadyMarker,
    clock_period_steps,
    declare_realtime_priority,
    latest_only,
    main_for,
    period_ns,
    reference_specs,
    reliable,
    set_stamp,
    stamp_ns,
    system_specs,
)
from .common import (
    scenario_from_values as _scenario,
)

NODE_NAME = 'reference'
RUNTIME_SETTABLE = {'reference.cycle_period_s', 'reference.subject_mass_kg',
                    'reference.amplitude_rad', 'reference.frequency_hz',
                    'reference.hold_angle_rad'}


class ReferenceNode(Node):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        # real time: a reference older than max_reference_age_s makes the controller command
        # zero torque, so a starved reference process stops the knee's drive
        self.realtime_priority = declare_realtime_priority(self)
        self.declare_parameter('lockstep', True, ParameterDescriptor(
            description='true: one sample per /clock tick at k T; false: wall-clock timer',
            type=ParameterType.PARAMETER_BOOL, read_only=True))
        self.declare_parameter('realtime_rate_hz', 200.0, ParameterDescriptor(
            description='real time: publishing rate (Hz); the controller carries each sample '
            'forward by its derivatives, so this may be below the control rate',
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
        self.pub = self.create_publisher(KneeReference, 'reference', reliable(
            LOCKSTEP_DEPTH if self.lockstep else 100))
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
        self.ready = ReadyMarker(self, {'reference': self.pub},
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

    def sample(self, t_s: float, stamp: int) -> KneeReference:
        """The reference at t as a message (Eq 6.24 and derivatives from the model)."""
        return self.samples(np.array([t_s]), [stamp])[0]

    def samples(self, t_s: np.ndarray, stamps: list[int]) -> list[KneeReference]:
        """The reference at the times ``t_s`` (1-D), one message each, from one vectorised
        evaluation (a lockstep tick publishes 2 n samples: numpy's per-call cost once)."""
        r = self.reference.evaluate(t_s)
        contact = np.asarray(ground_contact_signal(self.scenario, self.gait, r, t_s)).reshape(-1)
        knee, torque, act = r.knee.tolist(), r.torque.tolist(), r.actuator.tolist()
        progress = r.progress.reshape(-1).tolist()
        period = float(r.cycle_period_s) if math.isfinite(r.cycle_period_s) else 0.0
        out = []
        for i, stamp in enumerate(stamps):
            msg = KneeReference()
            set_stamp(msg.header.stamp, stamp)
            msg.knee_angle, msg.knee_velocity, msg.knee_acceleration = (
                knee[0][i], knee[1][i], knee[2][i])
            msg.knee_torque, msg.knee_torque_rate, msg.knee_torque_accel = (
                torque[0][i], torque[1][i], torque[2][i])
            msg.actuator_angle, msg.actuator_velocity, msg.actuator_acceleration = (
                act[0][i], act[1][i], act[2][i])
            msg.progress = progress[i]
            msg.cycle_period_s = period
            msg.ground_contact_expected = bool(contact[i])
            out.append(msg)
        return out

    def _on_clock(self, msg: ClockMsg) -> None:
        """Tick k: publish the samples up to k + 2 n (n = control periods per tick: the next
        tick comes at k + n, so the controller never waits for a /clock -> reference hop),
        never past the run's last step."""
        k = int(round(stamp_ns(msg.clock) / self.period_ns))
        upto = k + self.ahead_steps
        if self.last_k is not None:
            upto = min(upto, self.last_k)
        if self.next_k > upto + 1:  # time jumped back (a new run on the same graph)
            self.next_k = k
        if self.next_k > upto:
            return
        ks = range(self.next_k, upto + 1)
        # j T as the in-process loop has it (float product per sample: bit-identical)
        t = np.array([j * self.period_s for j in ks])
        for msg in self.samples(t, [j * self.period_ns for j in ks]):
            self.pub.publish(msg)
        self.next_k = upto + 1

    def _on_state(self, msg: JointState) -> None:
        if self.t0_ns is None:
            self.t0_ns = stamp_ns(msg.header.stamp)

    def _on_timer(self) -> None:
        if self.t0_ns is None:
            return
        now = time.time_ns() if self._system_time else self.get_clock().now().nanoseconds
        self.pub.publish(self.sample((now - self.t0_ns) * 1e-9, now))


def main(args: list[str] | None = None) -> int:
    return main_for(ReferenceNode, NODE_NAME, __doc__, args)


if __name__ == '__main__':
    import sys
    sys.exit(main())
