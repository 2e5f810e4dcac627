"""A composed lockstep graph (``csea-run --compose``: nodes sharing a knee_container process)
passes the same closed-loop check as separate processes (test_graph_lockstep): every column
bit-identical to the in-process simulation.  Tolerance: none, for the reasons given there; the
arrangement changes only which messages cross a process boundary, never their contents or the
lockstep handshake."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from helpers_nodes import domain_id, node_env

from csea_ros.cli.run import analyse
from csea_ros.model.scenario import load_scenario
from csea_ros.model.simulation import simulate

pytestmark = [pytest.mark.ros, pytest.mark.slow]


@pytest.fixture(scope='module')
def reference_log():
    sc = load_scenario('thesis_sim', [('cycles', 3)], seed=0)
    return sc, simulate(sc)


@pytest.mark.parametrize('compose, processes', [
    ('rt', ['sim_plant+impedance_controller', 'reference', 'gait_phase', 'recorder']),
    ('all', ['sim_plant+reference+impedance_controller+gait_phase+recorder']),
])
def test_composed_lockstep_graph_equals_in_process_simulation(
        tmp_path: Path, reference_log, compose: str, processes: list[str]) -> None:
    sc, log = reference_log
    cmd = [sys.executable, '-m', 'csea_ros.cli.run', '--scenario', 'thesis_sim', '--set',
           'cycles=3', '--seed', '0', '--out', str(tmp_path), '--timeout', '60', '--no-plot',
           '--quiet', '--compose', compose]
    r = subprocess.run(cmd, env=node_env(domain_id()), capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    summary = json.loads((tmp_path / 'summary.json').read_text())
    assert summary['graph']['processes'] == processes
    assert set(summary['graph']['cpu']) == set(processes)
    _s, glog, _run = analyse(tmp_path / 'run.mcap', sc)
    assert len(glog) == len(log) == 3900
    for col, ref in log.columns.items():
        assert np.array_equal(glog.columns[col], ref, equal_nan=True), col
