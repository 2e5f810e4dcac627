"""The lockstep graph (every node its own process, DDS on loopback) reproduces the in-process
closed loop, deterministically, and its MCAP is readable by rosbags and mcap_ros2.

Tolerance: none.  In lockstep the controller steps on the joint state, contact and reference of
the same stamp k T, so the reference's age is exactly 0 and age compensation returns the sample
unchanged; every number crosses DDS as an IEEE float64 (CDR copies the 8 bytes); the nodes build
their objects with the same ``prepare_run`` as ``simulate``; the reference is evaluated at the
same float k T (scalar evaluation is bit-identical to the vectorised one).  So every column and
the summary must be bit-identical (``np.array_equal``), not merely close.
"""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from helpers_nodes import domain_id, node_env

from csea_ros.cli.run import RECORD_TOPICS, analyse
from csea_ros.model.scenario import load_scenario
from csea_ros.model.simulation import simulate, summarise

pytestmark = [pytest.mark.ros, pytest.mark.slow]
SETS = ['cycles=3']


def _run(out: Path) -> subprocess.CompletedProcess:
    cmd = [sys.executable, '-m', 'csea_ros.cli.run', '--scenario', 'thesis_sim',
           *[a for s in SETS for a in ('--set', s)], '--seed', '0', '--out', str(out),
           '--timeout', '60']
    return subprocess.run(cmd, env=node_env(domain_id()), capture_output=True, text=True,
                          timeout=90)


