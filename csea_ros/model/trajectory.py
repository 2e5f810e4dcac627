"""The reference as a trajectory that reaches ahead, sampled by the controller every period.

As ros2_control's joint trajectory controller receives a ``trajectory_msgs/JointTrajectory`` and
samples it locally, the ``reference`` node publishes segments of the reference (knee trajectory,
desired external torque tau_ext,d and the desired actuator trajectory of Eq 6.24, each with its
first two time derivatives) on a uniform grid that reaches ``reference_horizon_s`` ahead, and the
controller samples the newest one.  A reference outage shorter than the horizon then changes
nothing: the reference leaves the hard real-time path.

Sampling between two knots is the quintic Hermite interpolant of value, first and second
derivative at both ends (exact for polynomials of degree 5; for the 8th-order gait Fourier series
at a 5 ms spacing the error is below 1e-9 rad); at a knot the knot's values are returned
unchanged, so a lockstep run, whose knots lie on the control grid, reproduces the in-process loop
bit for bit.  Times are integer nanoseconds on the clock of the samples' stamps.  Pure numpy and
Python, no ROS.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .control import ReferencePoint
from .reference import ReferenceSamples

# Rows of a segment's value table: (value, rate, acceleration) of knee, torque and actuator.
_ROWS = 9


@dataclass
class ReferenceSegment:
    """Reference samples at ``start_ns + i spacing_ns`` (i = 0..n-1).

    ``values`` has shape (9, n): knee angle, velocity, acceleration; tau_ext,d, rate, second
    derivative; theta_a,d, velocity, acceleration.  ``progress`` and ``contact_expected`` have
    shape (n,); ``cycle_period_s`` is inf for a non-periodic reference.
    """

    start_ns: int
    spacing_ns: int
    values: np.ndarray
    progress: np.ndarray
    contact_expected: np.ndarray
    cycle_period_s: float

    def __post_init__(self) -> None:
        n = self.values.shape[1] if self.values.ndim == 2 else -1
        if self.values.shape[0] != _ROWS or n < 1:
            raise ValueError(f'reference segment: values must have shape (9, n >= 1), got '
                             f'{self.values.shape}')
        if self.spacing_ns <= 0:
            raise ValueError(f'reference segment: spacing must be > 0 ns, got {self.spacing_ns}')
        if self.progress.shape != (n,) or self.contact_expected.shape != (n,):
            raise ValueError('reference segment: progress and contact need one value per sample')
        if not (np.all(np.isfinite(self.values)) and np.all(np.isfinite(self.progress))):
            raise ValueError('reference segment: every value must be finite')
        if math.isnan(self.cycle_period_s) or self.cycle_period_s <= 0:
            raise ValueError(f'reference segment: cycle period must be > 0 (inf: non-periodic), '
                             f'got {self.cycle_period_s!r}')

    @property
    def count(self) -> int:
        return int(self.values.shape[1])

    @property
    def end_ns(self) -> int:
        """Time of the last sample (ns)."""
        return self.start_ns + (self.count - 1) * self.spacing_ns


def segment_from_samples(start_ns: int, spacing_ns: int, r: ReferenceSamples,
                         contact: np.ndarray) -> ReferenceSegment:
    """A segment from the model's vectorised evaluation at the knot times."""
    values = np.concatenate([np.atleast_2d(r.knee.T).T.reshape(3, -1),
                             np.atleast_2d(r.torque.T).T.reshape(3, -1),
                             np.atleast_2d(r.actuator.T).T.reshape(3, -1)])
    return ReferenceSegment(int(start_ns), int(spacing_ns), values,
                            np.asarray(r.progress, dtype=float).reshape(-1),
                            np.asarray(contact, dtype=bool).reshape(-1), float(r.cycle_period_s))


def _hermite5(p0: float, v0: float, a0: float, p1: float, v1: float, a1: float, h: float,
              s: float) -> tuple[float, float, float]:
    """Quintic Hermite interpolant on [0, h] at s h (0 < s < 1): value, rate, acceleration."""
    s2, s3 = s * s, s * s * s
    s4, s5 = s3 * s, s3 * s2
    # basis of the value and its derivatives with respect to s
    h0 = 1 - 10 * s3 + 15 * s4 - 6 * s5
    h1 = s - 6 * s3 + 8 * s4 - 3 * s5
    h2 = 0.5 * (s2 - 3 * s3 + 3 * s4 - s5)
    h3 = 0.5 * (s3 - 2 * s4 + s5)
    h4 = -4 * s3 + 7 * s4 - 3 * s5
    h5 = 10 * s3 - 15 * s4 + 6 * s5
    d0 = -30 * s2 + 60 * s3 - 30 * s4
    d1 = 1 - 18 * s2 + 32 * s3 - 15 * s4
    d2 = 0.5 * (2 * s - 9 * s2 + 12 * s3 - 5 * s4)
    d3 = 0.5 * (3 * s2 - 8 * s3 + 5 * s4)
    d4 = -12 * s2 + 28 * s3 - 15 * s4
    dd0 = -60 * s + 180 * s2 - 120 * s3
    dd1 = -36 * s + 96 * s2 - 60 * s3
    dd2 = 0.5 * (2 - 18 * s + 36 * s2 - 20 * s3)
    dd3 = 0.5 * (6 * s - 24 * s2 + 20 * s3)
    dd4 = -24 * s + 84 * s2 - 60 * s3
    hv0, hv1 = h * v0, h * v1
    ha0, ha1 = h * h * a0, h * h * a1
    x = h0 * p0 + h1 * hv0 + h2 * ha0 + h3 * ha1 + h4 * hv1 + h5 * p1
    dx = (d0 * p0 + d1 * hv0 + d2 * ha0 + d3 * ha1 + d4 * hv1 - d0 * p1) / h
    ddx = (dd0 * p0 + dd1 * hv0 + dd2 * ha0 + dd3 * ha1 + dd4 * hv1 - dd0 * p1) / (h * h)
    return x, dx, ddx


