"""Loop timing figures (csea_ros.nodes.timing): the plant's, the bridge's and the machine-floor
benchmark's periods are counted by this one function."""
from __future__ import annotations

import pytest

from csea_ros.nodes.timing import InputAge, timing_stats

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


def _ticks(age: InputAge, start: float, stop: float, period: float) -> float:
    t = start
    while t < stop - 1e-12:
        age.loop_tick(t)
        t += period
    return t


def test_input_age_grows_while_the_loop_runs_without_inputs() -> None:
    age = InputAge(0.004, max_credit_s=1.0)
    assert age.age(0.0) is None  # not armed
    age.arrived(0.0)
    t = _ticks(age, 0.0, 0.5, 0.004)  # the producer is gone, the loop runs on time
    assert age.age(t) == pytest.approx(t, abs=1e-9)
    assert age.stalled_s == 0.0


def test_a_stall_of_the_loop_itself_is_not_the_producers_silence() -> None:
    age = InputAge(0.004, max_credit_s=1.0)
    _ticks(age, 0.0, 0.1, 0.004)
    age.arrived(0.0995)  # the last command before the consumer froze
    age.loop_tick(0.1)
    age.loop_tick(0.4)  # 300 ms frozen; the queued commands are not yet delivered
    # wall age 300.5 ms; running time since the arrival: 0.5 ms + one period
    assert age.age(0.4) == pytest.approx(0.0005 + 0.004, abs=1e-9)
    assert age.stalled_s == pytest.approx(0.3 - 0.004)
    # a producer that is really gone is caught by the periods the loop then runs
    t = _ticks(age, 0.404, 0.704, 0.004)
    assert age.age(t) == pytest.approx(t - 0.0995 - (0.3 - 0.004), abs=1e-9)
    assert age.age(t) > 0.3


def test_only_loop_running_time_after_the_arrival_counts() -> None:
    age = InputAge(0.004, max_credit_s=1.0)
    age.loop_tick(0.0)
    age.arrived(0.2)  # the callback ran while the loop thread was late (window 4-300 ms)
    age.loop_tick(0.3)
    assert age.age(0.3) == pytest.approx(0.0, abs=1e-9)  # the loop has not run since
    age.loop_tick(0.304)
    age.loop_tick(0.308)
    assert age.age(0.308) == pytest.approx(0.008, abs=1e-9)
    age.arrived(0.31)  # a new input starts from zero credit
    age.loop_tick(0.312)
    assert age.age(0.312) == pytest.approx(0.002, abs=1e-9)


def test_jitter_below_the_stall_threshold_is_wall_time() -> None:
    age = InputAge(0.001, max_credit_s=1.0, stall_after_periods=2.0)
    age.loop_tick(0.0)
    age.arrived(0.0)
    age.loop_tick(0.0019)  # 1.9 periods: late, not a stall
    assert age.age(0.0019) == pytest.approx(0.0019)
    with pytest.raises(ValueError):
        InputAge(0.0, max_credit_s=1.0)
    with pytest.raises(ValueError):
        InputAge(0.001, max_credit_s=1.0, stall_after_periods=0.5)
    with pytest.raises(ValueError):
        InputAge(0.001, max_credit_s=float('nan'))


def test_a_chronically_late_loop_cannot_stretch_the_watchdog_past_the_credit_cap() -> None:
    # 4 ms period, every tick 10 ms late-ish (2.5 periods: a "stall" each time), producer gone
    timeout = 0.3
    capped, uncapped = InputAge(0.004, max_credit_s=timeout), InputAge(0.004, max_credit_s=1e9)
    for a in (capped, uncapped):
        a.arrived(0.0)
    t, trip = 0.0, {}
    while t < 2.0:
        for name, a in (('capped', capped), ('uncapped', uncapped)):
            a.loop_tick(t)
            age = a.age(t)
            assert age is not None and age >= t - timeout - 1e-9 or name == 'uncapped'
            if age > timeout and name not in trip:
                trip[name] = t
        t += 0.010
    # running time grows 4 ms per 10 ms tick: uncapped 0.75 s, capped within 2 T of wall time
    assert trip['uncapped'] == pytest.approx(0.76, abs=0.011)
    assert trip['capped'] <= 2 * timeout + 0.010 + 1e-9
