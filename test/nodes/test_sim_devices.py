"""The bridge's simulated devices in a process of their own (``sim_devices`` on the loopback
CAN bus csea_udp, the IMU's pty linked for the bridge): the bridge brings the drive up across
the process boundary, and the devices' fault injection reaches the bridge's safe state and
reset exactly as with the devices in its own process (test_hardware_bridge)."""
from __future__ import annotations

import contextlib
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from helpers_nodes import REPO, domain_id, node_env, stop

pytestmark = [pytest.mark.ros]

rclpy = pytest.importorskip('rclpy')
from csea_msgs.srv import InjectFault  # noqa: E402
from diagnostic_msgs.msg import DiagnosticStatus  # noqa: E402
from test_hardware_bridge import BRIDGE_ARGS, Probe, _running, bridge_cmd, wait_for  # noqa: E402

from csea_ros.hardware.can_udp import DEFAULT_GROUP, free_port  # noqa: E402

DEVICE_ARGS = {k: v for k, v in BRIDGE_ARGS.items() if k != 'publish_ground_contact'}


def _cmd(module: str, args: dict[str, str]) -> list[str]:
    return [sys.executable, '-m', module, *bridge_cmd(args)[3:]]


@contextlib.contextmanager
def split(tmp: Path) -> Iterator[Probe]:
    domain, port, link = domain_id(), f'{DEFAULT_GROUP}:{free_port()}', str(tmp / 'imu_pty')
    bus = {'can.interface': 'csea_udp', 'can.channel': port}
    env = node_env(domain)
    devices = subprocess.Popen(_cmd('csea_ros.nodes.sim_devices_node',
                                    {**DEVICE_ARGS, **bus, 'imu_link': link}), env=env,
                               stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                               start_new_session=True, cwd=REPO)
    bridge = None
    probe = Probe(domain)
    probe.inject_client = probe.node.create_client(InjectFault, '/sim_devices/inject')
    try:
        wait_for(lambda: devices.poll() is not None or Path(link).exists(), 30.0,
                 'the devices\' pty link')
        assert devices.poll() is None, devices.communicate(timeout=5)[0]
        bridge = subprocess.Popen(_cmd('csea_ros.nodes.hardware_bridge_node', {
            **BRIDGE_ARGS, **bus, 'simulated_devices': 'false', 'serial.port': link,
            'publish_ground_contact': 'false'}), env=env, stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT, text=True, start_new_session=True, cwd=REPO)
        wait_for(lambda: bridge.poll() is not None or probe.latest_js() is not None, 30.0,
                 'the first joint_states of the bridge')
        assert bridge.poll() is None, bridge.communicate(timeout=5)[0]
        yield probe
    finally:
        probe.sending = False
        probe.close()
        if bridge is not None and bridge.poll() is None:
            code, out, _ = stop(bridge, timeout=15)
            assert code == 0, out[-2000:]
        stop(devices, timeout=15)


@pytest.fixture(scope='module')
def probe(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Probe]:
    with split(tmp_path_factory.mktemp('split')) as p:
        yield p


def test_torque_reaches_the_plant_in_the_other_process(probe: Probe) -> None:
    _running(probe, torque=1.0)
    wait_for(lambda: (m := probe.latest_js()) is not None and abs(m.effort[1] - 1.0) < 0.01,
             5.0, 'the commanded torque in the drive\'s current feedback')


@pytest.mark.flaky(reruns=2)  # a VM freeze of the whole machine: see requirements
@pytest.mark.parametrize('inject, expect', [
    ('overcurrent', 'over-current'),
    ('imu_unplug', 'IMU disconnected'),
    ('bus_off', 'bus-off'),
])
def test_injected_fault_latches_across_processes_and_resets(probe: Probe, inject: str,
                                                            expect: str) -> None:
    _running(probe, torque=1.0)
    t0 = time.monotonic()
    assert probe.inject(inject).success
    wait_for(lambda: (s := probe.status('safe state', t0)) is not None
             and s.level == DiagnosticStatus.ERROR and expect.lower() in s.message.lower(),
             5.0, f'ERROR diagnostic naming {expect!r}')
    time.sleep(0.3)
    assert not probe.call(probe.reset, f'{inject} still present').success
    assert probe.inject('clear').success
    time.sleep(0.8)
    resp = probe.call(probe.reset, f'{inject} cleared')
    assert resp.success, resp.message
    wait_for(lambda: (s := probe.status('safe state', time.monotonic() - 0.1)) is not None
             and s.level == DiagnosticStatus.OK, 5.0, 'OK after the reset')