@dataclass
class GridSamples:
    """The reference at the samples of a segment ahead of now (lists, for the controller's knot
    loop): the first at ``first_ns``, then every ``spacing_ns``."""

    first_ns: int
    spacing_ns: int
    t_s: list[float]
    knee_angle: list[float]
    actuator_angle: list[float]
    actuator_velocity: list[float]
    actuator_acceleration: list[float]
    progress: list[float]
    contact_expected: list[bool]
    cycle_period_s: float


class ReferenceBuffer:
    """The reference the controller holds: the newest segment, with the part of older segments
    before it (a lockstep segment continues the previous one; a real-time segment overlaps it and
    replaces it from its first sample on)."""

    def __init__(self) -> None:
        self.segments: list[ReferenceSegment] = []

    def clear(self) -> None:
        self.segments = []

    def insert(self, seg: ReferenceSegment) -> None:
        """Add a segment; it replaces everything from its first sample on."""
        keep = [s for s in self.segments if s.start_ns < seg.start_ns]
        # Older segments that end well before the new one are no longer needed by a sampler
        # that only moves forward; keep the last one as the part before seg.start_ns.
        self.segments = keep[-1:] + [seg]

    @property
    def end_ns(self) -> int | None:
        """Time of the last sample held (ns), or None when empty."""
        return self.segments[-1].end_ns if self.segments else None

    def covers(self, t_ns: int) -> bool:
        return any(s.start_ns <= t_ns <= s.end_ns for s in self.segments)

    def _segment(self, t_ns: int) -> ReferenceSegment | None:
        for seg in reversed(self.segments):
            if seg.start_ns <= t_ns <= seg.end_ns:
                return seg
        return None

    def sample(self, t_ns: int) -> ReferencePoint | None:
        """The reference at ``t_ns``, or None outside the samples held."""
        seg = self._segment(t_ns)
        if seg is None:
            return None
        offset = t_ns - seg.start_ns
        i, rem = divmod(offset, seg.spacing_ns)
        v = seg.values
        if rem == 0:  # on a knot: its values, unchanged
            col = v[:, i].tolist()
            progress = float(seg.progress[i])
        else:
            h = seg.spacing_ns * 1e-9
            s = rem / seg.spacing_ns
            a, b = v[:, i].tolist(), v[:, i + 1].tolist()
            col = []
            for q in range(0, _ROWS, 3):
                col.extend(_hermite5(a[q], a[q + 1], a[q + 2], b[q], b[q + 1], b[q + 2], h, s))
            progress = float(seg.progress[i])
            if math.isfinite(seg.cycle_period_s):
                progress = (progress + rem * 1e-9 / seg.cycle_period_s) % 1.0
        return ReferencePoint((col[0], col[1], col[2]), (col[3], col[4], col[5]),
                              (col[6], col[7], col[8]), progress, seg.cycle_period_s)

    def knots_after(self, t_ns: int, count: int) -> GridSamples:
        """Up to ``count`` of the newest segment's own samples after ``t_ns`` (the law's knots
        ahead: exact values, no interpolation), with the time of the first."""
        seg = self._segment(t_ns)
        if seg is None or count <= 0:
            return GridSamples(0, 0, [], [], [], [], [], [], [], math.inf)
        i0 = (t_ns - seg.start_ns) // seg.spacing_ns + 1
        i1 = min(seg.count, i0 + count)
        if i0 >= i1:
            return GridSamples(0, 0, [], [], [], [], [], [], [], math.inf)
        first_ns = seg.start_ns + i0 * seg.spacing_ns
        v = seg.values[:, i0:i1]
        t = ((first_ns + np.arange(i1 - i0, dtype=np.int64) * seg.spacing_ns) * 1e-9).tolist()
        return GridSamples(first_ns, seg.spacing_ns, t, v[0].tolist(), v[6].tolist(),
                           v[7].tolist(), v[8].tolist(), seg.progress[i0:i1].tolist(),
                           seg.contact_expected[i0:i1].tolist(), seg.cycle_period_s)

    def contact_expected(self, t_ns: int) -> bool:
        """The reference's expected ground contact at the knot at or before ``t_ns``."""
        seg = self._segment(t_ns)
        if seg is None:
            return False
        return bool(seg.contact_expected[(t_ns - seg.start_ns) // seg.spacing_ns])
