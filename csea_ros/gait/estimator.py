"""Cadence and phase of the person from heel-strike timing, with filtering (pure).

Why heel-strike timing and not an adaptive oscillator: the orthosis has a foot contact (the
brake FSM's own trigger, section 6.3), a heel strike is a sharp event whose time the detector
knows to a few milliseconds, and at a heel strike the person's phase is known exactly (an
integer).  One interval gives the new period, so a change of speed is followed within one or
two cycles, and a stop (no heel strike) or a start (the first one) is unambiguous.  An adaptive
frequency oscillator needs a continuous periodic input and several cycles to converge after a
change of speed, and it drifts when the person stands still.

Period: T_k = t_k - t_{k-1}, accepted inside [min_period_s, max_period_s] (a bounce is shorter,
a pause longer: the next interval starts afresh); filtered T <- T + gain (T_k - T), and the
prediction for the cycle that starts adds the trend, T + trend (T_k - T_{k-1}) (a person who
speeds up keeps speeding up for a step or two; without it the reference lags by the change of
one interval), bounded to [min_period_s, max_period_s].  Phase: at
heel strike k the person's phase is the integer nearest to the reference's phase there (the
reference follows the person within half a cycle), and after it n + (t - t_k) / T.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from ..model.params import ParameterError


@dataclass(frozen=True)
class EstimatorParams:
    gain: float = 1.0  # weight of the newest interval (1: no filtering; tuned on the
    # session of test/gait/test_session.py: heel-strike timing noise is a few ms, a change of
    # speed is tens of per cent)
    min_period_s: float = 0.7  # shorter intervals are bounces (Table 5.1: t_gc >= 1 s)
    max_period_s: float = 4.0  # a longer gap: the person paused; restart
    correction_cycles: float = 0.5  # the phase and cadence correction ramp, in cycles
    trend: float = 0.5  # extrapolate the change of the last two intervals (0: none)

    def validate(self) -> EstimatorParams:
        if not (math.isfinite(self.gain) and 0.0 < self.gain <= 1.0):
            raise ParameterError(f'estimator.gain: must lie in (0, 1], got {self.gain!r}')
        if not (math.isfinite(self.min_period_s) and 0 < self.min_period_s
                < self.max_period_s and math.isfinite(self.max_period_s)):
            raise ParameterError('estimator: need 0 < min_period_s < max_period_s')
        if not (math.isfinite(self.correction_cycles) and 0.05 <= self.correction_cycles <= 0.95):
            raise ParameterError('estimator.correction_cycles: must lie in [0.05, 0.95]')
        if not (math.isfinite(self.trend) and 0.0 <= self.trend <= 1.0):
            raise ParameterError('estimator.trend: must lie in [0, 1]')
        return self


@dataclass(frozen=True)
class HeelStrikeUpdate:
    t_s: float
    interval_s: float | None  # the accepted interval, None for the first / after a pause
    period_s: float | None  # the filtered period (None until known)
    predicted_s: float | None  # the period predicted for the cycle that starts


class CadenceEstimator:
    def __init__(self, params: EstimatorParams, initial_period_s: float | None = None) -> None:
        self.params = params.validate()
        self.period_s = initial_period_s
        self.predicted_s = initial_period_s
        self.last_s: float | None = None
        self.last_interval_s: float | None = None
        self.count = 0

    def reset(self, initial_period_s: float | None = None) -> None:
        self.period_s = self.predicted_s = initial_period_s
        self.last_s = self.last_interval_s = None

    def heel_strike(self, t_s: float) -> HeelStrikeUpdate | None:
        """A heel strike at ``t_s``; None when it is a bounce (ignored)."""
        if not math.isfinite(t_s):
            raise ValueError('estimator: non-finite heel strike time')
        p = self.params
        interval = None
        if self.last_s is not None:
            dt = t_s - self.last_s
            if dt < p.min_period_s:
                return None
            if dt <= p.max_period_s:
                interval = dt
                self.period_s = dt if self.period_s is None else \
                    self.period_s + p.gain * (dt - self.period_s)
                trend = 0.0 if self.last_interval_s is None else dt - self.last_interval_s
                self.predicted_s = min(max(self.period_s + p.trend * trend, p.min_period_s),
                                       p.max_period_s)
            self.last_interval_s = interval
        self.last_s = t_s
        self.count += 1
        return HeelStrikeUpdate(t_s, interval, self.period_s, self.predicted_s)

    def phase(self, t_s: float, phase_at_last: float) -> float | None:
        """The person's phase at ``t_s`` (cycles) given the integer phase of the last heel
        strike; None until a period and a heel strike are known."""
        if self.last_s is None or not self.predicted_s:
            return None
        return phase_at_last + (t_s - self.last_s) / self.predicted_s
