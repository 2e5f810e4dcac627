"""csea_udp: the CAN bus between processes on loopback (python-can interface of
csea_ros.hardware.can_udp).  Frames arrive whole at every other bus of the channel and never at
the sender; nothing can leave the machine (TTL 0, sent and joined on 127.0.0.1); and the EPOS
driver works a simulated EPOS in another process over it exactly as on the virtual bus (the
same feedback, bit for bit, as test_epos.test_cycle_torque_in_feedback_out)."""
from __future__ import annotations

import math
import socket
import subprocess
import sys
from pathlib import Path

import can
import pytest

from csea_ros.hardware.can_udp import INTERFACE, UdpCanBus, free_port, parse_channel
from csea_ros.hardware.epos import EposConfig, EposDriver
from csea_ros.hardware.units import DriveScaling

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]


@pytest.fixture
def port() -> int:
    return free_port()


def test_frames_reach_every_other_bus_whole_and_never_the_sender(port: int) -> None:
    a, b, c = (can.Bus(interface=INTERFACE, channel=str(port)) for _ in range(3))
    try:
        sent = [can.Message(arbitration_id=0x080, data=b'', is_extended_id=False),
                can.Message(arbitration_id=0x201, data=bytes(range(6)), is_extended_id=False),
                can.Message(arbitration_id=0x1ABCDE, data=b'\xff' * 8, is_extended_id=True),
                can.Message(arbitration_id=0x40, is_error_frame=True, dlc=8, data=bytes(8),
                            is_extended_id=False)]
        for m in sent:
            a.send(m)
        for bus in (b, c):
            got = [bus.recv(1.0) for _ in sent]
            assert all(g is not None for g in got)
            for m, g in zip(sent, got, strict=True):
                assert (g.arbitration_id, bytes(g.data), g.dlc, g.is_extended_id,
                        g.is_error_frame) == (m.arbitration_id, bytes(m.data), m.dlc,
                                              m.is_extended_id, m.is_error_frame)
        assert a.recv(0.2) is None  # not its own frames
    finally:
        for bus in (a, b, c):
            bus.shutdown()


def test_a_bus_on_another_port_hears_nothing(port: int) -> None:
    a = UdpCanBus(channel=str(port))
    other = UdpCanBus(channel=str(free_port()))
    try:
        a.send(can.Message(arbitration_id=0x080, is_extended_id=False))
        assert other.recv(0.3) is None
    finally:
        a.shutdown()
        other.shutdown()


def test_frames_stay_on_this_machine(port: int) -> None:
    bus = UdpCanBus(channel=str(port))
    try:
        tx = bus._tx
        assert tx.getsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL) == 0
        assert socket.inet_ntoa(tx.getsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_IF, 4)) \
            == '127.0.0.1'
        assert tx.getsockname()[0] == '127.0.0.1'
    finally:
        bus.shutdown()


def test_a_datagram_that_is_not_a_frame_is_ignored(port: int) -> None:
    bus = UdpCanBus(channel=str(port))
    try:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL, 0)
            s.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_IF, socket.inet_aton('127.0.0.1'))
            s.sendto(b'not a frame', (bus.group, port))
        assert bus.recv(0.3) is None
    finally:
        bus.shutdown()


@pytest.mark.parametrize('channel, reason', [
    ('abc', 'expected PORT or GROUP:PORT'), ('0', 'port must be 1..65535'),
    ('10.0.0.1:5000', 'not a multicast group'), ('nonsense:5000', 'not an IPv4 address')])
def test_bad_channels_are_refused_with_the_reason(channel: str, reason: str) -> None:
    with pytest.raises(ValueError, match=reason):
        parse_channel(channel)
    with pytest.raises(can.CanInitializationError, match=reason):
        UdpCanBus(channel=channel)


CHILD = r'''
import sys, time
sys.path.insert(0, sys.argv[2])
from hw_helpers import RigidShaft
from csea_ros.hardware.sim_epos import SimEpos
from csea_ros.hardware.units import DriveScaling
shaft = RigidShaft()
drive = SimEpos(sys.argv[1], shaft, node_id=1, scaling=DriveScaling(), cycle_period_s=0.001,
                interface='csea_udp').start()
print('up', flush=True)
sys.stdin.read()  # until the test closes the pipe
drive.stop()
'''


def test_driver_runs_a_simulated_epos_in_another_process(port: int) -> None:
    child = subprocess.Popen([sys.executable, '-c', CHILD, str(port), str(HERE)],
                             stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
                             env={'PYTHONPATH': str(ROOT), 'PATH': '/usr/bin:/bin'})
    driver = EposDriver(EposConfig(channel=str(port), interface=INTERFACE, node_id=1,
                                   scaling=DriveScaling(), heartbeat_period_s=0.02,
                                   heartbeat_consumer_time_s=0.4, sdo_timeout_s=0.3,
                                   state_timeout_s=0.3, feedback_timeout_s=0.25))
    try:
        assert child.stdout is not None and child.stdout.readline().strip() == 'up'
        driver.bring_up()
        torque_nm = 2.0
        setpoint_ma = round(torque_nm / (0.0369 * 160) * 1000)
        n = 20
        feedback = [driver.cycle(torque_nm) for _ in range(n)]
        assert all(fb.fresh for fb in feedback)
        expected_torque = setpoint_ma * 0.0369 * 160 / 1000
        assert feedback[-1].current_ma == setpoint_ma
        # the child's rigid shaft (0.7475 kg m^2): feedback k = the state after k - 1 periods
        a, dt, k = expected_torque / 0.7475, 0.001, n - 1
        theta, omega = a * dt * dt * k * (k + 1) / 2, a * dt * k
        res = 2 * math.pi / (4000 * 160)
        assert feedback[-1].position_quadcounts == round(theta / res)
        assert feedback[-1].velocity_rpm == round(omega * 160 * 60 / (2 * math.pi) / 15) * 15
    finally:
        driver.close()
        child.communicate(timeout=10)
    assert child.returncode == 0
