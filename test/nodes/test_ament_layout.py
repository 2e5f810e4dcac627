"""``ros2 run csea_ros <name>`` would find every executable: the venv has the layout of a colcon
install prefix (ament index resource, share/csea_ros/package.xml, lib/csea_ros/<executables>),
and each executable starts from a clean PATH (--help, or a short run for the recorder)."""
from __future__ import annotations

import ast
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from helpers_nodes import REPO, domain_id

VENV = Path(sys.prefix)
NODES = {'gait_phase', 'reference', 'impedance_controller', 'sim_plant', 'recorder',
         'example_hlc'}
TOOLS = {'csea-sim', 'fit_gait', 'csea-run', 'csea-analyze', 'csea-design', 'csea-bridge'}


def _documented() -> dict[str, str]:
    tree = ast.parse((REPO / 'setup.py').read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Assign) and getattr(node.targets[0], 'id', '') == 'EXECUTABLES':
            return ast.literal_eval(node.value)
    raise AssertionError('EXECUTABLES not found in setup.py')


def _clean_env() -> dict[str, str]:
    return {'PATH': '/usr/bin:/bin', 'HOME': os.environ.get('HOME', '/tmp'),
            'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST', 'ROS_DOMAIN_ID': str(domain_id()),
            'AMENT_PREFIX_PATH': str(VENV), 'MPLBACKEND': 'Agg'}


def test_ament_index_layout() -> None:
    env = {**os.environ, 'AMENT_PREFIX_PATH': str(VENV)}
    code = ('from ament_index_python.packages import get_package_prefix as g; '
            "print(g('csea_ros'))")
    out = subprocess.run([sys.executable, '-c', code], env=env, capture_output=True, text=True,
                         timeout=30)
    assert out.returncode == 0, out.stderr
    prefix = Path(out.stdout.strip())
    assert prefix.resolve() == VENV.resolve()
    assert (prefix / 'share' / 'ament_index' / 'resource_index' / 'packages' / 'csea_ros').is_file()
    assert (prefix / 'share' / 'csea_ros' / 'package.xml').is_file()
    lib = prefix / 'lib' / 'csea_ros'
    executables = {p.name for p in lib.iterdir() if p.is_file() and os.access(p, os.X_OK)}
    documented = set(_documented())  # setup.py's EXECUTABLES: the one table of executables
    assert NODES | TOOLS <= documented  # other engineers' nodes (hardware_bridge, ...) too
    assert executables == documented


def test_one_name_per_executable() -> None:
    targets = list(_documented().values())
    assert sorted(targets) == sorted(set(targets)), 'two names for one entry point'


@pytest.mark.parametrize('name', sorted((NODES | TOOLS) - {'recorder'}))
def test_executable_starts_with_help(name: str) -> None:
    exe = VENV / 'lib' / 'csea_ros' / name
    r = subprocess.run([str(exe), '--help'], env=_clean_env(), capture_output=True, text=True,
                       timeout=60, cwd='/')
    assert r.returncode == 0, r.stderr
    assert 'usage' in r.stdout.lower()


def test_recorder_short_run(tmp_path: Path) -> None:
    exe = VENV / 'lib' / 'csea_ros' / 'recorder'
    out = tmp_path / 'r.mcap'
    proc = subprocess.Popen([str(exe), '--ros-args', '-p', f'output_path:={out}', '-p',
                             'topics:=[joint_states]'], env=_clean_env(),
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            start_new_session=True, cwd='/')
    try:
        for _ in range(200):
            if out.exists():
                break
            if proc.poll() is not None:
                break
            import time
            time.sleep(0.05)
        assert out.exists(), proc.stdout.read() if proc.poll() is not None else 'no file'
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGINT)
        rc = proc.wait(timeout=20)
    assert rc == 0
