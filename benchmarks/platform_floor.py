"""The machine's own timing floor: a bare 1 kHz loop (no ROS, no work) with the same absolute
deadlines as ``sim_plant``'s real-time loop, optionally SCHED_FIFO.

    .venv/bin/python benchmarks/platform_floor.py [--duration 5] [--priority 50]

Prints one JSON line: ticks, on-time fraction (intervals <= 1.5 T), missed periods, interval
p50/p99/max.  ``bench_graph`` runs it in the same session as the graph, so the graph's
real-time figures are read against what this machine gives a loop that does nothing.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np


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
    dt = np.diff(np.asarray(ticks, dtype=np.int64)) * 1e-9
    missed = int(np.sum(dt > 1.5 * period_s))
    return {'ticks': len(ticks), 'missed_periods': missed,
            'on_time_fraction': 1.0 - missed / max(1, dt.size),
            'interval_ms': {'p50': float(np.percentile(dt, 50) * 1e3),
                            'p99': float(np.percentile(dt, 99) * 1e3),
                            'max': float(dt.max() * 1e3)},
            'stalls_over_5ms': int(np.sum(dt > 5e-3))}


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
