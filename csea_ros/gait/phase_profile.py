"""The gait phase as a function of time, with cadence changes that keep the reference smooth.

The Fourier gait reference of section 4.1 is a function of the gait-cycle percent
x = 100 phi, phi in cycles.  Driven by the clock, phi = t / t_gc; here phi(t) integrates a
cadence f(t) = phi'(t) (cycles per second = 1 / t_gc) that changes by ramps:

    phi(t) on [t0, t0 + D] = the quintic with phi, phi', phi'' of the running profile at t0 and
    the target phase, cadence f1 and phi'' = 0 at t0 + D,

so phi, phi' and phi'' are continuous: by the chain rule the knee angle, its velocity and
acceleration and the torque reference (a function of x only, with its rate) stay continuous
through any change of cadence, whenever it comes.  The target phase is the plain ramp's
phi0 + (f0 + f1) D / 2 plus a shift (the estimator's phase correction, or landing a stop
exactly on a heel strike); the cadence is kept from going backwards.

A cadence of 0 is standing: phi stays where the ramp ended (an integer: the heel-strike
posture).  Pure numpy, no ROS.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..model.trajectory import _hermite5


def smoothstep(u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(S, s, s', s'') of the quintic smoothstep s on [0, 1], S its integral from 0."""
    u2 = u * u
    u3 = u2 * u
    s = u3 * (10.0 - 15.0 * u + 6.0 * u2)
    ds = 30.0 * u2 * (1.0 - u) ** 2
    dds = 60.0 * u * (1.0 - u) * (1.0 - 2.0 * u)
    big_s = u2 * u2 * (2.5 - 3.0 * u + u2)
    return big_s, s, ds, dds


@dataclass(frozen=True)
class Ramp:
    """From ``t0_s`` (phase ``phase0``, cadence ``f0_hz``, its rate ``a0``) to ``end_phase``
    and cadence ``f1_hz`` (rate 0) at ``t0_s + duration_s``: the quintic Hermite polynomial in
    time (:func:`csea_ros.model.trajectory._hermite5`, the one the reference sampler uses), so a
    ramp may start anywhere, even inside another one, and phi stays C2.  Then constant
    ``f1_hz`` until the next ramp."""

    t0_s: float
    duration_s: float
    phase0: float
    f0_hz: float
    f1_hz: float
    end_phase: float
    a0: float = 0.0

    @property
    def end_s(self) -> float:
        return self.t0_s + self.duration_s

    @property
    def shift(self) -> float:
        """Cycles more than the plain cadence ramp travels, (f0 + f1) D / 2."""
        return self.end_phase - self.phase0 - 0.5 * (self.f0_hz + self.f1_hz) * self.duration_s

    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if self.duration_s <= 0.0:
            return (self.phase0 + self.f1_hz * (t - self.t0_s), np.full(t.shape, self.f1_hz),
                    np.zeros(t.shape))
        u: Any = np.clip((t - self.t0_s) / self.duration_s, 0.0, 1.0)  # elementwise
        p, v, a = _hermite5(self.phase0, self.f0_hz, self.a0, self.end_phase, self.f1_hz, 0.0,
                            self.duration_s, u)
        after = t >= self.end_s
        return (np.where(after, self.end_phase + self.f1_hz * (t - self.end_s), p),
                np.where(after, self.f1_hz, v), np.where(after, 0.0, a))

    def min_cadence(self) -> float:
        """The lowest cadence on the ramp (sampled finely; the quintic's rate is a quartic)."""
        if self.duration_s <= 0.0:
            return self.f1_hz
        t = self.t0_s + np.linspace(0.0, self.duration_s, 201)
        return float(np.min(self.evaluate(t)[1]))


