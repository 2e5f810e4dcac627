"""The gait reference as a function of the gait phase phi(t) instead of the clock.

Section 4.1 gives the knee angle theta_ext,d and the knee torque tau_ext,d (scaled by the body
mass) as 8th-order Fourier series over the gait percent x; Eq 6.24 gives the actuator reference
theta_a,d = theta_ext,d + tau_ext,d / k_s, and with the locked stance of section 4.3 the adjusted
actuator series (:class:`~csea_ros.model.reference.LockedStanceReference`, reused here) with
theta_ext,d = theta_a,d - tau_ext,d / k_s (Eq 4.5).  All three are functions of x alone; with
x = 100 phi(t) their time derivatives follow from the chain rule

    g' = g_x 100 phi',   g'' = g_xx (100 phi')^2 + g_x 100 phi''

so a C2 phase (:class:`~csea_ros.gait.phase_profile.CadenceProfile`) gives a reference that is
continuous in angle, velocity, acceleration and torque when the cadence changes.  With the clock
(phi = t / t_gc) this is exactly the clock-driven reference.  Pure numpy, no ROS.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..model.gait import GaitModel
from ..model.reference import LockedStanceReference, ReferenceSamples, actuator_trajectory
from .phase_profile import CadenceProfile


@dataclass(frozen=True)
class GaitShape:
    """One subject's gait reference over the gait percent: the Fourier model scaled by the body
    mass, Eq 6.24 with the controller's k_s, optionally the locked stance of section 4.3."""

    gait: GaitModel
    subject_mass_kg: float
    stiffness_nm_per_rad: float
    stance_lock_fraction: float | None = 0.5
    _locked: LockedStanceReference | None = field(default=None, init=False, repr=False,
                                                  compare=False)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.subject_mass_kg) and 20.0 <= self.subject_mass_kg <= 200.0):
            raise ValueError(f'subject mass must lie in [20, 200] kg, got {self.subject_mass_kg!r}')
        if not (math.isfinite(self.stiffness_nm_per_rad) and self.stiffness_nm_per_rad > 0):
            raise ValueError('stiffness must be > 0')
        if self.stance_lock_fraction is not None:
            # the adjusted series does not depend on the cycle period (it is fitted over x)
            object.__setattr__(self, '_locked', LockedStanceReference(
                self.gait, 1.0, self.subject_mass_kg, self.stiffness_nm_per_rad,
                self.stance_lock_fraction))

    def percent_derivatives(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(knee, torque, actuator), each (3,) + x.shape: value, d/dx, d2/dx2."""
        torque = self.gait.torque_per_kg.derivatives(x, 2) * self.subject_mass_kg
        if self._locked is not None:
            actuator = self._locked._series.derivatives(x, 2)  # type: ignore[attr-defined]
            knee = actuator - torque / self.stiffness_nm_per_rad  # Eq 4.5
        else:
            knee = self.gait.angle.derivatives(x, 2)
            actuator = actuator_trajectory(knee, torque, self.stiffness_nm_per_rad)  # Eq 6.24
        return knee, torque, actuator

    @property
    def toe_off_fraction(self) -> float:
        """Where in the cycle the data's ground contact ends (its GRF falls below the
        threshold: about 0.64 for the shipped data)."""
        x = np.linspace(0.0, 100.0, 10001)
        c = self.contact(x)
        ends = np.flatnonzero(c[:-1] & ~c[1:])
        return float(x[ends[0]] / 100.0) if ends.size else 0.6

    def contact(self, x: np.ndarray) -> np.ndarray:
        """The gait data's ground contact at x (vertical GRF above the model's threshold)."""
        grf = np.interp(np.mod(x, 100.0), self.gait.grf_percent, self.gait.grf_n_per_kg,
                        period=100.0)
        return grf > self.gait.contact_threshold_n_per_kg


def chain_rule(g: np.ndarray, dx_dt: np.ndarray, d2x_dt2: np.ndarray) -> np.ndarray:
    """Time derivatives 0..2 of g(x(t)) from its x-derivatives 0..2."""
    return np.stack([g[0], g[1] * dx_dt, g[2] * dx_dt * dx_dt + g[1] * d2x_dt2])


def phase_samples(shape: GaitShape, t_s: np.ndarray, phi: np.ndarray, dphi: np.ndarray,
                  ddphi: np.ndarray) -> ReferenceSamples:
    """The reference at the phases phi (cycles) with their rates, as the model's samples."""
    x = 100.0 * phi
    v, a = 100.0 * dphi, 100.0 * ddphi
    knee, torque, actuator = (chain_rule(g, v, a) for g in shape.percent_derivatives(x))
    cycles = np.floor(phi + 1e-12)
    progress = np.clip(phi - cycles, 0.0, math.nextafter(1.0, 0.0))
    rate = float(dphi.reshape(-1)[0]) if dphi.size else 0.0
    period = 1.0 / rate if rate > 1e-9 else math.inf
    return ReferenceSamples(np.asarray(t_s, dtype=float), knee, torque, actuator, progress,
                            cycles.astype(np.int64), period, shape.contact(x))


@dataclass
class PhaseGaitReference:
    """A gait reference driven by a cadence profile (evaluate like the model's references)."""

    shape: GaitShape
    profile: CadenceProfile

    periodic = True

    def evaluate(self, t_s: np.ndarray | float) -> ReferenceSamples:
        t = np.atleast_1d(np.asarray(t_s, dtype=float))
        phi, dphi, ddphi = self.profile.evaluate(t)
        return phase_samples(self.shape, t, phi, dphi, ddphi)
