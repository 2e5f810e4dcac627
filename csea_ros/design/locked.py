"""The SEA locked in stance (section 4.3 "Impact of a locked actuator", Table 4.9, section 5.4).

The adjusted trajectories are the model's :class:`~csea_ros.model.reference.LockedStanceReference`
(the same object the closed-loop simulation and the ROS reference node use): theta_a held at its
value at 50 % of the cycle during stance, Eq 6.24 in swing, refitted to the 8th-order Fourier
series.  In stance the brake holds the actuator, so the motor's torque and velocity are zero
(the thesis sets the torque to zero; a locked actuator does not move either) and the brake draws
its rated power (6 W, section 5.4: 3.9 J per 1.3 s cycle at 50 % stance).  In swing tau_a =
I_a theta_a'' + tau_ext (Eq 4.8) and the supply power follows Eq 4.13-4.19.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model.gait import GaitModel
from ..model.params import BrakeParams
from ..model.reference import LockedStanceReference
from .inertia import Drive
from .objectives import NAMES, objectives


@dataclass(frozen=True)
class LockedCycle:
    t_s: np.ndarray
    dt_s: float
    actuator: np.ndarray  # (3, n) theta_a, theta_a', theta_a'' of the adjusted trajectory
    knee: np.ndarray  # (3, n) theta_ext from Eq 4.5
    torque: np.ndarray  # (3, n) tau_ext
    stance: np.ndarray  # (n,) bool, brake engaged
    lock_angle_rad: float


def locked_cycle(model: GaitModel, cycle_period_s: float, body_mass_kg: float,
                 stiffness_nm_per_rad: float, samples: int = 1000,
                 lock_end_fraction: float = 0.5) -> LockedCycle:
    ref = LockedStanceReference(model, cycle_period_s, body_mass_kg, stiffness_nm_per_rad,
                                lock_end_fraction)
    t = np.arange(samples) * (cycle_period_s / samples)
    s = ref.evaluate(t)
    return LockedCycle(t, cycle_period_s / samples, s.actuator, s.knee, s.torque,
                       s.progress < lock_end_fraction, float(ref.lock_angle_rad))  # type: ignore


def locked_power(lc: LockedCycle, gear_ratio: np.ndarray | float, drive: Drive) -> np.ndarray:
    """Supply (or mechanical) power of the motor, zero while locked; gear ratios (G, 1)."""
    g = np.asarray(gear_ratio, dtype=float)
    tau_a = drive.inertia(g) * lc.actuator[2] + lc.torque[0]  # Eq 4.8
    tau_a = np.where(lc.stance, 0.0, tau_a)
    vel = np.broadcast_to(np.where(lc.stance, 0.0, lc.actuator[1]), tau_a.shape)
    return drive.power(g, tau_a, vel)


def brake_energy_j(lc: LockedCycle, brake: BrakeParams) -> float:
    """Rated brake power over the locked time (section 5.4)."""
    return float(brake.power_w * np.count_nonzero(lc.stance) * lc.dt_s)


@dataclass(frozen=True)
class LockedResult:
    stiffness_nm_per_rad: float
    gear_ratio: float
    objectives: dict[str, float]  # motor + drive train only (Table 4.9)
    brake_j: float
    lock_angle_rad: float
    on_edge: list[str]

    @property
    def with_brake(self) -> dict[str, float]:
        """E_gc and E_gc,rec including the brake (section 5.4)."""
        return {'E_gc': self.objectives['E_gc'] + self.brake_j,
                'E_gc_rec': self.objectives['E_gc_rec'] + self.brake_j}

    def to_dict(self) -> dict:
        return {'k_s_nm_per_rad': self.stiffness_nm_per_rad, 'i_G': self.gear_ratio,
                'objectives': self.objectives, 'brake_j': self.brake_j,
                'with_brake': self.with_brake, 'lock_angle_rad': self.lock_angle_rad,
                'on_edge': self.on_edge}


def gear_sweep(lc: LockedCycle, gear_ratio: np.ndarray, drive: Drive) -> dict[str, np.ndarray]:
    """Every objective for every gear ratio, shape (G,)."""
    return objectives(locked_power(lc, np.asarray(gear_ratio, dtype=float)[:, None], drive),
                      lc.dt_s)


def optimise_locked(lc: LockedCycle, stiffness_nm_per_rad: float, gear_ratio: np.ndarray,
                    drive: Drive, brake: BrakeParams, objective: str = 'E_gc_rec'
                    ) -> LockedResult:
    """The gear ratio minimising ``objective`` (the thesis: min E_gc,rec -> i_G = 74)."""
    if objective not in NAMES:
        raise ValueError(f'unknown objective {objective!r}')
    g = np.asarray(gear_ratio, dtype=float)
    sweep = gear_sweep(lc, g, drive)
    j = int(np.argmin(sweep[objective]))
    edge = []
    if j == 0:
        edge.append(f'i_G at the grid minimum {g[0]:g}')
    if j == g.size - 1:
        edge.append(f'i_G at the grid maximum {g[-1]:g}')
    return LockedResult(stiffness_nm_per_rad, float(g[j]),
                        {k: float(v[j]) for k, v in sweep.items()}, brake_energy_j(lc, brake),
                        lc.lock_angle_rad, edge)


def evaluate_locked(lc: LockedCycle, stiffness_nm_per_rad: float, gear_ratio: float,
                    drive: Drive, brake: BrakeParams) -> LockedResult:
    sweep = gear_sweep(lc, np.array([gear_ratio]), drive)
    return LockedResult(stiffness_nm_per_rad, float(gear_ratio),
                        {k: float(v[0]) for k, v in sweep.items()}, brake_energy_j(lc, brake),
                        lc.lock_angle_rad, [])
