"""``example_hlc``: an example high-level controller that drives a whole walking session through
the reference node's high-level interface (a Walk goal per ``walk``, ``stop_walking`` per
``stop``, each ``lead_s`` ahead with ``apply_at``), from the scenario's session plan.

    ros2 run csea_ros example_hlc --ros-args -p plan_yaml:="{events: [...]}"

What it does and how to write your own: ``docs/nodes/example_hlc.md``.
"""
from __future__ import annotations

import functools
from typing import Any

import yaml
from builtin_interfaces.msg import Time
from csea_msgs.action import Walk
from csea_msgs.msg import HighLevelState
from csea_msgs.srv import SetGaitParameters, StopWalking
from rcl_interfaces.msg import ParameterDescriptor, ParameterType
from rclpy.action import ActionClient
from rclpy.node import Node

from ..gait.person import session_from_mapping
from ..model.params import ParameterError
from .common import ReadyMarker, main_for, reliable

NODE_NAME = 'example_hlc'


def _stamp(t_s: float) -> Time:
    ns = int(round(t_s * 1e9))
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


class ExampleHighLevelController(Node):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self.declare_parameter('plan_yaml', '{}', ParameterDescriptor(
            description='the session: {events: [{t_s, action: walk|cadence|stop, '
            'cycle_period_s}], follow_person}', type=ParameterType.PARAMETER_STRING,
            read_only=True))
        self.declare_parameter('lead_s', 0.5, ParameterDescriptor(
            description='send each request this long before its event (s of node time)',
            type=ParameterType.PARAMETER_DOUBLE, read_only=True))
        try:
            doc = yaml.safe_load(str(self.get_parameter('plan_yaml').value)) or {}
        except yaml.YAMLError as exc:
            raise ParameterError(f'plan_yaml: not valid YAML: {exc}') from None
        self.plan = session_from_mapping(doc)
        self.lead_s = float(self.get_parameter('lead_s').value)
        if not 0.05 <= self.lead_s <= 5.0:
            raise ParameterError('lead_s: must lie in [0.05, 5] s')
        self.todo = list(self.plan.events)
        self.walk: Any = ActionClient(self, Walk, 'high_level/walk')
        self.stop: Any = self.create_client(StopWalking, 'high_level/stop_walking')
        self.gait: Any = self.create_client(SetGaitParameters, 'high_level/set_gait_parameters')
        self.state: HighLevelState | None = None
        self.sub = self.create_subscription(HighLevelState, 'high_level/state', self._on_state,
                                            reliable(10))
        self.goal_handle = None
        self.timer = self.create_timer(0.02, self._tick)
        self.ready = ReadyMarker(self, {}, {'high_level/state': self.sub})
        self.get_logger().info(f'plan of {len(self.todo)} events, follow_person '
                               f'{self.plan.follow_person}')

    def _on_state(self, msg: HighLevelState) -> None:
        if self.state is None or msg.walk_state != self.state.walk_state:
            self.get_logger().info(f'state: mode {msg.mode} walk_state {msg.walk_state} '
                                   f'phase {msg.phase_cycles:.3f} period '
                                   f'{msg.cycle_period_s:.3f} s')
        self.state = msg

    def _tick(self) -> None:
        now = self.get_clock().now().nanoseconds * 1e-9
        while self.todo and now >= self.todo[0].t_s - self.lead_s:
            self._send(self.todo.pop(0))

    def _send(self, e: Any) -> None:
        log = self.get_logger()
        if e.action == 'walk':
            if not self.walk.server_is_ready():
                log.error('walk: the action server is not available')
                return
            goal = Walk.Goal(steps=0, cycle_period_s=e.cycle_period_s,
                             follow_person=self.plan.follow_person, apply_at=_stamp(e.t_s))
            fut = self.walk.send_goal_async(goal, feedback_callback=self._on_feedback)
            fut.add_done_callback(self._on_goal_response)
            log.info(f'walk at {e.t_s:.3f} s, {e.cycle_period_s} s per cycle')
        elif e.action == 'stop':
            fut = self.stop.call_async(StopWalking.Request(apply_at=_stamp(e.t_s)))
            fut.add_done_callback(functools.partial(self._answer, 'stop', e))
        elif not self.plan.follow_person:
            req = SetGaitParameters.Request(cycle_period_s=e.cycle_period_s,
                                            follow_person=False, apply_at=_stamp(e.t_s))
            fut = self.gait.call_async(req)
            fut.add_done_callback(functools.partial(self._answer, 'cycle period', e))

    def _answer(self, what: str, e: Any, fut: Any) -> None:
        r = fut.result()
        if r is None or not r.accepted:
            self.get_logger().warning(f'{what} at {e.t_s:.3f} s refused: '
                                      f'{getattr(r, "reason", "no answer")}')
        else:
            self.get_logger().info(f'{what} at {e.t_s:.3f} s accepted')

    def _on_goal_response(self, fut: Any) -> None:
        handle = fut.result()
        if handle is None or not handle.accepted:
            reason = self.state.last_refusal if self.state is not None else ''
            self.get_logger().warning(f'walk goal rejected: {reason}')
            return
        self.goal_handle = handle
        handle.get_result_async().add_done_callback(self._on_result)

    def _on_feedback(self, fb: Any) -> None:
        f = fb.feedback
        self.get_logger().debug(f'walk: {f.steps_done} cycles, period {f.cycle_period_s:.3f} s')

    def _on_result(self, fut: Any) -> None:
        r = fut.result().result
        self.get_logger().info(f'walk ended: completed {r.completed}, {r.steps_done} cycles, '
                               f'{r.reason}')


def main(args: list[str] | None = None) -> int:
    return main_for(ExampleHighLevelController, NODE_NAME, __doc__, args)


if __name__ == '__main__':
    import sys
    sys.exit(main())
