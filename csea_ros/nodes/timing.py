"""Timing figures of a periodic loop (no ROS: used by ``sim_plant``, ``hardware_bridge`` and
``benchmarks/platform_floor.py``, so the graph and the machine's floor are counted alike)."""
from __future__ import annotations

from typing import Any

import numpy as np


def timing_stats(tick_wall_ns: list[int], latency_ns: list[int], period: int) -> dict:
    """Achieved rate, period jitter (deviation of the tick interval from T), missed periods
    (intervals above 1.5 T; ``on_time_fraction`` = the other intervals' share), periods lost
    in stalls and latency percentiles.  ``period`` in ns."""
    ticks = np.asarray(tick_wall_ns, dtype=np.int64)
    out: dict[str, Any] = {'ticks': int(ticks.size), 'period_s': period * 1e-9}
    if ticks.size > 2:
        dt = np.diff(ticks).astype(float)
        jitter = np.abs(dt - period) * 1e-3  # us
        missed = int(np.sum(dt > 1.5 * period))
        out.update({
            'rate_hz': float((ticks.size - 1) / ((ticks[-1] - ticks[0]) * 1e-9)),
            'jitter_us': {'p50': float(np.percentile(jitter, 50)),
                          'p99': float(np.percentile(jitter, 99)), 'max': float(jitter.max())},
            'missed_periods': missed,
            'on_time_fraction': 1.0 - missed / dt.size,
            'missed_total': int(np.sum(np.maximum(np.round(dt / period) - 1, 0))),
        })
    lat = np.asarray(latency_ns, dtype=float) * 1e-3
    if lat.size:
        out['latency_us'] = {'p50': float(np.percentile(lat, 50)),
                             'p99': float(np.percentile(lat, 99)), 'max': float(lat.max()),
                             'n': int(lat.size)}
    return out
