"""Direct drive (Eq 4.3) and SEA with actuator inertia (Eq 4.8, 4.9, Table 4.4), optionally with
the component efficiencies and the motor's electrical model (Eq 4.13-4.19, Table 4.8).

The actuator torque is tau_a = I_a theta_a'' + tau_ext (Eq 4.8) with theta_a = theta_ext +
tau_ext / k_s (Eq 4.5) and I_a = I_rotor i_G^2 (section 4.1: gear and orthosis inertia
neglected); the power is P_a = tau_a theta_a' (Eq 4.9).  The direct drive is the limit k_s ->
infinity (Eq 4.3).  The electrical power is :func:`csea_ros.model.electrical.supply_power`, the
model's one implementation of Eq 4.13-4.19, evaluated on the whole (k_s, i_G) grid at once.

The brute force of Table 4.4 evaluates every (k_s, i_G) of the grid, in blocks of stiffnesses so
that a block of (k_s, i_G, sample) arrays stays below ``block_elements``.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..model.electrical import supply_power
from ..model.params import DrivetrainParams, MotorParams
from ..model.reference import actuator_trajectory
from .gait_input import CycleSamples
from .objectives import NAMES, objectives


@dataclass(frozen=True)
class Drive:
    """Motor (rotor inertia, electrical model) and drive train; ``electrical=False`` gives the
    mechanical power of Eq 4.9 (Table 4.4), ``True`` the supply power (Table 4.8)."""

    motor: MotorParams = field(default_factory=MotorParams)
    drivetrain: DrivetrainParams = field(default_factory=DrivetrainParams)
    electrical: bool = False

    def inertia(self, gear_ratio: np.ndarray | float) -> np.ndarray:
        """I_a = I_rotor i_G^2 (section 4.1)."""
        return self.motor.rotor_inertia_kg_m2 * np.asarray(gear_ratio, dtype=float) ** 2

    def power(self, gear_ratio: np.ndarray, torque_nm: np.ndarray,
              velocity_rad_per_s: np.ndarray) -> np.ndarray:
        if not self.electrical:
            return torque_nm * velocity_rad_per_s
        return supply_power(self.motor, self.drivetrain, gear_ratio, torque_nm,
                            velocity_rad_per_s)[2]


def actuator_motion(c: CycleSamples, stiffness: np.ndarray | float) -> np.ndarray:
    """theta_a, theta_a', theta_a'' (Eq 4.5, 4.6 and their derivative); stiffness (..., 1)."""
    k = np.asarray(stiffness, dtype=float)
    return np.stack(np.broadcast_arrays(*[actuator_trajectory(c.knee[i], c.torque[i], k)
                                          for i in range(3)]))


def sea_power(c: CycleSamples, stiffness: np.ndarray | float, gear_ratio: np.ndarray | float,
              drive: Drive) -> np.ndarray:
    """P of Eq 4.9 (or its electrical counterpart) for stiffness (K, 1, 1), gear (1, G, 1)."""
    act = actuator_motion(c, stiffness)
    tau_a = drive.inertia(gear_ratio) * act[2] + c.torque[0]  # Eq 4.8
    return drive.power(np.asarray(gear_ratio, dtype=float), tau_a, act[1])


def direct_drive_power(c: CycleSamples, gear_ratio: np.ndarray | float, drive: Drive
                       ) -> np.ndarray:
    """P of Eq 4.3 (theta_a = theta_k) for gear ratios (G, 1)."""
    g = np.asarray(gear_ratio, dtype=float)
    tau_a = drive.inertia(g) * c.knee[2] + c.torque[0]  # Eq 4.1
    return drive.power(g, tau_a, np.broadcast_to(c.knee[1], tau_a.shape))


