"""The machine's own timing floor: a bare 1 kHz loop (no ROS, no work) with the same absolute
deadlines as ``sim_plant``'s real-time loop, optionally SCHED_FIFO.

    .venv/bin/python benchmarks/platform_floor.py [--duration 5] [--priority 50]

Prints one JSON line: the figures of :func:`csea_ros.nodes.timing.timing_stats`, the same
function that counts the plant's and the bridge's loops (ticks, rate, jitter, missed periods,
on-time fraction), plus the stalls over 5 ms.  ``bench_graph`` runs it in the same session
as the graph, so the graph's real-time figures are read against what this machine gives a loop
that does nothing.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from csea_ros.nodes.timing import timing_stats  # noqa: E402  (numpy only, no ROS)


def bare_loop(duration_s: float, period_s: float = 1e-3) -> dict:
    ticks: list[int] = []
    next_t = time.monotonic()
    end = next_t + duration_s
    while next_t < end:
        ticks.append(time.monotonic_ns())
        next_t += period_s
        delay = next_t - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        elif delay < -period_s:  # after a stall: restart the deadlines (no burst)
            next_t = time.monotonic()
    out = timing_stats(ticks, [], int(round(period_s * 1e9)))
    out['stalls_over_5ms'] = int(np.sum(np.diff(np.asarray(ticks, dtype=np.int64)) > 5e6))
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument('--duration', type=float, default=5.0)
    ap.add_argument('--priority', type=int, default=0, help='SCHED_FIFO priority; 0 = normal')
    args = ap.parse_args(argv)
    out: dict = {'priority': args.priority, 'duration_s': args.duration}
    if args.priority:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(args.priority))
        except OSError as err:
            out['priority_error'] = str(err)
    out.update(bare_loop(args.duration))
    print(json.dumps(out))
    return 0


if __name__ == '__main__':
    sys.exit(main())