@pytest.fixture(scope='module')
def runs(tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    out = []
    for i in range(2):
        d = tmp_path_factory.mktemp(f'lockstep{i}')
        r = _run(d)
        assert r.returncode == 0, r.stdout + r.stderr
        assert f'summary: {d / "summary.json"}' in r.stdout
        out.append(d)
    return out


@pytest.fixture(scope='module')
def scenario():
    return load_scenario('thesis_sim', [('cycles', 3)], seed=0)


def test_graph_equals_in_process_simulation(runs: list[Path], scenario) -> None:
    log = simulate(scenario)
    summary, glog, _run = analyse(runs[0] / 'run.mcap', scenario)
    assert len(glog) == len(log) == 3900
    for col, ref in log.columns.items():
        assert np.array_equal(glog.columns[col], ref, equal_nan=True), col
    expected = summarise(log)
    assert summary == expected
    written = json.loads((runs[0] / 'summary.json').read_text())
    for key in expected:  # same JSON keys and figures as csea-sim
        assert written[key] == json.loads(json.dumps(expected[key])), key
    assert (runs[0] / 'plot.png').stat().st_size > 10_000


def _payloads(path: Path) -> dict[str, list[bytes]]:
    """CDR of every message per topic, re-encoded canonically by rosbags: the DDS serializer
    leaves the alignment padding before a sequence of float64 uninitialised (seen: 4 bytes of
    garbage after a sequence length in one run, zeros in the other, the decoded messages
    equal), so raw bytes would compare memory, not messages.  Every value and its order is
    still compared bit for bit."""
    from rosbags.highlevel import AnyReader
    out: dict[str, list[bytes]] = {}
    with AnyReader([path]) as reader:
        store = reader.typestore
        for conn, _t, raw in reader.messages():
            msg = store.deserialize_cdr(raw, conn.msgtype)
            out.setdefault(conn.topic, []).append(bytes(store.serialize_cdr(msg, conn.msgtype)))
    return out


def test_two_lockstep_runs_have_identical_messages(runs: list[Path]) -> None:
    """Every message, per topic in order; only the log/publish times (the recorder's receive
    time) and the metadata's wall-clock start differ."""
    a, b = _payloads(runs[0] / 'run.mcap'), _payloads(runs[1] / 'run.mcap')
    assert a.keys() == b.keys()
    for topic in a:
        assert len(a[topic]) == len(b[topic]), topic
        assert a[topic] == b[topic], topic


def test_two_lockstep_runs_give_the_same_analysis(runs: list[Path], scenario) -> None:
    """The README's guarantee: the analysis works on header stamps and message contents, so two
    runs give the same summary and columns although their files' bytes differ (log times,
    recorder.start_unix_ns, chunking)."""
    from csea_ros.analysis.bag import read_run
    (sa, la, _), (sb, lb, _) = (analyse(r / 'run.mcap', scenario) for r in runs)
    assert sa == sb
    for col in la.columns:
        assert np.array_equal(la.columns[col], lb.columns[col], equal_nan=True), col
    ma, mb = (read_run(r / 'run.mcap').metadata for r in runs)
    assert {k: v for k, v in ma.items() if k != 'recorder.start_unix_ns'} == \
        {k: v for k, v in mb.items() if k != 'recorder.start_unix_ns'}
    assert (runs[0] / 'run.mcap').read_bytes() != (runs[1] / 'run.mcap').read_bytes()


def test_mcap_readable_by_rosbags_and_mcap_ros2(runs: list[Path]) -> None:
    path = runs[0] / 'run.mcap'
    steps = 3900
    expected_counts = {'/' + t.lstrip('/'): steps for t in RECORD_TOPICS}
    # /clock every 10 ms of sim time plus the final tick (sim time reaches the duration)
    expected_counts['/clock'] = steps // 10 + 1
    expected_counts['/reference'] = steps  # the sample the controller used, one per step
    # a segment per /clock tick with the samples new up to 20 ahead (tick 0: 0..20), up to
    # the duration: ticks 0, 10, .., 3880
    expected_counts['/reference_trajectory'] = steps // 10 - 1
    expected_counts['/imu'] = steps // 20  # the IMU's own 50 Hz samples
    # gait_phase: the 100 Hz grid plus the phase changes off it (3 cycles, 3 phases each)
    grid_phase = steps // 10
    from rosbags.highlevel import AnyReader
    with AnyReader([path]) as reader:
        topics = {c.topic: c.msgtype for c in reader.connections}
        assert topics == {'/' + k.lstrip('/'): v for k, v in RECORD_TOPICS.items()}
        counts: dict[str, int] = {}
        stamps = []
        phase_stamps = []
        imu_stamps = []
        for conn, _t, raw in reader.messages():
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
            if conn.topic in ('/joint_states', '/gait_phase', '/imu'):
                msg = reader.deserialize(raw, conn.msgtype)
                ns = msg.header.stamp.sec * 10 ** 9 + msg.header.stamp.nanosec
                {'/joint_states': stamps, '/gait_phase': phase_stamps,
                 '/imu': imu_stamps}[conn.topic].append(ns)
            if conn.topic == '/joint_states':
                assert list(msg.name) == ['knee', 'actuator']
        n_phase = counts.pop('/gait_phase')
        assert counts == {k: v for k, v in expected_counts.items() if k != '/gait_phase'}
        assert stamps == [k * 1_000_000 for k in range(steps)]  # one per control period
        assert imu_stamps == [k * 20_000_000 for k in range(steps // 20)]
        on_grid = [s for s in phase_stamps if s % 10_000_000 == 0]
        assert on_grid == [k * 10_000_000 for k in range(grid_phase)]
        assert phase_stamps == sorted(set(phase_stamps))
        assert 3 * 2 <= n_phase - grid_phase <= 3 * 3 + 3, n_phase  # the phase events
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    with open(path, 'rb') as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        schemas = {s.name for s in summary.schemas.values()}
        assert set(RECORD_TOPICS.values()) <= schemas
        assert all(s.encoding == 'ros2msg' for s in summary.schemas.values())
        n = 0
        last_log = -1
        for _s, channel, message, decoded in reader.iter_decoded_messages(
                topics=['/actuator_command', '/clock']):
            n += 1
            if channel.topic == '/actuator_command':
                assert decoded.mode in (1, 2)  # impedance or brake: no fault in a clean run
            assert message.log_time >= 0
            last_log = max(last_log, message.log_time)
        assert n == steps + steps // 10 + 1
        # log times are sim time (recorder with use_sim_time): within the run's length
        assert last_log <= steps * 1_000_000
