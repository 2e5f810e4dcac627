"""gait_phase with its event detector chosen by parameter, over DDS (lockstep pairing): a
simulated person's knee (joint_states) alone, no foot sensor (the contact flag is always false),
gives the stance and swing phases at the person's heel strikes."""
from __future__ import annotations

import threading
import time

import numpy as np
import pytest
from helpers_nodes import domain_id, start_node, stop

pytestmark = [pytest.mark.ros]

rclpy = pytest.importorskip('rclpy')
from csea_msgs.msg import GaitPhase, GroundContact  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from csea_ros.gait.person import SessionEvent, SessionPlan, SimulatedPerson  # noqa: E402
from csea_ros.model.gait import load_gait_model  # noqa: E402
from csea_ros.nodes.common import reliable, set_stamp  # noqa: E402
from csea_ros.paths import config_dir  # noqa: E402


def test_kinematic_detector_in_the_node() -> None:
    gait = load_gait_model(config_dir() / 'gait' / 'fukuchi2018_fourier.yaml')
    plan = SessionPlan((SessionEvent(0.2, 'walk', 1.0),), 75.0).validate()
    person = SimulatedPerson(gait, 75.0, plan.profile())
    t = np.arange(0.0, 4.2, 0.001)
    knee, rate = person.knee(t)
    truth = person.heel_strikes(t)
    domain = domain_id()
    proc = start_node('csea_ros.nodes.gait_phase_node', domain, '-p', 'lockstep:=true',
                      '-p', 'event_detector:=kinematic', '-p', 'realtime_rate_hz:=0.0')
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain)
    node = rclpy.create_node('gp_test', context=ctx)
    got: list[GaitPhase] = []
    sub = node.create_subscription(GaitPhase, 'gait_phase', got.append, reliable(5000))
    js = node.create_publisher(JointState, 'joint_states', reliable(5000))
    gc = node.create_publisher(GroundContact, 'ground_contact', reliable(5000))
    ex = rclpy.executors.SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    running = True

    def spin() -> None:
        while running:
            ex.spin_once(timeout_sec=0.01)
    th = threading.Thread(target=spin, daemon=True)
    th.start()
    try:
        end = time.monotonic() + 20
        while (js.get_subscription_count() == 0 or gc.get_subscription_count() == 0
               or sub.get_publisher_count() == 0) and \
                time.monotonic() < end:
            time.sleep(0.05)
        t0 = 1_000_000_000_000
        c = GroundContact(contact=False)
        for i in range(t.size):
            m = JointState(name=['knee', 'actuator'], position=[float(knee[i]), 0.0],
                           velocity=[float(rate[i]), 0.0], effort=[0.0, 0.0])
            set_stamp(m.header.stamp, t0 + int(round(t[i] * 1e9)))
            set_stamp(c.header.stamp, t0 + int(round(t[i] * 1e9)))
            gc.publish(c)  # no foot sensor: the flag stays false
            js.publish(m)
            time.sleep(0.0003)
        time.sleep(1.0)
    finally:
        running = False
        th.join(timeout=5)
        node.destroy_node()
        rclpy.shutdown(context=ctx)
        code, _o, err = stop(proc)
    assert code == 0, err[-2000:]
    assert got and all(m.detector == 'kinematic' for m in got)
    phases = [(m.header.stamp.sec * 1e9 + m.header.stamp.nanosec - t0) * 1e-9 for m in got]
    stance_starts = [phases[i] for i in range(1, len(got))
                     if got[i].phase == GaitPhase.STANCE and got[i - 1].phase != GaitPhase.STANCE]
    # every true heel strike after the first cycle found within 3 % of the 1 s cycle (lockstep:
    # every sample reaches the detector, paired with its contact by stamp)
    for hs in truth[1:]:
        assert any(abs(s - hs) < 0.03 for s in stance_starts), (hs, stance_starts)