class CadenceProfile:
    """phi(t) as a sequence of ramps (the first starts at t = 0).  Only the future can change:
    :meth:`change` keeps every ramp that starts before its start time."""

    def __init__(self, phase0: float = 0.0, cadence_hz: float = 0.0) -> None:
        if not (math.isfinite(phase0) and math.isfinite(cadence_hz) and cadence_hz >= 0):
            raise ValueError('cadence profile: phase and cadence must be finite, cadence >= 0')
        self.ramps: list[Ramp] = [Ramp(0.0, 0.0, phase0, cadence_hz, cadence_hz, phase0)]

    # -- evaluation -------------------------------------------------------------------------
    def evaluate(self, t_s: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(phi, phi', phi'') at the times ``t_s`` (cycles, Hz, Hz/s)."""
        t = np.asarray(t_s, dtype=float)
        starts = np.array([r.t0_s for r in self.ramps])
        idx = np.clip(np.searchsorted(starts, t, side='right') - 1, 0, len(self.ramps) - 1)
        phi, dphi, ddphi = np.empty(t.shape), np.empty(t.shape), np.empty(t.shape)
        for i in np.unique(idx):
            sel = idx == i
            phi[sel], dphi[sel], ddphi[sel] = self.ramps[int(i)].evaluate(t[sel])
        return phi, dphi, ddphi

    def state(self, t_s: float) -> tuple[float, float, float]:
        p, v, a = self.evaluate(np.array([t_s]))
        return float(p[0]), float(v[0]), float(a[0])

    def busy_until(self, t_s: float) -> float:
        """End of the ramp running at ``t_s`` (``t_s`` itself when none runs)."""
        running = [r for r in self.ramps if r.t0_s <= t_s]
        return max(t_s, running[-1].end_s) if running else t_s

    def cadence_after(self) -> float:
        """The cadence the profile settles at (Hz)."""
        return self.ramps[-1].f1_hz

    # -- changes ----------------------------------------------------------------------------
    def change(self, t_s: float, f1_hz: float, duration_s: float,
               end_phase: float | None = None, min_cadence_fraction: float = 0.0) -> Ramp:
        """A ramp from the state at ``t_s`` to cadence ``f1_hz`` over ``duration_s``, reaching
        ``end_phase`` (default: the plain ramp's (f0 + f1) D / 2 ahead).  The requested shift
        is halved until the cadence stays at or above ``min_cadence_fraction`` of the slower
        end (never below 0: no walking backwards).  Ramps planned after ``t_s`` are dropped."""
        if not (math.isfinite(f1_hz) and f1_hz >= 0 and math.isfinite(duration_s)
                and duration_s > 0):
            raise ValueError('cadence ramp: need a cadence >= 0 and a duration > 0')
        phi0, f0, a0 = self.state(t_s)
        natural = phi0 + 0.5 * (f0 + f1_hz) * duration_s
        shift = 0.0 if end_phase is None else end_phase - natural
        floor = max(0.0, min_cadence_fraction * min(f0, f1_hz)) - 1e-9
        for _ in range(12):
            ramp = Ramp(t_s, duration_s, phi0, f0, f1_hz, natural + shift, a0)
            if ramp.min_cadence() >= floor:
                break
            shift *= 0.5
        else:
            ramp = Ramp(t_s, duration_s, phi0, f0, f1_hz, natural, a0)
        self.ramps = [r for r in self.ramps if r.t0_s < t_s] or self.ramps[:1]
        self.ramps.append(ramp)
        return ramp

    def start(self, t_s: float, f1_hz: float) -> Ramp:
        """From standing: the cadence rises to ``f1_hz`` over one cycle at that cadence (half a
        cycle travelled: the first stance is slow, the first swing at full speed)."""
        return self.change(t_s, f1_hz, 1.0 / f1_hz)

    def stop(self, t_s: float) -> Ramp:
        """To standing on the next heel strike: the cadence ramps from f0 to 0 so that phi lands
        on the first integer at least half a cycle ahead (over 1 / f0 to 3 / f0 s)."""
        phi0, f0, _ = self.state(t_s)
        if f0 <= 0.0:
            raise ValueError('cadence profile: already standing')
        return self.land(t_s, phi0, f0)

    def land(self, t_s: float, phase: float, cadence_hz: float) -> Ramp:
        """Stand on the first integer at least half a cycle ahead of ``phase`` moving at
        ``cadence_hz`` (the reference's own, or the person's as estimated), at the time a plain
        ramp to 0 from there would reach it."""
        target = math.ceil(phase + 0.5 - 1e-9)
        return self.change(t_s, 0.0, 2.0 * (target - phase) / cadence_hz, float(target))
