"""Analytic gaits for the design tests: one-harmonic Fourier models (exact at any sampling)."""
from __future__ import annotations

import math

from csea_ros.design.gait_input import DesignGait
from csea_ros.model.fourier import FourierSeries
from csea_ros.model.gait import GaitModel


def sine_gait(angle_amplitude_rad: float, torque_amplitude_nm_per_kg: float,
              phase_rad: float, spring_offset: float = 0.0) -> DesignGait:
    """theta = A sin(w t), tau = B sin(w t + phi) per kg (w = 2 pi / t_gc)."""
    a, b, phi = angle_amplitude_rad, torque_amplitude_nm_per_kg, phase_rad
    angle = FourierSeries(0.3, (0.0,), (a,))
    # B sin(x + phi) = B sin(phi) cos(x) + B cos(phi) sin(x)
    torque = FourierSeries(spring_offset, (b * math.sin(phi),), (b * math.cos(phi),))
    return DesignGait('sine', GaitModel(angle, torque, (0.0, 100.0), (0.0, 0.0)), 'analytic')


def spring_gait(stiffness_nm_per_kg_rad: float, angle_amplitude_rad: float = 0.5) -> DesignGait:
    """tau_ext = -K (theta - theta_mean) + harmonics the spring carries too: a knee that behaves as
    a spring of stiffness K; a series spring of k_s = K carries the whole torque (theta_a const)."""
    k = stiffness_nm_per_kg_rad
    angle = FourierSeries(0.4, (0.1, 0.0), (angle_amplitude_rad, 0.05))
    torque = angle.scaled(-k, offset=0.4 * k + 0.1)
    return DesignGait('spring', GaitModel(angle, torque, (0.0, 100.0), (0.0, 0.0)), 'analytic')
