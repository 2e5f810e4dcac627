"""``gait_phase``: stance / swing flexion / swing extension, gait progress and cycle period from
the leg's own signals (ground contact and knee velocity), around
:class:`csea_ros.model.gait_phase.GaitPhaseDetector`.

    ros2 run csea_ros gait_phase --ros-args --params-file config/nodes/gait_phase.yaml

Topics, QoS, lockstep and real-time behaviour, parameters, the ``event_detector`` (stance from
the contact flag, the force, the knee's kinematics or the clock): ``docs/nodes/gait_phase.md``.
"""
from __future__ import annotations

import dataclasses
from typing import Any

from csea_msgs.msg import GaitPhase, GroundContact
from rcl_interfaces.msg import ParameterDescriptor, ParameterType
from rclpy.node import Node
from sensor_msgs.msg import JointState

from ..gait.detectors import DETECTORS, DetectorParams, EventContact, GaitSample
from ..model.gait_phase import GaitPhaseDetector, GaitPhaseParams
from ..model.params import ParameterError
from .common import (
    LOCKSTEP_DEPTH,
    Component,
    ModelParameters,
    ReadyMarker,
    StampMatcher,
    dataclass_specs,
    latest_only,
    reliable,
    require_nonnegative,
    stamp_ns,
    unflatten,
)

NODE_NAME = 'gait_phase'
DETECTOR = 'contact+knee_velocity'


class GaitPhaseNode(Node):
    """The ``gait_phase`` node (``docs/nodes/gait_phase.md``)."""
    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self.declare_parameter('lockstep', True, ParameterDescriptor(
            description='true: pair joint_states and ground_contact by stamp', read_only=True,
            type=ParameterType.PARAMETER_BOOL))
        self.declare_parameter('realtime_rate_hz', 100.0, ParameterDescriptor(
            description='real time: at most this many estimates per second (Hz), from the '
            'newest joint state; 0 = one per joint state.  Lockstep: one per joint state',
            type=ParameterType.PARAMETER_DOUBLE, read_only=True))
        self.declare_parameter('lockstep_rate_hz', 100.0, ParameterDescriptor(
            description='lockstep: the detector sees every sample; an estimate is published '
            'when the phase or the cycle count changes and on the samples stamped on a grid of '
            '1 / lockstep_rate_hz (Hz); 0 = one per joint state',
            type=ParameterType.PARAMETER_DOUBLE, read_only=True))
        self.declare_parameter('event_detector', DETECTOR, ParameterDescriptor(
            description='contact+knee_velocity (the contact flag), contact (force, hysteresis, '
            'debounce), kinematic (knee angle and rate), time', read_only=True,
            type=ParameterType.PARAMETER_STRING))
        kind = str(self.get_parameter('event_detector').value)
        self.detector_name = kind
        self.events: EventContact | None = None
        if kind != DETECTOR:
            if kind not in DETECTORS or kind == 'reference':
                raise ParameterError(f"event_detector: one of {DETECTOR}, contact, kinematic, "
                                     f"time; got {kind!r}")
            self.events = EventContact(DetectorParams(kind).validate())
        self.lockstep = bool(self.get_parameter('lockstep').value)
        rate, ls_rate = (require_nonnegative(n, self.get_parameter(n).value)
                         for n in ('realtime_rate_hz', 'lockstep_rate_hz'))
        self.min_interval_ns = 0 if self.lockstep or rate <= 0 else int(1e9 / rate)
        self.grid_ns = int(round(1e9 / ls_rate)) if self.lockstep and ls_rate > 0 else 0
        self._last_published: tuple[int, int] | None = None
        self.next_ns = 0
        self.specs = dataclass_specs(GaitPhaseParams(), 'detector')
        self.params = ModelParameters(self, self.specs, lambda _n: False, self._build,
                                      self._apply)
        self.detector = GaitPhaseDetector(self.params.model)
        self.matcher = StampMatcher(('joint_states', 'ground_contact'))
        self.contact: GroundContact | None = None
        qos = reliable(LOCKSTEP_DEPTH) if self.lockstep else latest_only()
        self.pub = self.create_publisher(GaitPhase, 'gait_phase',
                                         reliable(LOCKSTEP_DEPTH if self.lockstep else 100))
        subs = {'joint_states': self.create_subscription(JointState, 'joint_states',
                                                         self._on_state, qos),
                'ground_contact': self.create_subscription(GroundContact, 'ground_contact',
                                                           self._on_contact, qos)}
        self.ready = ReadyMarker(self, {'gait_phase': self.pub}, subs)
        self.last_ns = -1

    def _build(self, values: dict[str, Any]) -> GaitPhaseParams:
        return GaitPhaseParams(**unflatten(values, self.specs, 'detector')).validate()

    def _apply(self, params: GaitPhaseParams, _changed: dict[str, Any]) -> None:
        self.detector.params = dataclasses.replace(params)

    def _on_contact(self, msg: GroundContact) -> None:
        self.contact = msg
        if self.lockstep:
            ns = stamp_ns(msg.header.stamp)
            self.matcher.add('ground_contact', ns, msg)
            self._try(ns)

    def _on_state(self, msg: JointState) -> None:
        ns = stamp_ns(msg.header.stamp)
        if self.lockstep:
            self.matcher.add('joint_states', ns, msg)
            self._try(ns)
        elif self.contact is not None and ns >= self.next_ns:
            self.next_ns = ns + self.min_interval_ns
            self._update(ns, msg, self.contact)

    def _try(self, ns: int) -> None:
        if ns <= self.last_ns:
            return
        got = self.matcher.complete(ns)
        if got is not None:
            self.matcher.drop_through(ns)
            self.last_ns = ns
            self._update(ns, got['joint_states'], got['ground_contact'])

    def _update(self, ns: int, state: JointState, contact: GroundContact) -> None:
        try:
            knee = list(state.name).index('knee')
            knee_velocity = float(state.velocity[knee])
            in_contact = bool(contact.contact)
            if self.events is not None:
                p = self.events.detector.p if hasattr(self.events.detector, 'p') else None
                force = float(contact.vertical_force)
                if force <= 0.0 and p is not None:  # no force measured: a foot switch
                    force = 2.0 * p.on_threshold_n if in_contact else 0.0
                in_contact = self.events.update(GaitSample(
                    ns * 1e-9, force, float(state.position[knee]), knee_velocity))
            est = self.detector.update(ns * 1e-9, in_contact, knee_velocity)
        except (ValueError, IndexError) as exc:
            self.get_logger().warning(f'sample ignored: {exc}', throttle_duration_sec=1.0)
            return
        key = (int(est.phase), int(est.cycle_count))
        if self.grid_ns and key == self._last_published and ns % self.grid_ns:
            return  # lockstep: nothing new between grid samples
        self._last_published = key
        msg = GaitPhase()
        msg.header.stamp = state.header.stamp
        msg.phase = int(est.phase)
        msg.progress = float(est.progress)
        msg.cycle_period_s = float(est.cycle_period_s)
        msg.cycle_count = int(est.cycle_count)
        msg.detector = self.detector_name
        self.pub.publish(msg)


# how this node runs, alone (main) or composed (knee_container)
COMPONENT = Component(GaitPhaseNode, NODE_NAME, __doc__)


def main(args: list[str] | None = None) -> int:
    """Entry point of the ``gait_phase`` executable; returns the exit status."""
    return COMPONENT.main(args)


if __name__ == '__main__':
    import sys
    sys.exit(main())
