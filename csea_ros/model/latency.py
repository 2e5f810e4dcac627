"""Age of a sample and compensation of the reference's age by its derivatives.

A reference sample stamped t_r that reaches the controller at t_r + a is carried forward to the
control instant with its analytic derivatives (the reference node publishes them, Eq 6.24 and
its time derivatives), a second-order Taylor step per quantity:

    x(t_r + a) ~ x + a x' + a^2/2 x''      x'(t_r + a) ~ x' + a x''      x''(t_r + a) ~ x''

so topic latency adds no first- or second-order tracking error; the remainder is
a^3/6 x''' (for a = 1 ms and the thesis gait, below 1e-7 rad).  An age of exactly zero returns the
sample unchanged (bit-identical to using it directly), which is what lockstep runs rely on.
Pure functions, no ROS.
"""
from __future__ import annotations

import math

from .control import ReferencePoint


def sample_age_s(now_ns: int, stamp_ns: int) -> float:
    """Age of a sample stamped ``stamp_ns`` at time ``now_ns`` (s); never negative (a clock that
    lags its sample, e.g. /clock arriving after the data, counts as age 0)."""
    return max(0.0, (int(now_ns) - int(stamp_ns)) * 1e-9)


def is_stale(age_s: float, max_age_s: float) -> bool:
    """True when a sample may no longer be used (older than ``max_age_s`` or age not finite)."""
    return not (math.isfinite(age_s) and age_s <= max_age_s)


def _taylor(d: tuple[float, float, float], a: float) -> tuple[float, float, float]:
    x, v, acc = d
    return (x + a * v + 0.5 * a * a * acc, v + a * acc, acc)


def advance_reference(rp: ReferencePoint, age_s: float) -> ReferencePoint:
    """The reference ``rp`` carried forward by ``age_s`` seconds (see the module docstring).

    Knee trajectory, desired external torque and desired actuator trajectory (Eq 6.24) are each
    advanced by their own derivatives; the gait progress advances by age / cycle period (mod 1)
    for a periodic reference.
    """
    if not math.isfinite(age_s):
        raise ValueError(f'reference age must be finite, got {age_s!r}')
    if age_s == 0.0:
        return rp
    progress = rp.progress
    if math.isfinite(rp.cycle_period_s) and rp.cycle_period_s > 0.0:
        progress = (progress + age_s / rp.cycle_period_s) % 1.0
    return ReferencePoint(_taylor(rp.knee, age_s), _taylor(rp.torque, age_s),
                          _taylor(rp.actuator, age_s), progress, rp.cycle_period_s)


def reference_is_finite(rp: ReferencePoint) -> bool:
    """Every value of the reference is finite (the cycle period may be inf: non-periodic)."""
    values = (*rp.knee, *rp.torque, *rp.actuator, rp.progress)
    return all(math.isfinite(v) for v in values) and not math.isnan(rp.cycle_period_s)
