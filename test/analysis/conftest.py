"""Shared fixtures of the analysis tests: simulated runs written as csea-run recordings."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from csea_ros.analysis.synthetic import write_run_mcap
from csea_ros.model.scenario import load_scenario
from csea_ros.model.simulation import RunLog, simulate

ROOT = Path(__file__).resolve().parents[2]


def run_cli(*args: str, timeout: float = 120.0) -> subprocess.CompletedProcess:
    """csea-analyze as a separate process (the way a user runs it)."""
    env = dict(os.environ)
    env['PYTHONPATH'] = os.pathsep.join([str(ROOT)] + [p for p in env.get('PYTHONPATH', '')
                                                        .split(os.pathsep) if p])
    env.setdefault('MPLBACKEND', 'Agg')
    return subprocess.run([sys.executable, '-m', 'csea_ros.cli.analyze', *args], cwd=ROOT,
                          env=env, capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope='session')
def sine_log() -> RunLog:
    """bench_sine at 1 Hz, 6 periods (4 analysed), with the bench's sensors."""
    return simulate(load_scenario('bench_sine', [('reference.frequency_hz', 1.0),
                                                 ('cycles', 6)]))


@pytest.fixture(scope='session')
def sine_mcap(sine_log: RunLog, tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_run_mcap(sine_log, tmp_path_factory.mktemp('runs') / 'sine.mcap',
                          chunk_size=64 * 1024)


@pytest.fixture(scope='session')
def gait_fsm_log() -> RunLog:
    """The bench gait with the FSM and brake (section 7.5), 4 cycles of 2 s."""
    return simulate(load_scenario('bench_gait_fsm', [('reference.cycle_period_s', 2.0),
                                                     ('cycles', 4)]))


@pytest.fixture(scope='session')
def gait_fsm_mcap(gait_fsm_log: RunLog, tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_run_mcap(gait_fsm_log, tmp_path_factory.mktemp('runs') / 'gait_fsm.mcap',
                          chunk_size=64 * 1024)
