"""Helpers of the node layer that need no running graph: the lockstep /clock decimation and
the real-time scheduling switch."""
from __future__ import annotations

import os
import threading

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


def test_realtime_priority_reaches_every_thread_or_says_why() -> None:
    """In a child process (the test runner keeps its own scheduling): every thread alive when
    it is set, and one started after, runs SCHED_FIFO at the priority; without the capability
    the reason comes back and nothing changed."""
    read, write = os.pipe()
    pid = os.fork()
    if pid == 0:  # child
        code = 1
        try:
            started = threading.Event()
            stop = threading.Event()
            t = threading.Thread(target=lambda: (started.set(), stop.wait()))
            t.start()
            started.wait()
            failure = set_realtime_priority(7)
            if failure is not None:
                os.write(write, f'unavailable {failure}'.encode())
            else:
                later: list[int] = []
                t2 = threading.Thread(target=lambda: later.append(
                    os.sched_getscheduler(0) == os.SCHED_FIFO
                    and os.sched_getparam(0).sched_priority == 7))
                t2.start()
                t2.join()
                tasks = [int(x) for x in os.listdir('/proc/self/task')]
                ok = all(os.sched_getscheduler(x) == os.SCHED_FIFO
                         and os.sched_getparam(x).sched_priority == 7 for x in tasks)
                os.write(write, f'{ok} {later[0]} {len(tasks)}'.encode())
            stop.set()
            t.join()
            code = 0
        finally:
            os._exit(code)
    os.close(write)
    _, status = os.waitpid(pid, 0)
    answer = os.read(read, 200).decode()
    os.close(read)
    assert os.waitstatus_to_exitcode(status) == 0
    if answer.startswith('unavailable'):
        assert 'Error' in answer  # a reason, e.g. PermissionError: Operation not permitted
        assert os.sched_getscheduler(0) == os.SCHED_OTHER
        return
    ok, later_ok, n_tasks = answer.split()
    assert (ok, later_ok) == ('True', 'True') and int(n_tasks) >= 2  # main + the helper
    assert os.sched_getscheduler(0) == os.SCHED_OTHER  # the parent is untouched
    assert set_realtime_priority(0) is not None and set_realtime_priority(99) is not None
