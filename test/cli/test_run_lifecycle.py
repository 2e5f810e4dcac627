"""A run always ends cleanly: a killed ``csea-run`` takes its nodes with it (PR_SET_PDEATHSIG:
they shut down in order and the recording is complete), and a launch on a domain where a graph
is already running is refused."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip('rclpy')
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'nodes'))
from helpers_nodes import REPO, domain_id, node_env, stop  # noqa: E402

pytestmark = [pytest.mark.ros, pytest.mark.fault]


def _processes_with(text: str) -> list[int]:
    """PIDs whose command line contains ``text`` (the run's params file names the run)."""
    out = []
    for d in Path('/proc').iterdir():
        if not d.name.isdigit():
            continue
        try:
            if text.encode() in (d / 'cmdline').read_bytes():
                out.append(int(d.name))
        except OSError:
            continue
    return out


def _wait_for(cond, timeout_s: float) -> bool:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if cond():
            return True
        time.sleep(0.05)
    return bool(cond())


def test_a_killed_launcher_takes_its_nodes_with_it_and_keeps_the_recording(tmp_path: Path):
    out = tmp_path / 'run'
    proc = subprocess.Popen([sys.executable, '-m', 'csea_ros.cli.run', '--scenario', 'thesis_sim',
                             '--mode', 'realtime', '--set', 'cycles=30', '--out', str(out),
                             '--no-plot'], env=node_env(domain_id()), cwd=REPO,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    params = str(out / 'params.yaml')
    try:
        log = out / 'sim_plant.log'
        assert _wait_for(lambda: log.exists() and 'graph ready: starting' in log.read_text(),
                         60.0), 'the run did not start'
        time.sleep(1.0)  # a second of recording
        nodes = [p for p in _processes_with(params) if p != proc.pid]
        assert len(nodes) >= 5, nodes  # plant, reference, controller, gait_phase, recorder
        proc.send_signal(signal.SIGKILL)  # no chance to stop its children
        proc.wait(5)
        assert _wait_for(lambda: not _processes_with(params), 20.0), \
            f'orphans left running: {_processes_with(params)}'
    finally:
        if proc.poll() is None:
            proc.kill()
        for pid in _processes_with(params):
            os.kill(pid, signal.SIGKILL)
    # the recorder got SIGTERM: an orderly close, the second of data readable and complete
    from csea_ros.analysis.bag import read_run
    run = read_run(out / 'run.mcap')
    assert run.complete
    assert run.message_count('joint_states') > 500


def test_a_launch_on_a_busy_domain_is_refused(tmp_path: Path) -> None:
    domain = domain_id()
    node = subprocess.Popen([sys.executable, '-m', 'csea_ros.nodes.gait_phase_node', '--ros-args',
                             '--params-file', str(REPO / 'config' / 'nodes' / 'gait_phase.yaml')],
                            env=node_env(domain), cwd=REPO, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, start_new_session=True)
    try:
        time.sleep(2.0)  # up and discoverable
        assert node.poll() is None
        r = subprocess.run([sys.executable, '-m', 'csea_ros.cli.run', '--scenario', 'thesis_sim',
                            '--set', 'cycles=1', '--out', str(tmp_path / 'run'), '--no-plot'],
                           env=node_env(domain), cwd=REPO, capture_output=True, text=True,
                           timeout=60)
        assert r.returncode == 2, r.stdout + r.stderr
        assert 'already has a graph running' in r.stderr and 'gait_phase' in r.stderr
        assert not (tmp_path / 'run' / 'run.mcap').exists()
    finally:
        stop(node)
