"""Friction of the drive train, Eq 7.3 (one implementation for plant, controller and device)."""
from __future__ import annotations

import math

import numpy as np

from .params import FrictionParams


def friction_torque(velocity_rad_per_s: np.ndarray | float, fr: FrictionParams) -> np.ndarray:
    """tau_fr,m = [a0 + a1 exp(-b1 |v|) + a2 (1 - exp(-b2 |v|))] sgn(v) (Eq 7.3)."""
    v = np.asarray(velocity_rad_per_s, dtype=float)
    av = np.abs(v)
    mag = (fr.coulomb_nm + fr.breakaway_nm * np.exp(-fr.breakaway_decay_s_per_rad * av)
           + fr.viscous_nm * (1.0 - np.exp(-fr.viscous_rate_s_per_rad * av)))
    return mag * np.sign(v)


def friction_magnitude(speed_rad_per_s: float, fr: FrictionParams) -> float:
    """|tau_fr,m| of Eq 7.3 at speed |v| (scalar fast path for the plant's inner loop)."""
    return (fr.coulomb_nm + fr.breakaway_nm * math.exp(-fr.breakaway_decay_s_per_rad
                                                       * speed_rad_per_s)
            + fr.viscous_nm * (1.0 - math.exp(-fr.viscous_rate_s_per_rad * speed_rad_per_s)))