def grid_objectives(c: CycleSamples, stiffness: np.ndarray, gear_ratio: np.ndarray,
                    drive: Drive, block_elements: int = 4_000_000) -> dict[str, np.ndarray]:
    """Every Table 4.2 objective on the full (k_s, i_G) grid, shape (K, G)."""
    k = np.asarray(stiffness, dtype=float)
    g = np.asarray(gear_ratio, dtype=float)
    out = {name: np.empty((k.size, g.size)) for name in NAMES}
    step = max(1, block_elements // (g.size * c.t_s.size))
    for start in range(0, k.size, step):
        ks = k[start:start + step, None, None]
        p = sea_power(c, ks, g[None, :, None], drive)
        for name, val in objectives(p, c.dt_s).items():
            out[name][start:start + step] = val
    return out


@dataclass(frozen=True)
class GridOptimum:
    objective: str
    value: float
    stiffness_nm_per_rad: float
    gear_ratio: float
    direct_drive_value: float  # the DA at the same gear ratio (Table 4.4: "SEA / DD")
    on_edge: list[str]
    degenerate: bool = False  # the objective is constant on the grid (argmin meaningless)

    def to_dict(self) -> dict:
        return {'objective': self.objective, 'value': self.value,
                'k_s_nm_per_rad': self.stiffness_nm_per_rad, 'i_G': self.gear_ratio,
                'direct_drive_value': self.direct_drive_value, 'on_edge': self.on_edge,
                'degenerate': self.degenerate}


def edges_of(k: float, g: float, stiffness: np.ndarray, gear_ratio: np.ndarray) -> list[str]:
    out = []
    if k == stiffness[0]:
        out.append(f'k_s at the grid minimum {stiffness[0]:g}')
    if k == stiffness[-1]:
        out.append(f'k_s at the grid maximum {stiffness[-1]:g}')
    if g == gear_ratio[0]:
        out.append(f'i_G at the grid minimum {gear_ratio[0]:g}')
    if g == gear_ratio[-1]:
        out.append(f'i_G at the grid maximum {gear_ratio[-1]:g}')
    return out


def brute_force(c: CycleSamples, stiffness: np.ndarray, gear_ratio: np.ndarray, drive: Drive
                ) -> tuple[dict[str, GridOptimum], dict[str, np.ndarray]]:
    """Table 4.4 (``drive.electrical=False``) or Table 4.8 (``True``): the best grid point of
    every objective and the DA at its gear ratio; also returns the grids."""
    grids = grid_objectives(c, stiffness, gear_ratio, drive)
    da = objectives(direct_drive_power(c, gear_ratio[:, None], drive), c.dt_s)
    out = {}
    for name in NAMES:
        vals = grids[name]
        i, j = np.unravel_index(int(np.argmin(vals)), vals.shape)
        spread = float(np.ptp(vals))
        degenerate = spread <= 1e-9 * max(1.0, float(np.max(np.abs(vals))))
        out[name] = GridOptimum(name, float(vals[i, j]), float(stiffness[i]),
                                float(gear_ratio[j]), float(da[name][j]),
                                [] if degenerate else edges_of(stiffness[i], gear_ratio[j],
                                                               stiffness, gear_ratio),
                                degenerate)
    return out, grids


def min_energy_over_gear(c: CycleSamples, stiffness: np.ndarray, gear_ratio: np.ndarray,
                         drive: Drive) -> tuple[float, float, float]:
    """(min E_gc, k_s, i_G) of the mechanical Eq 4.9 over the grid, exactly and fast.

    For a fixed k_s, E_gc(I_a) = sum_n |I_a c_n + e_n| dt with c = theta_a'' theta_a' and
    e = tau_ext theta_a' is convex and piecewise linear in I_a: its continuous minimiser is the
    weighted median of the breakpoints -e_n / c_n (weights |c_n|), and on the grid of
    I_a = I_rotor i_G^2 (increasing in i_G) the best grid point is one of the two neighbours of
    that minimiser.  The result equals :func:`brute_force`'s (a test checks), at 2 instead of G
    evaluations per stiffness: this makes the maps of Figure 4.10 cheap.
    """
    if drive.electrical:
        raise ValueError('the convex reduction holds for the mechanical model only')
    k = np.asarray(stiffness, dtype=float)[:, None]
    act = actuator_motion(c, k)  # (3, K, N)
    cc = act[2] * act[1]
    ee = c.torque[0] * act[1]
    weight = np.abs(cc)
    safe = np.where(weight > 0, cc, 1.0)
    breaks = np.where(weight > 0, -ee / safe, 0.0)
    order = np.argsort(breaks, axis=1)
    sb = np.take_along_axis(breaks, order, axis=1)
    sw = np.take_along_axis(weight, order, axis=1)
    cum = np.cumsum(sw, axis=1)
    half = 0.5 * cum[:, -1:]
    idx = np.minimum(np.argmax(cum >= half, axis=1), sb.shape[1] - 1)
    i_star = sb[np.arange(k.shape[0]), idx]
    inertia = drive.inertia(gear_ratio)
    j = np.clip(np.searchsorted(inertia, i_star), 1, inertia.size - 1)
    cand = np.stack([j - 1, j], axis=1)  # (K, 2)
    e_c = np.abs(inertia[cand][:, :, None] * cc[:, None, :] + ee[:, None, :]).sum(axis=2) \
        * c.dt_s
    pick = np.argmin(e_c, axis=1)
    e_best = e_c[np.arange(k.shape[0]), pick]
    g_best = cand[np.arange(k.shape[0]), pick]
    i = int(np.argmin(e_best))
    return float(e_best[i]), float(stiffness[i]), float(np.asarray(gear_ratio)[g_best[i]])
