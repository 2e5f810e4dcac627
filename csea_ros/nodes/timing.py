"""Timing of a periodic loop (no ROS): the figures used by ``sim_plant``, ``hardware_bridge`` and
``benchmarks/platform_floor.py``, so the graph and the machine's floor are counted alike, and
the stall-aware input age behind the command watchdogs of ``sim_plant`` and ``hardware_bridge``."""
from __future__ import annotations

import threading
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


class InputAge:
    """Age of a loop's latest input counted in the loop's own running time.

    A watchdog asks "how long has the loop run without a new command?".  When the consuming
    process itself is frozen (this VM freezes whole processes for 80-300 ms), the producer's
    messages wait in DDS and arrive only after the loop's first tick on waking; measured on the
    wall clock that tick would blame the producer for the consumer's own stall.  Here a tick
    interval longer than ``stall_after_periods`` periods counts as a stall of its length minus
    one period, and only the part of it after the input's arrival is taken off the input's
    age.  A producer that is really gone is still caught: its age grows with every period the
    loop runs.  The stall itself is the loop's own fault, counted by :func:`timing_stats` and,
    on the bench, caught by the drive's heartbeat consumer.

    ``max_credit_s`` bounds what is taken off one input's age, so a watchdog of timeout T with
    ``max_credit_s`` = T latches a silent producer within 2 T of wall time however the loop is
    starved (a loop that is late by more than two periods on every tick would otherwise stretch
    the watchdog without bound).

    Thread-safe (inputs arrive on the executor's thread, ticks on the loop's); seconds of one
    monotonic clock.
    """

    def __init__(self, period_s: float, max_credit_s: float,
                 stall_after_periods: float = 2.0) -> None:
        if not period_s > 0.0 or not stall_after_periods >= 1.0 or not max_credit_s >= 0.0:
            raise ValueError('InputAge: period_s must be > 0, max_credit_s >= 0 and '
                             'stall_after_periods >= 1')
        self.period_s = float(period_s)
        self.max_credit_s = float(max_credit_s)
        self.stall_after_s = float(stall_after_periods) * self.period_s
        self._lock = threading.Lock()
        self._arrival: float | None = None
        self._credit_s = 0.0  # stall time since the arrival
        self._last_tick: float | None = None
        self.stalled_s = 0.0  # all stall time seen (diagnostics)

    def arrived(self, now: float) -> None:
        """Note that the input arrived at ``now`` (monotonic seconds)."""
        with self._lock:
            self._arrival, self._credit_s = now, 0.0

    def loop_tick(self, now: float) -> None:
        """Note a loop tick at ``now``; a gap since the last tick longer than the stall limit is
        the loop's own stall, and its part after the latest arrival is taken off the age."""
        with self._lock:
            last, self._last_tick = self._last_tick, now
            if last is None or now - last <= self.stall_after_s:
                return
            stall_start = last + self.period_s
            self.stalled_s += now - stall_start
            if self._arrival is not None:
                self._credit_s += max(0.0, now - max(stall_start, self._arrival))

    def age(self, now: float) -> float | None:
        """Seconds the loop has run since the latest input (None before the first)."""
        with self._lock:
            if self._arrival is None:
                return None
            return max(0.0, now - self._arrival - min(self._credit_s, self.max_credit_s))
