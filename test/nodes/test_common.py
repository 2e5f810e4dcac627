"""Helpers of the node layer that need no running graph: the lockstep /clock decimation and
the real-time scheduling switch."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from csea_ros.model.params import ParameterError
from csea_ros.nodes.common import clock_period_steps, set_realtime_priority


@pytest.mark.parametrize(('period_s', 'rate_hz', 'steps'), [
    (0.01, 1000.0, 10), (0.0, 1000.0, 1), (0.0005, 1000.0, 1), (0.01, 250.0, 2),
    (0.012, 250.0, 3), (0.003, 1000.0, 3)])
def test_clock_period_is_whole_control_periods(period_s: float, rate_hz: float,
                                              steps: int) -> None:
    assert clock_period_steps(period_s, int(round(1e9 / rate_hz))) == steps


@pytest.mark.parametrize('bad', [-0.01, float('nan'), float('inf')])
def test_clock_period_rejects_bad_values(bad: float) -> None:
    with pytest.raises(ParameterError, match='clock_period_s'):
        clock_period_steps(bad, 1_000_000)


CHILD = """
import os, threading
from csea_ros.nodes.scheduling import set_realtime_priority
started, stop = threading.Event(), threading.Event()
t = threading.Thread(target=lambda: (started.set(), stop.wait()), daemon=True)
t.start()
started.wait()
failure = set_realtime_priority(7)
if failure is not None:
    print('unavailable', failure)
else:
    later = []
    t2 = threading.Thread(target=lambda: later.append(
        os.sched_getscheduler(0) == os.SCHED_FIFO and os.sched_getparam(0).sched_priority == 7))
    t2.start()
    t2.join()
    seen = []
    for x in os.listdir('/proc/self/task'):
        try:  # t2 may still be listed while it exits
            seen.append(os.sched_getscheduler(int(x)) == os.SCHED_FIFO
                        and os.sched_getparam(int(x)).sched_priority == 7)
        except ProcessLookupError:
            pass
    print(all(seen), later[0], len(seen))
stop.set()
t.join()
"""


def test_realtime_priority_reaches_every_thread_or_says_why() -> None:
    """In a child process (the test runner keeps its own scheduling): every thread alive when
    it is set, and one started after, runs SCHED_FIFO at the priority; without the capability
    the reason comes back and nothing changed."""
    root = Path(__file__).resolve().parents[2]
    r = subprocess.run([sys.executable, '-c', CHILD], capture_output=True, text=True,
                       timeout=60, cwd=root,
                       env={**os.environ, 'PYTHONPATH': os.pathsep.join(
                           [str(root), os.environ.get('PYTHONPATH', '')])})
    assert r.returncode == 0, r.stderr
    answer = r.stdout.strip()
    assert os.sched_getscheduler(0) == os.SCHED_OTHER  # the runner is untouched
    if answer.startswith('unavailable'):
        assert 'Error' in answer  # a reason, e.g. PermissionError: Operation not permitted
        return
    ok, later_ok, n_tasks = answer.split()
    assert (ok, later_ok) == ('True', 'True') and int(n_tasks) >= 2  # main + the helper
    assert set_realtime_priority(0) is not None and set_realtime_priority(99) is not None
