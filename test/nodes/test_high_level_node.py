"""The high-level interface of the reference node over real DDS (loopback, a domain of its own):
the Walk action from standing and back, refusals with a reason that change nothing, the state
topic.  The reference runs in real time; its time base is the first joint state it gets."""
from __future__ import annotations

import threading
import time

import pytest
from helpers_nodes import REPO, domain_id, start_node, stop

pytestmark = [pytest.mark.ros]

rclpy = pytest.importorskip('rclpy')
from csea_msgs.action import Walk  # noqa: E402
from csea_msgs.msg import HighLevelState, KneeReferenceTrajectory  # noqa: E402
from csea_msgs.srv import SetGaitParameters, SetMode, StopWalking  # noqa: E402
from rclpy.action import ActionClient  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from csea_ros.nodes.common import reliable  # noqa: E402


class Client:
    def __init__(self, domain: int) -> None:
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, domain_id=domain)
        self.node = rclpy.create_node('hl_test_client', context=self.ctx)
        self.states: list[HighLevelState] = []
        self.segments = 0
        self.node.create_subscription(HighLevelState, 'high_level/state', self.states.append,
                                      reliable(100))
        self.node.create_subscription(KneeReferenceTrajectory, 'reference_trajectory',
                                      self._on_segment, reliable(100))
        self.js = self.node.create_publisher(JointState, 'joint_states', reliable(10))
        self.walk = ActionClient(self.node, Walk, 'high_level/walk')
        self.mode = self.node.create_client(SetMode, 'high_level/set_mode')
        self.gait = self.node.create_client(SetGaitParameters, 'high_level/set_gait_parameters')
        self.stop = self.node.create_client(StopWalking, 'high_level/stop_walking')
        self.executor = rclpy.executors.SingleThreadedExecutor(context=self.ctx)
        self.executor.add_node(self.node)
        self.running = True
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _on_segment(self, _msg: KneeReferenceTrajectory) -> None:
        self.segments += 1

    def _spin(self) -> None:
        while self.running:
            self.executor.spin_once(timeout_sec=0.02)

    def wait(self, future, timeout: float = 10.0):
        end = time.monotonic() + timeout
        while not future.done() and time.monotonic() < end:
            time.sleep(0.01)
        assert future.done(), 'no answer'
        return future.result()

    def close(self) -> None:
        self.running = False
        self.thread.join(timeout=5)
        self.node.destroy_node()
        rclpy.shutdown(context=self.ctx)


def test_walk_action_refusals_and_state_over_dds() -> None:
    domain = domain_id()
    proc = start_node('csea_ros.nodes.reference_node', domain, '--params-file',
                      str(REPO / 'config' / 'nodes' / 'reference.yaml'),
                      '-p', 'lockstep:=false', '-p', 'use_sim_time:=false',
                      '-p', 'high_level.enabled:=true')
    c = Client(domain)
    try:
        assert c.walk.wait_for_server(timeout_sec=20.0), 'no walk action server'
        assert c.mode.wait_for_service(timeout_sec=10.0)
        end = time.monotonic() + 10
        while c.segments == 0 and time.monotonic() < end:  # the time base: one joint state
            js = JointState(name=['knee', 'actuator'], position=[0.0, 0.0],
                            velocity=[0.0, 0.0], effort=[0.0, 0.0])
            js.header.stamp = c.node.get_clock().now().to_msg()
            c.js.publish(js)
            time.sleep(0.1)
        assert c.segments > 0, 'the reference published nothing'

        # refused, with a reason, nothing changed
        r = c.wait(c.gait.call_async(SetGaitParameters.Request(subject_mass_kg=500.0)))
        assert not r.accepted and 'outside' in r.reason
        r = c.wait(c.stop.call_async(StopWalking.Request()))
        assert not r.accepted and 'not walking' in r.reason
        handle = c.wait(c.walk.send_goal_async(Walk.Goal(steps=2, cycle_period_s=0.5)))
        assert not handle.accepted
        time.sleep(0.3)
        assert 'outside' in c.states[-1].last_refusal
        assert c.states[-1].walk_state == HighLevelState.WALK_STANDING

        # walk two cycles of 1 s from standing: back to standing at a heel strike
        feedback = []
        handle = c.wait(c.walk.send_goal_async(Walk.Goal(steps=2, cycle_period_s=1.0),
                                               feedback_callback=feedback.append))
        assert handle.accepted
        result_future = handle.get_result_async()
        time.sleep(0.5)
        r = c.wait(c.mode.call_async(SetMode.Request(mode=SetMode.Request.MODE_HOLD,
                                                     hold_angle_rad=0.2)))
        assert not r.accepted and 'walking' in r.reason
        result = c.wait(result_future, timeout=20.0).result
        assert result.completed and result.steps_done == 2, result
        assert feedback and max(f.feedback.steps_done for f in feedback) >= 1
        walk_states = {s.walk_state for s in c.states}
        assert {HighLevelState.WALK_STARTING, HighLevelState.WALK_WALKING,
                HighLevelState.WALK_STOPPING} <= walk_states
        time.sleep(0.3)
        last = c.states[-1]
        assert last.walk_state == HighLevelState.WALK_STANDING
        assert last.phase_cycles == pytest.approx(round(last.phase_cycles), abs=1e-9)

        # standing: a mode change is accepted now
        r = c.wait(c.mode.call_async(SetMode.Request(mode=SetMode.Request.MODE_HOLD,
                                                     hold_angle_rad=0.2, transition_s=0.5)))
        assert r.accepted, r.reason
        time.sleep(1.0)
        assert c.states[-1].mode == HighLevelState.MODE_HOLD
    finally:
        c.close()
        code, _out, err = stop(proc)
    assert code == 0, err[-2000:]
