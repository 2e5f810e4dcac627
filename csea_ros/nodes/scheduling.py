"""Executor and scheduling of a node process (no model imports: the recorder uses them too).

``make_executor``: the executor every node spins.  ``realtime_priority``: SCHED_FIFO for every
thread of a node's process, declared by :func:`declare_realtime_priority` and applied by
:func:`apply_realtime_priority` once the executor exists (the DDS and executor threads are
there then; threads started later inherit it).
"""
from __future__ import annotations

import os
from typing import Any

from rcl_interfaces.msg import IntegerRange, ParameterDescriptor, ParameterType


def make_executor() -> Any:
    """EventsExecutor where available (lower latency), else SingleThreadedExecutor."""
    try:
        from rclpy.experimental import EventsExecutor
        return EventsExecutor()
    except ImportError:
        from rclpy.executors import SingleThreadedExecutor
        return SingleThreadedExecutor()


REALTIME_PRIORITY_MAX = 98  # 99 is left to the kernel's own watchdog threads


def declare_realtime_priority(node: Any) -> int:
    """Declare ``realtime_priority`` (read-only) and return it, validated.

    0: normal scheduling.  1..98: SCHED_FIFO at that priority for every thread of the node's
    process (set by :func:`main_for` once the executor exists), as ros2_control's controller
    manager does for its loop (priority 50): on a loaded machine the control path then
    preempts the recorder and the analysis instead of queueing behind them.  Needs
    CAP_SYS_NICE (root, or an rtprio limit in /etc/security/limits.conf); without it the node
    warns and runs at normal priority.  The kernel's RT throttling
    (/proc/sys/kernel/sched_rt_runtime_us, 95 % by default) keeps a runaway loop from locking
    the machine."""
    node.declare_parameter('realtime_priority', 0, ParameterDescriptor(
        description='0 = normal scheduling; 1..98 = SCHED_FIFO priority of every thread of '
        'this process (needs CAP_SYS_NICE; warns and runs normally without)',
        type=ParameterType.PARAMETER_INTEGER, read_only=True,
        integer_range=[IntegerRange(from_value=0, to_value=REALTIME_PRIORITY_MAX, step=1)]))
    return int(node.get_parameter('realtime_priority').value)


def set_realtime_priority(priority: int) -> str | None:
    """SCHED_FIFO ``priority`` for every thread of this process (Linux: each task of
    /proc/self/task); threads started later inherit it.  None on success, else the reason."""
    if not 1 <= priority <= REALTIME_PRIORITY_MAX:
        return f'priority {priority} outside 1..{REALTIME_PRIORITY_MAX}'
    if not hasattr(os, 'sched_setscheduler'):
        return 'no sched_setscheduler on this platform'
    try:
        tids = [int(t) for t in os.listdir('/proc/self/task')]
    except OSError:
        tids = [0]
    param = os.sched_param(priority)
    for tid in tids:
        try:
            os.sched_setscheduler(tid, os.SCHED_FIFO, param)
        except ProcessLookupError:  # a thread that ended meanwhile
            continue
        except OSError as err:
            return f'{type(err).__name__}: {err.strerror}'
    return None


def apply_realtime_priority(node: Any) -> None:
    """Set ``node.realtime_priority`` (0 = leave the scheduling alone) for this process and log
    what came of it."""
    priority = int(getattr(node, 'realtime_priority', 0))
    if not priority:
        return
    failure = set_realtime_priority(priority)
    if failure is None:
        node.get_logger().info(f'real-time scheduling: SCHED_FIFO priority {priority}')
    else:
        node.get_logger().warning(f'real-time scheduling not available ({failure}): running '
                                  'at normal priority')
