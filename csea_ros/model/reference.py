"""Reference generation: desired knee trajectory, desired external torque and the desired actuator
trajectory theta_a,d = theta_ext,d + tau_ext,d / k_s (Eq 6.24), all with analytic derivatives.

A reference is a *knee trajectory* (gait Fourier series, gait scaled to a maximum angle, sine,
hold; section 7.1) combined with a *torque model* (the gait data's torque scaled by body mass,
section 4.1, or the pendulum's own inverse dynamics tau_ext = I_p theta_dd + m_p l g sin theta,
section 7.5).  Everything is vectorised: ``evaluate`` takes a scalar or an array of times.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from .gait import GaitModel


class KneeTrajectory(Protocol):
    @property
    def periodic(self) -> bool: ...

    def period_s(self) -> float: ...

    def derivatives(self, t_s: np.ndarray, max_order: int) -> np.ndarray:
        """theta_ext,d and its time derivatives 0..max_order, shape (max_order+1,) + t.shape."""


class TorqueModel(Protocol):
    def derivatives(self, t_s: np.ndarray, knee: np.ndarray) -> np.ndarray:
        """tau_ext,d, its first and second time derivative, shape (3,) + t.shape.

        ``knee`` holds the knee trajectory's derivatives 0..4.
        """


# -- knee trajectories ------------------------------------------------------------------------

@dataclass(frozen=True)
class GaitTrajectory:
    """Knee angle of the gait data, optionally scaled to a maximum angle (section 7.1)."""

    model: GaitModel
    cycle_period_s: float
    max_angle_rad: float | None = None  # None: the data's own amplitude (orthosis)
    periodic: bool = True

    def __post_init__(self) -> None:
        if not (math.isfinite(self.cycle_period_s) and self.cycle_period_s > 0):
            raise ValueError(f'cycle_period_s must be > 0, got {self.cycle_period_s!r}')
        if self.max_angle_rad is not None and not (0 < self.max_angle_rad < math.pi / 2):
            raise ValueError(f'max_angle_rad must lie in (0, pi/2), got {self.max_angle_rad!r}')

    def period_s(self) -> float:
        return self.cycle_period_s

    def _scale(self) -> float:
        if self.max_angle_rad is None:
            return 1.0
        x = np.linspace(0.0, 100.0, 2001)
        return self.max_angle_rad / float(np.max(self.model.angle(x)))

    def derivatives(self, t_s: np.ndarray, max_order: int) -> np.ndarray:
        return self._scale() * self.model.angle_derivatives(t_s, self.cycle_period_s, max_order)


@dataclass(frozen=True)
class SineTrajectory:
    """theta = A sin(2 pi f t) (+ offset): the sine sweep of section 7.1 (10 deg, 0.1-1 Hz)."""

    amplitude_rad: float
    frequency_hz: float
    offset_rad: float = 0.0
    periodic: bool = True

    def __post_init__(self) -> None:
        if not (math.isfinite(self.frequency_hz) and self.frequency_hz > 0):
            raise ValueError(f'frequency_hz must be > 0, got {self.frequency_hz!r}')
        if not (math.isfinite(self.amplitude_rad) and abs(self.amplitude_rad) < math.pi / 2):
            raise ValueError(f'amplitude_rad must be finite and below pi/2, got '
                             f'{self.amplitude_rad!r}')

    def period_s(self) -> float:
        return 1.0 / self.frequency_hz

    def derivatives(self, t_s: np.ndarray, max_order: int) -> np.ndarray:
        t = np.asarray(t_s, dtype=float)
        w = 2.0 * math.pi * self.frequency_hz
        out = np.empty((max_order + 1,) + t.shape)
        for k in range(max_order + 1):
            out[k] = self.amplitude_rad * w ** k * np.sin(w * t + k * math.pi / 2.0)
        out[0] += self.offset_rad
        return out


@dataclass(frozen=True)
class HoldTrajectory:
    """A fixed knee angle (the impedance experiment of Figure 7.8)."""

    angle_rad: float = 0.0
    periodic: bool = False

    def period_s(self) -> float:
        return math.inf

    def derivatives(self, t_s: np.ndarray, max_order: int) -> np.ndarray:
        t = np.asarray(t_s, dtype=float)
        out = np.zeros((max_order + 1,) + t.shape)
        out[0] = self.angle_rad
        return out


# -- torque models ----------------------------------------------------------------------------

@dataclass(frozen=True)
class GaitTorque:
    """Knee torque of the gait data scaled by the body mass (section 4.1)."""

    model: GaitModel
    cycle_period_s: float
    body_mass_kg: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.body_mass_kg) and self.body_mass_kg > 0):
            raise ValueError(f'body_mass_kg must be > 0, got {self.body_mass_kg!r}')

    def derivatives(self, t_s: np.ndarray, knee: np.ndarray) -> np.ndarray:
        return self.model.torque_derivatives(t_s, self.cycle_period_s, self.body_mass_kg, 2)


@dataclass(frozen=True)
class PendulumTorque:
    """tau_ext,d = I_p theta_dd + m_p l g sin(theta) (section 7.5) and its time derivatives."""

    inertia_kg_m2: float
    gravity_torque_gain_nm: float  # m_p l_p,cg g

    def derivatives(self, t_s: np.ndarray, knee: np.ndarray) -> np.ndarray:
        th, dth, ddth, d3th, d4th = knee[:5]
        g = self.gravity_torque_gain_nm
        s, c = np.sin(th), np.cos(th)
        tau = self.inertia_kg_m2 * ddth + g * s
        dtau = self.inertia_kg_m2 * d3th + g * c * dth
        ddtau = self.inertia_kg_m2 * d4th + g * (c * ddth - s * dth ** 2)
        return np.stack([tau, dtau, ddtau])


@dataclass(frozen=True)
class ZeroTorque:
    def derivatives(self, t_s: np.ndarray, knee: np.ndarray) -> np.ndarray:
        return np.zeros((3,) + np.shape(knee[0]))


# -- the reference ----------------------------------------------------------------------------

def actuator_trajectory(knee: np.ndarray, torque: np.ndarray,
                        stiffness_nm_per_rad: float | np.ndarray) -> np.ndarray:
    """theta_a = theta_ext + tau_ext / k_s and its derivatives (Eq 4.5, 4.6; Eq 6.24).

    ``knee`` and ``torque`` hold matching derivative orders along axis 0; the stiffness
    broadcasts against the trailing axes (a design study passes a column of stiffnesses).
    """
    return knee + torque / stiffness_nm_per_rad


@dataclass(frozen=True)
class ReferenceSamples:
    """Reference at one or many times; every field has the shape of ``t_s``."""

    t_s: np.ndarray
    knee: np.ndarray  # (3, ...) theta_ext,d, velocity, acceleration
    torque: np.ndarray  # (3, ...) tau_ext,d, rate, second derivative
    actuator: np.ndarray  # (3, ...) theta_a,d, velocity, acceleration (Eq 6.24)
    progress: np.ndarray  # [0, 1) within the cycle; 0 for a non-periodic reference
    cycle_index: np.ndarray  # integer cycle number (0 for non-periodic)
    cycle_period_s: float  # inf for a non-periodic reference
    # expected ground contact per sample when the reference knows it (a phase-driven gait
    # reference, csea_ros.gait); None: derived from the scenario (ground_contact_signal)
    contact: np.ndarray | None = None


@dataclass(frozen=True)
class Reference:
    trajectory: KneeTrajectory
    torque_model: TorqueModel
    stiffness_nm_per_rad: float  # k_s used in Eq 6.24 (the controller's model value)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.stiffness_nm_per_rad) and self.stiffness_nm_per_rad > 0):
            raise ValueError('Reference: stiffness must be > 0')

    def evaluate(self, t_s: np.ndarray | float) -> ReferenceSamples:
        t = np.asarray(t_s, dtype=float)
        knee = self.trajectory.derivatives(t, 4)
        torque = self.torque_model.derivatives(t, knee)
        actuator = actuator_trajectory(knee[:3], torque, self.stiffness_nm_per_rad)
        period = self.trajectory.period_s()
        if self.trajectory.periodic:
            cycles = np.floor(t / period)
            progress = t / period - cycles
        else:
            cycles = np.zeros_like(t)
            progress = np.zeros_like(t)
        return ReferenceSamples(t, knee[:3], torque, actuator, progress,
                                cycles.astype(np.int64), period)


@dataclass(frozen=True)
class LockedStanceReference:
    """The adjusted gait trajectories of section 4.3 ("Impact of a locked actuator"): the
    desired actuator angle is held at its value L at ``lock_end_fraction`` of the cycle (0.12 rad
    at 50 % in the thesis) during stance, follows Eq 6.24 in swing, and the whole cycle is refitted
    with the 8th-order Fourier series so that it stays smooth; the desired knee angle follows
    from Eq 4.5, theta_ext,d = theta_a,d - tau_ext,d / k_s.  Eq 6.24 therefore holds exactly.

    Our addition: the swing part gets a linear correction that makes it end at L at heel strike
    (without it the stance ends at L but the swing ends at theta_a,d(100 %), so the brake locks the
    actuator away from the stance reference and every release starts with that error).
    """

    model: GaitModel
    cycle_period_s: float
    body_mass_kg: float
    stiffness_nm_per_rad: float
    lock_end_fraction: float = 0.5

    def __post_init__(self) -> None:
        if not 0.0 < self.lock_end_fraction < 1.0:
            raise ValueError('lock_end_fraction must lie in (0, 1)')
        from .fourier import fit_gait_cycle  # local: only this reference needs fitting
        pct = np.linspace(0.0, 100.0, 1001)
        theta = self.model.angle(pct)
        tau = self.model.torque_per_kg(pct) * self.body_mass_kg
        actuator = theta + tau / self.stiffness_nm_per_rad
        lock = float(np.interp(self.lock_end_fraction * 100.0, pct, actuator))
        start = self.lock_end_fraction * 100.0
        closure = (lock - actuator[-1]) * np.clip((pct - start) / (100.0 - start), 0.0, 1.0)
        adjusted = np.where(pct < start, lock, actuator + closure)
        object.__setattr__(self, '_series', fit_gait_cycle(pct, adjusted).series)
        object.__setattr__(self, 'lock_angle_rad', lock)
        object.__setattr__(self, '_torque', GaitTorque(self.model, self.cycle_period_s,
                                                       self.body_mass_kg))

    @property
    def trajectory(self) -> LockedStanceReference:
        return self  # exposes period_s / periodic like a trajectory

    @property
    def torque_model(self) -> GaitTorque:
        return self._torque  # type: ignore[attr-defined]

    periodic = True

    def period_s(self) -> float:
        return self.cycle_period_s

    def evaluate(self, t_s: np.ndarray | float) -> ReferenceSamples:
        t = np.asarray(t_s, dtype=float)
        scale = 100.0 / self.cycle_period_s
        x = t * scale
        actuator = self._series.derivatives(x, 2)  # type: ignore[attr-defined]
        actuator = actuator * (scale ** np.arange(3)).reshape((-1,) + (1,) * t.ndim)
        torque = self._torque.derivatives(t, np.zeros((5,) + t.shape))  # type: ignore
        knee = actuator - torque / self.stiffness_nm_per_rad  # Eq 4.5
        cycles = np.floor(t / self.cycle_period_s)
        progress = t / self.cycle_period_s - cycles
        return ReferenceSamples(t, knee, torque, actuator, progress, cycles.astype(np.int64),
                                self.cycle_period_s)
