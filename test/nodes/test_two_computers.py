"""Two computers: the real-time nodes on "the orthosis computer", the high-level controller and
the recorder on "the lab PC", each in a network namespace of its own, joined by a veth pair with
addresses of their own (10.213.x.1/30 and .2/30, no route anywhere else: nothing can leave the
two namespaces).  DDS is the distributed engine: discovery by unicast to the other computer
(``ROS_STATIC_PEERS``) with automatic discovery on the localhost only
(``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``), one ``ROS_DOMAIN_ID``, and Fast DDS's
shared-memory transport off (``FASTDDS_BUILTIN_TRANSPORTS=UDPv4``: two namespaces of one
machine share /dev/shm, two real computers do not).  A short lockstep session runs across it;
the veth counters show the traffic crossed the link.

Needs root (or CAP_NET_ADMIN) for ``ip netns``; skipped with the reason elsewhere.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml
from helpers_nodes import REPO, domain_id

pytestmark = [pytest.mark.ros, pytest.mark.slow]

RT_NODES = ('sim_plant', 'reference', 'impedance_controller', 'gait_phase')


def _ip(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    return subprocess.run(['ip', *args], capture_output=True, text=True, check=check, timeout=20)


def _netns_available() -> str | None:
    """None when network namespaces can be made here, else why not."""
    if os.geteuid() != 0:
        return 'network namespaces need root (CAP_NET_ADMIN); run as root to include this test'
    probe = f'csea_probe_{os.getpid()}'
    r = subprocess.run(['ip', 'netns', 'add', probe], capture_output=True, text=True)
    if r.returncode != 0:
        return f'ip netns add failed: {r.stderr.strip()}'
    subprocess.run(['ip', 'netns', 'del', probe], capture_output=True)
    return None


@pytest.fixture
def two_hosts():
    why = _netns_available()
    if why:
        pytest.skip(why)
    pid = os.getpid()
    rt, lab = f'csea_rt_{pid}', f'csea_lab_{pid}'
    net = 10 + pid % 240
    addr = {rt: f'10.213.{net}.1', lab: f'10.213.{net}.2'}
    veth = {rt: f'vrt{pid % 100000}', lab: f'vlab{pid % 100000}'}
    try:
        for ns in (rt, lab):
            _ip('netns', 'add', ns)
            _ip('-n', ns, 'link', 'set', 'lo', 'up')
        _ip('link', 'add', veth[rt], 'netns', rt, 'type', 'veth', 'peer', 'name', veth[lab],
            'netns', lab)
        for ns in (rt, lab):
            _ip('-n', ns, 'addr', 'add', f'{addr[ns]}/30', 'dev', veth[ns])
            _ip('-n', ns, 'link', 'set', veth[ns], 'up', 'multicast', 'on')
        yield {'rt': rt, 'lab': lab, 'addr': addr, 'veth': veth}
    finally:
        for ns in (rt, lab):
            _ip('netns', 'del', ns, check=False)


def _bytes(ns: str, dev: str) -> tuple[int, int]:
    out = _ip('-n', ns, '-s', '-j', 'link', 'show', dev).stdout
    st = json.loads(out)[0]['stats64']
    return int(st['rx']['bytes']), int(st['tx']['bytes'])


def test_a_session_across_two_computers(two_hosts, tmp_path: Path) -> None:
    from csea_ros.cli.run import analyse, graph_params
    from csea_ros.model.scenario import load_scenario
    from csea_ros.recording.topics import RUN_TOPICS, TOPIC_TYPES

    events = [{'t_s': 0.5, 'action': 'walk', 'cycle_period_s': 1.2},
              {'t_s': 3.0, 'action': 'cadence', 'cycle_period_s': 1.0},
              {'t_s': 5.0, 'action': 'stop'}]
    sc = load_scenario('session_speed_changes', [('duration_s', 8.0),
                                                  ('session.events', events)])
    mcap = tmp_path / 'run.mcap'
    topics = {t: TOPIC_TYPES[t] for t in RUN_TOPICS}
    topics['high_level/state'] = 'csea_msgs/msg/HighLevelState'
    doc = graph_params(sc, 'lockstep', mcap, topics, None, realtime_priority=0)
    params = tmp_path / 'params.yaml'
    params.write_text(yaml.safe_dump(doc, sort_keys=False), encoding='utf-8')
    rt, lab, addr = two_hosts['rt'], two_hosts['lab'], two_hosts['addr']
    base = {k: v for k, v in os.environ.items() if not k.startswith(('ROS_', 'FASTDDS'))}
    base.update({'ROS_DOMAIN_ID': str(domain_id()), 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
                 'FASTDDS_BUILTIN_TRANSPORTS': 'UDPv4', 'PYTHONUNBUFFERED': '1',
                 'PYTHONPATH': str(REPO), 'MPLBACKEND': 'Agg'})

    def start(ns: str, peer: str, name: str, module: str) -> subprocess.Popen:
        env = dict(base, ROS_STATIC_PEERS=peer)
        log = open(tmp_path / f'{name}.log', 'wb')  # noqa: SIM115 - closed by the process end
        return subprocess.Popen(['ip', 'netns', 'exec', ns, sys.executable, '-m', module,
                                 '--ros-args', '--params-file', str(params)], env=env,
                                stdout=log, stderr=subprocess.STDOUT, start_new_session=True)

    before = _bytes(rt, two_hosts['veth'][rt])
    procs = {n: start(rt, addr[lab], n, f'csea_ros.nodes.{n}_node') for n in RT_NODES}
    procs['example_hlc'] = start(lab, addr[rt], 'example_hlc', 'csea_ros.nodes.example_hlc_node')
    procs['recorder'] = start(lab, addr[rt], 'recorder', 'csea_ros.nodes.recorder_node')
    try:
        end = time.monotonic() + 240
        while procs['sim_plant'].poll() is None and time.monotonic() < end:
            for n, p in procs.items():
                assert n == 'sim_plant' or p.poll() is None, \
                    f'{n} exited:\n' + (tmp_path / f'{n}.log').read_text()[-2000:]
            time.sleep(0.2)
        assert procs['sim_plant'].returncode == 0, \
            (tmp_path / 'sim_plant.log').read_text()[-3000:]
        time.sleep(0.5)
    finally:
        for p in procs.values():
            if p.poll() is None:
                os.killpg(p.pid, 2)
        for p in procs.values():
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, 9)
                p.wait(timeout=5)
    rx, tx = (a - b for a, b in zip(_bytes(rt, two_hosts['veth'][rt]), before, strict=True))
    # the lab PC recorded the orthosis's 1 kHz topics: megabytes crossed the link
    assert tx > 1_000_000 and rx > 10_000, (rx, tx)
    summary, _log, run = analyse(mcap, sc)
    assert summary['stable']
    ses = summary['session']
    assert ses['cycles_complete'] >= 3 and ses['fsm_consistent']
    assert any(k.endswith('high_level/state') and v > 0 for k, v in run.message_counts.items())
    hlc = (tmp_path / 'example_hlc.log').read_text()
    assert 'walk ended: completed True' in hlc and 'refused' not in hlc
