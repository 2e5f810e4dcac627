"""Fourier series of the gait cycle (section 4.1, Appendix A.1).

F(x) = a_0 + sum_n a_n cos(n w x) + b_n sin(n w x), n = 1..8, with x in percent of the gait cycle
and the base frequency w = 2 pi / 100 rad per percent.  Derivatives are analytic (the thesis
needs smooth velocities and accelerations; numeric differentiation of 1 %-spaced data is not).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

BASE_FREQUENCY_RAD_PER_PERCENT = 2.0 * math.pi / 100.0  # 0.0628 (section 4.1)


@dataclass(frozen=True)
class FourierSeries:
    """Truncated Fourier series in percent of the gait cycle."""

    a0: float
    a: tuple[float, ...]  # cosine coefficients a_1..a_N
    b: tuple[float, ...]  # sine coefficients b_1..b_N
    omega_rad_per_percent: float = BASE_FREQUENCY_RAD_PER_PERCENT

    def __post_init__(self) -> None:
        if len(self.a) != len(self.b):
            raise ValueError('Fourier series: a and b must have the same length')
        values = (self.a0, *self.a, *self.b, self.omega_rad_per_percent)
        if not all(math.isfinite(v) for v in values):
            raise ValueError('Fourier series: coefficients must be finite')
        if self.omega_rad_per_percent <= 0:
            raise ValueError('Fourier series: base frequency must be > 0')

    @property
    def order(self) -> int:
        return len(self.a)

    def derivatives(self, percent: np.ndarray | float, max_order: int = 2) -> np.ndarray:
        """Value and derivatives d^k F / d x^k for k = 0..max_order (x in percent).

        Returns an array of shape ``(max_order + 1,) + shape(percent)``.  The k-th derivative of
        cos(n w x) is (n w)^k cos(n w x + k pi / 2); likewise for sin.
        """
        x = np.asarray(percent, dtype=float)
        n = np.arange(1, self.order + 1, dtype=float)
        nw = n * self.omega_rad_per_percent
        phase = np.multiply.outer(x, nw)  # (..., N)
        a = np.asarray(self.a)
        b = np.asarray(self.b)
        out = np.empty((max_order + 1,) + x.shape)
        for k in range(max_order + 1):
            scale = nw ** k
            shift = k * math.pi / 2.0
            term = (a * scale) * np.cos(phase + shift) + (b * scale) * np.sin(phase + shift)
            out[k] = term.sum(axis=-1)
        out[0] += self.a0
        return out

    def __call__(self, percent: np.ndarray | float) -> np.ndarray:
        return self.derivatives(percent, 0)[0]

    def scaled(self, factor: float, offset: float = 0.0) -> FourierSeries:
        """factor * F + offset."""
        return FourierSeries(self.a0 * factor + offset, tuple(v * factor for v in self.a),
                             tuple(v * factor for v in self.b), self.omega_rad_per_percent)

    def to_dict(self) -> dict:
        return {'a0': self.a0, 'a': list(self.a), 'b': list(self.b),
                'omega_rad_per_percent': self.omega_rad_per_percent}

    @classmethod
    def from_dict(cls, data: dict) -> FourierSeries:
        return cls(float(data['a0']), tuple(float(v) for v in data['a']),
                   tuple(float(v) for v in data['b']),
                   float(data.get('omega_rad_per_percent', BASE_FREQUENCY_RAD_PER_PERCENT)))


@dataclass(frozen=True)
class FitResult:
    series: FourierSeries
    rms_error: float  # against the original samples, in the data's unit
    max_error: float


def fit_gait_cycle(percent: np.ndarray, values: np.ndarray, order: int = 8,
                   points_per_cycle: int = 1000, repetitions: int = 3) -> FitResult:
    """Fit as section 4.1 does: spline to ``points_per_cycle`` points per cycle, repeat the cycle
    ``repetitions`` times, least squares with the fixed base frequency 2 pi / 100 per percent,
    keep the middle cycle.

    ``percent`` must cover one cycle (0 .. 100 %, the sample at 100 % is the next heel strike and
    is used by the spline but not repeated).  The series is expressed with the middle cycle
    shifted to 0..100 %, so F(x) describes x in [0, 100).
    """
    percent = np.asarray(percent, dtype=float)
    values = np.asarray(values, dtype=float)
    if percent.ndim != 1 or percent.shape != values.shape or percent.size < 2 * order + 2:
        raise ValueError('fit_gait_cycle: need matching 1-D samples, more than 2 * order + 1')
    if not (np.all(np.isfinite(percent)) and np.all(np.isfinite(values))):
        raise ValueError('fit_gait_cycle: samples must be finite')
    if np.any(np.diff(percent) <= 0):
        raise ValueError('fit_gait_cycle: percent must increase strictly')
    if repetitions < 1 or repetitions % 2 == 0:
        raise ValueError('fit_gait_cycle: repetitions must be odd (a middle cycle is kept)')
    # local: scipy.interpolate takes 0.4 s to import, and only a fit needs it (a node that
    # evaluates a stored series, the recorder and the analysis would pay it at every start)
    from scipy.interpolate import CubicSpline

    period = 100.0
    spline = CubicSpline(percent, values)
    x_cycle = np.linspace(0.0, period, points_per_cycle, endpoint=False)
    y_cycle = spline(x_cycle)
    x_all = np.concatenate([x_cycle + k * period for k in range(repetitions)])
    y_all = np.tile(y_cycle, repetitions)
    w = BASE_FREQUENCY_RAD_PER_PERCENT
    n = np.arange(1, order + 1)
    phase = np.multiply.outer(x_all, n * w)
    design = np.hstack([np.ones((x_all.size, 1)), np.cos(phase), np.sin(phase)])
    coef, *_ = np.linalg.lstsq(design, y_all, rcond=None)
    # The middle cycle starts at x = (repetitions // 2) * 100; with the base frequency fixed to
    # one period per 100 % a shift by whole periods leaves the coefficients unchanged.
    series = FourierSeries(float(coef[0]), tuple(float(c) for c in coef[1:order + 1]),
                           tuple(float(c) for c in coef[order + 1:]), w)
    residual = series(percent) - values
    return FitResult(series, float(np.sqrt(np.mean(residual ** 2))),
                     float(np.max(np.abs(residual))))
