"""Test trajectories of the identification experiments of section 7.3 (pure numpy, no ROS).

* :class:`StaircaseTrajectory`: a sequence of constant angles, each held for ``hold_s``, joined
  by smooth transitions.  Section 7.3 positions the actuator "from 0 deg to 30 deg, then to
  -30 deg and back to 0 deg in increments of 1 deg and fixed for 4 s" to measure the series
  stiffness (Eq 7.6); the static holds of the pendulum for its mass moment (Eq 7.1) use the same
  trajectory with a few larger steps.  :func:`staircase_levels` builds that level sequence.
* :class:`VelocityRampTrajectory`: the friction experiment of section 7.3, a desired velocity
  rising linearly from 0 to +v_max, falling to -v_max and rising back to 0 (2.1 rad/s in 960 s in
  the thesis); the angle is its exact integral, so continuous rotation needs a detached load.

Both follow the ``KneeTrajectory`` protocol of :mod:`csea_ros.model.reference`: ``derivatives``
returns the angle and its analytic time derivatives up to ``max_order`` (the pendulum torque
model of section 7.5 needs four), never numerical differences.

A transition from level a to level b takes ``transition_s`` and follows the C3 "smootherstep"
polynomial s(u) = 35 u^4 - 84 u^5 + 70 u^6 - 20 u^7, whose first three derivatives vanish at both
ends: velocity, acceleration and jerk of the reference are continuous, its fourth derivative is
bounded (the reference torque tau_ext,d = I_p theta_dd + m_p l g sin theta stays smooth).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

# s(u) = 35 u^4 - 84 u^5 + 70 u^6 - 20 u^7 and its derivatives, as polynomial coefficients in u
# (highest power first, numpy.polyval order).
_SMOOTH = np.array([-20.0, 70.0, -84.0, 35.0, 0.0, 0.0, 0.0, 0.0])


def smootherstep_derivatives(u: np.ndarray, max_order: int) -> np.ndarray:
    """s(u) and d^k s / du^k for k = 0..max_order, with u clipped to [0, 1] (derivatives 0
    outside the transition)."""
    u = np.asarray(u, dtype=float)
    inside = (u > 0.0) & (u < 1.0)
    uc = np.clip(u, 0.0, 1.0)
    out = np.empty((max_order + 1,) + u.shape)
    poly = _SMOOTH
    for k in range(max_order + 1):
        val = np.polyval(poly, uc)
        out[k] = val if k == 0 else np.where(inside, val, 0.0)
        poly = np.polyder(poly)
    return out


def staircase_levels(peak_rad: float, step_rad: float) -> tuple[float, ...]:
    """0 -> +peak -> -peak -> 0 in increments of ``step_rad`` (section 7.3, Eq 7.6)."""
    if not (math.isfinite(peak_rad) and math.isfinite(step_rad) and step_rad > 0
            and peak_rad > 0):
        raise ValueError('staircase_levels: peak and step must be finite and > 0')
    n = int(round(peak_rad / step_rad))
    if n < 1 or n > 10000:
        raise ValueError('staircase_levels: peak / step must give 1..10000 steps')
    k = np.concatenate([np.arange(0, n + 1), np.arange(n - 1, -n - 1, -1),
                        np.arange(-n + 1, 1)])
    return tuple(float(v) for v in k * (peak_rad / n))


@dataclass(frozen=True)
class StaircaseTrajectory:
    """Constant angles ``levels_rad[i]`` held from ``i hold_s`` on; the step from the previous
    level takes the first ``transition_s`` of each hold.  After the last hold the last level is
    kept."""

    levels_rad: tuple[float, ...]
    hold_s: float = 4.0
    transition_s: float = 0.5
    periodic: bool = False

    def __post_init__(self) -> None:
        if len(self.levels_rad) < 1:
            raise ValueError('StaircaseTrajectory: needs at least one level')
        if not all(math.isfinite(v) and abs(v) < math.pi / 2 for v in self.levels_rad):
            raise ValueError('StaircaseTrajectory: levels must be finite and below pi/2')
        if not (math.isfinite(self.hold_s) and self.hold_s > 0):
            raise ValueError(f'hold_s must be > 0, got {self.hold_s!r}')
        if not (math.isfinite(self.transition_s) and 0 < self.transition_s <= self.hold_s):
            raise ValueError('transition_s must lie in (0, hold_s]')

    def period_s(self) -> float:
        return math.inf

    @property
    def duration_s(self) -> float:
        """End of the last hold."""
        return len(self.levels_rad) * self.hold_s

    def hold_intervals(self) -> list[tuple[float, float, float]]:
        """(start, end, level) of the constant part of every hold (after its transition)."""
        out = []
        for i, level in enumerate(self.levels_rad):
            start = i * self.hold_s + (self.transition_s if i else 0.0)
            out.append((start, (i + 1) * self.hold_s, level))
        return out

    def derivatives(self, t_s: np.ndarray, max_order: int) -> np.ndarray:
        t = np.asarray(t_s, dtype=float)
        levels = np.asarray(self.levels_rad, dtype=float)
        n = levels.size
        index = np.clip(np.floor(t / self.hold_s).astype(np.int64), 0, n - 1)
        previous = levels[np.maximum(index - 1, 0)]
        target = levels[index]
        u = (t - index * self.hold_s) / self.transition_s
        u = np.where(index == 0, 1.0, u)  # the first level is there from t = 0
        s = smootherstep_derivatives(u, max_order)
        out = np.empty((max_order + 1,) + t.shape)
        jump = target - previous
        out[0] = previous + jump * s[0]
        for k in range(1, max_order + 1):
            out[k] = jump * s[k] / self.transition_s ** k
        return out


@dataclass(frozen=True)
class VelocityRampTrajectory:
    """Desired velocity 0 -> +v_max (first quarter of ``duration_s``) -> -v_max (middle half)
    -> 0 (last quarter), then at rest; the angle is the exact integral (starting at
    ``offset_rad``).  Section 7.3: v_max = 2.1 rad/s, 960 s."""

    peak_velocity_rad_per_s: float = 2.1
    duration_s: float = 960.0
    offset_rad: float = 0.0
    periodic: bool = False

    def __post_init__(self) -> None:
        if not (math.isfinite(self.peak_velocity_rad_per_s)
                and 0 < self.peak_velocity_rad_per_s <= 50.0):
            raise ValueError('peak_velocity_rad_per_s must lie in (0, 50]')
        if not (math.isfinite(self.duration_s) and self.duration_s > 0):
            raise ValueError('duration_s must be > 0')

    def period_s(self) -> float:
        return math.inf

    def derivatives(self, t_s: np.ndarray, max_order: int) -> np.ndarray:
        t = np.asarray(t_s, dtype=float)
        v, big_t = self.peak_velocity_rad_per_s, self.duration_s
        q = big_t / 4.0
        a = v / q  # |acceleration| of each linear piece
        tc = np.clip(t, 0.0, big_t)
        # angle: integral of the triangular-ish velocity profile, piece by piece
        t1 = np.minimum(tc, q)
        t2 = np.clip(tc - q, 0.0, 2.0 * q)
        t3 = np.clip(tc - 3.0 * q, 0.0, q)
        angle = 0.5 * a * t1 ** 2 + (v * t2 - 0.5 * a * t2 ** 2) \
            + (-v * t3 + 0.5 * a * t3 ** 2)
        vel = np.where(tc < q, a * tc, np.where(tc < 3.0 * q, v - a * (tc - q),
                                                -v + a * (tc - 3.0 * q)))
        acc = np.where(tc < q, a, np.where(tc < 3.0 * q, -a, a))
        moving = (t > 0.0) & (t < big_t)
        out = np.zeros((max_order + 1,) + t.shape)
        out[0] = self.offset_rad + angle
        if max_order >= 1:
            out[1] = np.where(moving, vel, 0.0)
        if max_order >= 2:
            out[2] = np.where(moving, acc, 0.0)
        return out  # piecewise linear velocity: derivatives of order >= 3 vanish (a.e.)


__all__ = ['StaircaseTrajectory', 'VelocityRampTrajectory', 'smootherstep_derivatives',
           'staircase_levels']
