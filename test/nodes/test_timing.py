"""Loop timing figures (csea_ros.nodes.timing): the plant's, the bridge's and the machine-floor
benchmark's periods are counted by this one function."""
from __future__ import annotations

import pytest

from csea_ros.nodes.timing import timing_stats

T = 1_000_000  # 1 ms in ns


def test_missed_periods_and_on_time_fraction_from_known_gaps() -> None:
    # 100 intervals: 97 of T, one of 1.4 T (late, not missed), one of 2 T, one of 10 T
    dts = [T] * 97 + [int(1.4 * T), 2 * T, 10 * T]
    ticks = [0]
    for d in dts:
        ticks.append(ticks[-1] + d)
    out = timing_stats(ticks, [200_000, 400_000, 1_200_000], T)
    assert out['ticks'] == 101
    assert out['missed_periods'] == 2
    assert out['on_time_fraction'] == pytest.approx(0.98)
    assert out['missed_total'] == 1 + 9  # the periods lost inside the two gaps
    assert out['jitter_us']['max'] == pytest.approx(9000.0)
    assert out['rate_hz'] == pytest.approx(100 / (sum(dts) * 1e-9))
    assert out['latency_us']['max'] == pytest.approx(1200.0) and out['latency_us']['n'] == 3


def test_too_few_ticks_give_counts_only() -> None:
    out = timing_stats([0, T], [], T)
    assert out == {'ticks': 2, 'period_s': 1e-3}
