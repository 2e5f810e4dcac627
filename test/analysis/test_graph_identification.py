"""Identification through the ROS graph: csea-run records the identify_friction experiment (every
node a process, lockstep, MCAP), csea-analyze identify fits Eq 7.3 from the recording.

Tolerance as in test_identification (curve within 0.05 N m over 0.05-2 rad/s): the recorded
encoder angle and command are the ones of the in-process loop (the graph is lockstep)."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import ROOT, run_cli

from csea_ros.model.control import friction_torque
from csea_ros.model.params import load_system_params
from csea_ros.paths import config_dir

pytestmark = [pytest.mark.ros, pytest.mark.slow]


def test_friction_identified_from_a_csea_run_recording(tmp_path: Path) -> None:
    pytest.importorskip('rclpy')
    if not (ROOT / 'csea_ros' / 'cli' / 'run.py').is_file():
        pytest.skip('csea-run not available')
    env = dict(os.environ)
    env.update(ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               ROS_DOMAIN_ID=str(150 + (os.getpid() * 13 + 5) % 80), MPLBACKEND='Agg')
    env['PYTHONPATH'] = os.pathsep.join([str(ROOT)] + [p for p in env.get('PYTHONPATH', '')
                                                        .split(os.pathsep) if p])
    out = tmp_path / 'run'
    proc = subprocess.run([sys.executable, '-m', 'csea_ros.cli.run', '--scenario',
                           'identify_friction', '--set', 'reference.ramp_duration_s=10.0',
                           '--set', 'duration_s=11.0', '--out', str(out), '--no-plot'],
                          env=env, cwd=ROOT, capture_output=True, text=True, timeout=600)
    # exit 1 is expected: the detached pendulum hangs while the actuator turns, so the knee
    # "error" exceeds the stability limit; the recording is what counts
    assert proc.returncode in (0, 1), proc.stdout[-2000:] + proc.stderr[-2000:]
    mcap = out / 'run.mcap'
    assert mcap.is_file()
    # 11000 steps, more than the queues hold (LOCKSTEP_DEPTH 5000): the plant keeps within
    # max_recorder_lag_s of the recorder's progress, so not one sample is lost
    from csea_ros.analysis.bag import read_run
    from csea_ros.nodes.common import LOCKSTEP_DEPTH
    run = read_run(mcap)
    assert 11000 > LOCKSTEP_DEPTH
    for topic in ('joint_states', 'ground_contact', 'actuator_command', 'controller_state',
                  'sim/ground_truth'):
        assert run.message_count(topic) == 11000, topic
    params = tmp_path / 'identified.yaml'
    res = run_cli('identify', str(mcap), '--out', str(params))
    assert res.returncode == 0, res.stderr
    fr = load_system_params(params).actuator.friction
    true = load_system_params(config_dir() / 'params' / 'test_bench.yaml').actuator.friction
    speeds = np.linspace(0.05, 2.0, 200)
    assert np.abs(friction_torque(speeds, fr) - friction_torque(speeds, true)).max() < 0.05
