"""Natural dynamics of the SEA with a pendulum leg (Eq 4.10-4.12, Table 4.5, Figure 4.7).

The linearised two-mass system of Eq 4.10 has the transfer function theta_a / tau_a of Eq 4.11
with the coefficients of Table 4.5.  Its poles without damping give the two resonances, the zero
of the numerator the antiresonance (sqrt((k_s + m_p l g) / I_p): the load alone), and Eq 4.12
the stiffness k_o = w_0^2 I_p - m_p l g that puts the antiresonance on the gait's base frequency.
Pendulum defaults: the thesis's subject of 68.5 kg / 1.71 m (I_p = 0.536 kg m^2, m_p = 4.18 kg,
l_p = 0.295 m, damping 0.001).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class PendulumLeg:
    inertia_kg_m2: float = 0.536
    mass_kg: float = 4.18
    lever_m: float = 0.295
    damping_nm_s_per_rad: float = 0.001  # d_p
    actuator_damping_nm_s_per_rad: float = 0.001  # d_a
    gravity_m_per_s2: float = 9.81

    @property
    def gravity_gain_nm(self) -> float:
        return self.mass_kg * self.lever_m * self.gravity_m_per_s2


def coefficients(leg: PendulumLeg, stiffness: float, actuator_inertia: float
                 ) -> tuple[np.ndarray, np.ndarray]:
    """(numerator, denominator) of Eq 4.11, highest power first (Table 4.5)."""
    i_a, i_p, k = actuator_inertia, leg.inertia_kg_m2, stiffness
    d_a, d_p, mgl = leg.actuator_damping_nm_s_per_rad, leg.damping_nm_s_per_rad, \
        leg.gravity_gain_nm
    num = np.array([i_p, d_p, mgl + k])
    # Table 4.5 prints a_3 = I_a d_p + I_p d_p; the determinant of Eq 4.10 gives I_a d_p + I_p d_a
    # (identical for the thesis's d_a = d_p).
    den = np.array([i_a * i_p, i_a * d_p + i_p * d_a,
                    i_a * k + i_p * k + i_a * mgl + d_p * d_a,
                    d_p * k + d_a * k + d_a * mgl, k * mgl])
    return num, den


@dataclass(frozen=True)
class NaturalDynamics:
    stiffness_nm_per_rad: float
    gear_ratio: float
    actuator_inertia_kg_m2: float
    resonances_hz: tuple[float, float]
    antiresonance_hz: float

    def to_dict(self) -> dict:
        return {'k_s_nm_per_rad': self.stiffness_nm_per_rad, 'i_G': self.gear_ratio,
                'I_a_kg_m2': self.actuator_inertia_kg_m2,
                'resonances_hz': list(self.resonances_hz),
                'antiresonance_hz': self.antiresonance_hz}


def natural_dynamics(leg: PendulumLeg, stiffness: float, gear_ratio: float,
                     rotor_inertia_kg_m2: float) -> NaturalDynamics:
    """Undamped resonances (roots of the denominator in s^2) and antiresonance."""
    i_a = rotor_inertia_kg_m2 * gear_ratio ** 2
    i_p, k, mgl = leg.inertia_kg_m2, stiffness, leg.gravity_gain_nm
    # det [[k - I_a w^2, -k], [-k, k + mgl - I_p w^2]] = 0, a quadratic in w^2
    a, b, c = i_a * i_p, -(i_a * (k + mgl) + i_p * k), k * mgl
    disc = math.sqrt(b * b - 4 * a * c)
    w2 = sorted(((-b - disc) / (2 * a), (-b + disc) / (2 * a)))
    res = tuple(math.sqrt(x) / (2 * math.pi) for x in w2)
    anti = math.sqrt((k + mgl) / i_p) / (2 * math.pi)
    return NaturalDynamics(stiffness, gear_ratio, i_a, (res[0], res[1]), anti)


def amplitude_response(leg: PendulumLeg, stiffness: float, actuator_inertia: float,
                       frequency_hz: np.ndarray) -> np.ndarray:
    """|theta_a / tau_a (j w)| of Eq 4.11 (rad / N m)."""
    num, den = coefficients(leg, stiffness, actuator_inertia)
    s = 2j * math.pi * np.asarray(frequency_hz, dtype=float)
    return np.abs(np.polyval(num, s) / np.polyval(den, s))


def antiresonance_stiffness(leg: PendulumLeg, cycle_period_s: float) -> float:
    """k_o = w_0^2 I_p - m_p l g with w_0 = 2 pi / t_gc (Eq 4.12)."""
    w0 = 2 * math.pi / cycle_period_s
    return w0 * w0 * leg.inertia_kg_m2 - leg.gravity_gain_nm
