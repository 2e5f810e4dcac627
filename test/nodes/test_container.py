"""knee_container: several of our nodes in one process, each still its own node on DDS (own
name, own parameters from the same params file), stopped in order; bad input exits 2."""
from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml
from helpers_nodes import domain_id, node_env, stop

pytestmark = pytest.mark.ros

PROBE = r'''
import json, sys, time
import rclpy
from rcl_interfaces.srv import GetParameters
rclpy.init()
n = rclpy.create_node('container_probe')
want = sys.argv[1].split(',')
end = time.monotonic() + 20
while time.monotonic() < end and not set(want) <= set(n.get_node_names()):
    rclpy.spin_once(n, timeout_sec=0.1)
out = {'nodes': sorted(set(n.get_node_names()))}
for name in want:
    c = n.create_client(GetParameters, f'/{name}/get_parameters')
    c.wait_for_service(timeout_sec=10)
    f = c.call_async(GetParameters.Request(names=['realtime_rate_hz']))
    rclpy.spin_until_future_complete(n, f, timeout_sec=10)
    out[name] = f.result().values[0].double_value
print(json.dumps(out))
'''


def _params(tmp_path: Path, gait_phase_rate: float = 25.0) -> Path:
    doc = {'/**': {'ros__parameters': {'lockstep': False}},
           '/reference': {'ros__parameters': {'realtime_rate_hz': 40.0}},
           '/gait_phase': {'ros__parameters': {'realtime_rate_hz': gait_phase_rate}}}
    path = tmp_path / 'params.yaml'
    path.write_text(yaml.safe_dump(doc))
    return path


def _container(domain: int, *args: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, '-m', 'csea_ros.nodes.container', *args],
                            env=node_env(domain), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)


def test_hosted_nodes_keep_their_names_and_their_own_parameters(tmp_path: Path) -> None:
    domain = domain_id()
    proc = _container(domain, 'reference', 'gait_phase', '--ros-args', '--params-file',
                      str(_params(tmp_path)))
    try:
        probe = subprocess.run([sys.executable, '-c', PROBE, 'reference,gait_phase'],
                               env=node_env(domain), capture_output=True, text=True, timeout=60)
    finally:
        code, out, err = stop(proc)
    assert probe.returncode == 0, probe.stderr
    seen = json.loads(probe.stdout.strip().splitlines()[-1])
    assert {'reference', 'gait_phase'} <= set(seen['nodes'])
    # each node took its own section of the one params file (the defaults are 50 and 100)
    assert seen['reference'] == 40.0 and seen['gait_phase'] == 25.0
    assert code == 0, err[-2000:]


def test_an_invalid_parameter_of_one_node_exits_2_and_closes_the_others(tmp_path: Path) -> None:
    domain = domain_id()
    start = time.monotonic()
    proc = _container(domain, '--ros-args', '--params-file',
                      str(_params(tmp_path, gait_phase_rate=-5.0)),
                      '-p', 'nodes:=[reference, gait_phase]')
    try:
        proc.wait(timeout=60)
    finally:
        code, _out, err = stop(proc)
    assert code == 2, err[-2000:]
    assert 'gait_phase' in err and 'realtime_rate_hz' in err
    assert time.monotonic() - start < 60


@pytest.mark.parametrize('args, reason', [
    (['reference', 'nonsense'], 'unknown node nonsense'),
    (['reference', 'reference'], 'reference named twice'),
    ([], 'no node to host'),
    (['--ros-args', '-p', 'nodes:={a: 1}'], 'expected a list of node names'),
])
def test_bad_node_lists_exit_2_with_the_reason(args: list[str], reason: str) -> None:
    r = subprocess.run([sys.executable, '-m', 'csea_ros.nodes.container', *args],
                       env=node_env(domain_id()), capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and reason in r.stderr, r.stderr
