"""sim_plant in real time as a real process over DDS (loopback, a domain of its own), driven by a
test-side node that publishes ``actuator_command`` and reads the applied torque back from
``joint_states`` (actuator effort = the torque the plant applied in that tick)."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest
from helpers_nodes import REPO, domain_id, node_env, stop

pytestmark = [pytest.mark.ros]

rclpy = pytest.importorskip('rclpy')
from helpers_command_source import LAW_HORIZON_S, CommandSource  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from csea_ros.nodes.common import latest_only  # noqa: E402

TORQUE_NM = 1.0


class Driver(CommandSource):
    """Commands TORQUE_NM at ~200 Hz while ``sending``; keeps (receipt time, applied torque)."""

    def __init__(self, domain: int) -> None:
        super().__init__(domain, 'plant_driver')
        self.torque, self.sending = TORQUE_NM, True
        self.applied: list[tuple[float, float]] = []
        self.node.create_subscription(JointState, 'joint_states', self._on_js, latest_only())
        self.start()

    def _on_js(self, msg: JointState) -> None:
        with self.lock:
            self.applied.append((time.monotonic(), float(msg.effort[1])))

    def since(self, t0: float) -> list[float]:
        with self.lock:
            return [a for t, a in self.applied if t >= t0]


def test_a_freeze_of_the_plant_itself_holds_the_command() -> None:
    """The plant process is stopped (SIGSTOP) for 250 ms.  The driver pauses from 100 ms before
    the freeze to 30 ms after it: 380 ms without a new command, inside the law's horizon (its
    laws reach 0.5 s ahead).  Like a drive whose host froze, the plant must go on applying the
    command's law, at full weight.  A driver that really stops: past the horizon the plant
    goes passive, and the driver's laws carry no damping, so the torque is then 0."""
    domain = domain_id()
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    cmd = [sys.executable, '-m', 'csea_ros.nodes.sim_plant_node', '--ros-args', '--params-file',
           str(REPO / 'config' / 'nodes' / 'sim_plant.yaml'), '-p', 'clock_mode:=realtime',
           '-p', 'use_sim_time:=false', '-p', 'start_settle_s:=0.2']
    proc = subprocess.Popen(cmd, env=node_env(domain), stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, start_new_session=True,
                            cwd=REPO)
    driver = Driver(domain)
    try:
        deadline = time.monotonic() + 30.0
        while time.monotonic() < deadline and TORQUE_NM not in driver.since(0.0):
            assert proc.poll() is None, proc.communicate(timeout=5)[0]
            time.sleep(0.02)
        assert TORQUE_NM in driver.since(0.0), 'the plant never applied the command'
        time.sleep(0.3)
        t0 = time.monotonic()
        driver.sending = False
        time.sleep(0.1)
        os.killpg(proc.pid, signal.SIGSTOP)
        time.sleep(0.25)
        os.killpg(proc.pid, signal.SIGCONT)
        time.sleep(0.03)
        driver.sending = True
        time.sleep(0.3)
        during = driver.since(t0)
        assert len(during) > 50, len(during)  # the plant ran on after the freeze
        assert all(a == TORQUE_NM for a in during), sorted(set(during))
        t1 = time.monotonic()
        driver.sending = False  # the driver really goes silent
        time.sleep(LAW_HORIZON_S + 0.1 + 0.3)  # horizon, the fallback ramp, slack
        after = driver.since(t1)
        assert after[-1] == 0.0 and after[0] == TORQUE_NM, (after[0], after[-1])
    finally:
        driver.close()
        stop(proc, timeout=15)
