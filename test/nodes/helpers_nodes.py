"""Helpers of the node tests: domains, environments, child processes (always terminated)."""
from __future__ import annotations

import itertools
import os
import signal
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
_counter = itertools.count()


def domain_id() -> int:
    """A ROS_DOMAIN_ID per test (150..229), from the pid so parallel pytest runs rarely meet."""
    return 150 + (os.getpid() * 7 + next(_counter)) % 80


def node_env(domain: int, **extra: str) -> dict[str, str]:
    env = dict(os.environ)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env['ROS_DOMAIN_ID'] = str(domain)
    env['PYTHONPATH'] = os.pathsep.join([str(REPO)] + [p for p in env.get(
        'PYTHONPATH', '').split(os.pathsep) if p])
    env['PYTHONUNBUFFERED'] = '1'
    env.update(extra)
    return env


def start_node(module: str, domain: int, *ros_args: str) -> subprocess.Popen:
    cmd = [sys.executable, '-m', module]
    if ros_args:
        cmd += ['--ros-args', *ros_args]
    return subprocess.Popen(cmd, env=node_env(domain), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)


def stop(proc: subprocess.Popen, timeout: float = 10.0) -> tuple[int, str, str]:
    """SIGINT the process group, wait, SIGKILL if needed; (returncode, stdout, stderr)."""
    if proc.poll() is None:
        try:
            os.killpg(proc.pid, signal.SIGINT)
        except ProcessLookupError:
            pass
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        out, err = proc.communicate(timeout=5)
    return proc.returncode, out, err
