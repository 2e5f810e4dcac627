"""The whole of chapter 4 in one call: :func:`run_study` returns every table and map as plain data
(``design.json``) plus the arrays the report draws.

Numbers the thesis gives are in :data:`THESIS` (its gait data: Winter's [6], 75 kg, 1.3 s) so the
report can put ours beside them.
"""
from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..model.params import BrakeParams, DrivetrainParams, ParameterError
from .catalogue import Catalogue
from .dynamics import PendulumLeg, antiresonance_stiffness, natural_dynamics
from .gait_input import DesignGait, sample_cycle
from .inertia import Drive, brute_force, direct_drive_power, min_energy_over_gear
from .locked import evaluate_locked, locked_cycle, optimise_locked
from .no_inertia import optimise_no_inertia
from .objectives import NAMES, objectives

# The thesis's figures (chapter 4, section 5.4) for the side-by-side tables.
THESIS: dict[str, Any] = {
    'table_4_1': {'torque_max_nm_per_kg': 0.49, 'range_of_motion_deg': [0.0, 66.5],
                  'velocity_max_deg_per_s': 286.8, 'power_max_w_per_kg': 0.29,
                  'power_min_w_per_kg': -0.73},
    'table_4_3': {
        'E_gc': {'value': 0.145, 'k_s': 3.94, 'k_p': 0.0, 'theta_a0': 0.49},
        'E_gc_rec': {'value': -7.79e7, 'k_s': 1.28e9, 'k_p': 2.9e9, 'theta_a0': -6.28},
        'E_gc_pos': {'value': 0.0136, 'k_s': 4.02, 'k_p': 0.017, 'theta_a0': 1.9},
        'E_gc_neg': {'value': -3.18e9, 'k_s': 0.0, 'k_p': 13.14, 'theta_a0': -6.28},
        'P_max': {'value': 6.1120e-5, 'k_s': 181.17, 'k_p': 0.04, 'theta_a0': 0.05},
        'sea_E_gc': {'value': 0.147, 'k_s': 3.94}},
    'table_4_4': {
        'E_gc': {'value': 10.93, 'da': 11.75, 'k_s': 296, 'i_G': 32},
        'E_gc_rec': {'value': -89.8502, 'da': -8.84, 'k_s': 1, 'i_G': 200},
        'E_gc_pos': {'value': 1.05, 'da': 1.46, 'k_s': 296, 'i_G': 32},
        'E_gc_neg': {'value': -2.47e4, 'da': -21.69, 'k_s': 1, 'i_G': 200},
        'P_max': {'value': 34.04, 'da': 34.14, 'k_s': 1000, 'i_G': 44}},
    'table_4_8': {
        'E_gc': {'value': 12.86, 'da': 14.76, 'k_s': 168, 'i_G': 100},
        'E_gc_rec': {'value': 4.19, 'da': 5.87, 'k_s': 168, 'i_G': 105},
        'E_gc_pos': {'value': 8.55, 'da': 10.35, 'k_s': 168, 'i_G': 104},
        'E_gc_neg': {'value': -2.47e4, 'da': -21.6946, 'k_s': 1, 'i_G': 200},
        'P_max': {'value': 36.02, 'da': 40.49, 'k_s': 238, 'i_G': 127}},
    'table_4_9': {'locked': {'E_gc': 4.3, 'E_gc_rec': -3.67, 'k_s': 296, 'i_G': 74},
                  'unlocked': {'E_gc': 12.86, 'E_gc_rec': 4.19, 'k_s': 168, 'i_G': 95},
                  'da': {'E_gc': 14.86, 'E_gc_rec': 6.3, 'i_G': 95},
                  'brake_j': 3.9, 'locked_with_brake_E_gc_rec': 0.23},
    'figure_4_10_k_s_range': [234, 354],
    'figure_4_11_i_G_range': [53, 166],
    'dynamics': {'first_resonance_hz': 0.744, 'antiresonance_hz': 3.82,
                 'second_resonance_hz': {26: 25.0, 31: 21.1, 36: 18.3}, 'k_o_nm_per_rad': 0.41},
}


def _positive(name: str, value: float) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
            or value <= 0:
        raise ParameterError(f'{name} must be a finite number > 0, got {value!r}')


@dataclass(frozen=True)
class StudyConfig:
    """What to compute; defaults are the thesis's (75 kg, 1.3 s, Tables 4.4/4.8 grids)."""

    subject_mass_kg: float = 75.0
    cycle_period_s: float = 1.3
    stiffness_grid_nm_per_rad: tuple[float, float, float] = (1.0, 1000.0, 1.0)  # start, stop, step
    gear_grid: tuple[float, float, float] = (1.0, 200.0, 1.0)
    locked_stiffness_nm_per_rad: float = 296.0  # section 4.3: the physiological stiffness
    masses_kg: tuple[float, float, float] = (60.0, 90.0, 2.5)  # section 4.4
    cycle_periods_s: tuple[float, float, float] = (1.0, 3.0, 0.1)
    samples_mechanical: int = 1000
    samples_electrical: int = 500
    samples_maps: int = 250
    maps: bool = True
    dynamics_gear_ratios: tuple[float, ...] = (26.0, 31.0, 36.0)
    brake: BrakeParams = field(default_factory=BrakeParams)
    drivetrain: DrivetrainParams = field(default_factory=DrivetrainParams)

    def validate(self) -> StudyConfig:
        _positive('subject_mass_kg', self.subject_mass_kg)
        _positive('cycle_period_s', self.cycle_period_s)
        _positive('locked_stiffness_nm_per_rad', self.locked_stiffness_nm_per_rad)
        for name in ('stiffness_grid_nm_per_rad', 'gear_grid', 'masses_kg', 'cycle_periods_s'):
            lo, hi, step = getattr(self, name)
            for v in (lo, hi, step):
                _positive(name, v)
            if hi < lo:
                raise ParameterError(f'{name}: stop {hi} below start {lo}')
        if self.gear_grid[0] < 1:
            raise ParameterError('gear_grid: a gear ratio below 1 is not a reduction')
        for name in ('samples_mechanical', 'samples_electrical', 'samples_maps'):
            if getattr(self, name) < 64:
                raise ParameterError(f'{name} must be >= 64')
        self.brake.validate('brake')
        self.drivetrain.validate('drivetrain')
        return self

    @staticmethod
    def _range(r: tuple[float, float, float]) -> np.ndarray:
        lo, hi, step = r
        return lo + step * np.arange(int(math.floor((hi - lo) / step + 1e-9)) + 1)

    def stiffness_grid(self) -> np.ndarray:
        return self._range(self.stiffness_grid_nm_per_rad)

    def gear_ratios(self) -> np.ndarray:
        return self._range(self.gear_grid)


def gait_characteristics(gait: DesignGait, cycle_period_s: float
                         ) -> dict[str, float | list[float]]:
    """Table 4.1 of a gait (per kg; velocity at ``cycle_period_s``)."""
    c = sample_cycle(gait.model, cycle_period_s, 1.0, 2000)
    p = c.torque[0] * c.knee[1]
    return {'torque_max_nm_per_kg': float(np.max(c.torque[0])),
            'range_of_motion_deg': [float(np.rad2deg(c.knee[0].min())),
                                    float(np.rad2deg(c.knee[0].max()))],
            'velocity_max_deg_per_s': float(np.rad2deg(np.max(np.abs(c.knee[1])))),
            'power_max_w_per_kg': float(p.max()), 'power_min_w_per_kg': float(p.min()),
            'net_work_j_per_kg': float(np.sum(p) * c.dt_s)}


def _maps(gait: DesignGait, cfg: StudyConfig, drive: Drive, electrical: Drive
          ) -> dict[str, Any]:
    """Figures 4.10 and 4.11: optimal k_s (min E_gc, Eq 4.9) and the locked SEA's optimal i_G
    (min E_gc,rec with efficiencies, at that k_s) over subject mass and cycle time."""
    masses = cfg._range(cfg.masses_kg)
    periods = cfg._range(cfg.cycle_periods_s)
    ks_grid, g_grid = cfg.stiffness_grid(), cfg.gear_ratios()
    k_map = np.empty((masses.size, periods.size))
    g_map_inertia = np.empty_like(k_map)
    g_map_locked = np.empty_like(k_map)
    for i, m in enumerate(masses):
        for j, t in enumerate(periods):
            c = sample_cycle(gait.model, float(t), float(m), cfg.samples_maps)
            _, k, g = min_energy_over_gear(c, ks_grid, g_grid, drive)
            k_map[i, j], g_map_inertia[i, j] = k, g
            lc = locked_cycle(gait.model, float(t), float(m), k, cfg.samples_maps)
            res = optimise_locked(lc, k, g_grid, electrical, cfg.brake, 'E_gc_rec')
            g_map_locked[i, j] = res.gear_ratio

    def edge_share(a: np.ndarray, grid: np.ndarray) -> dict[str, float]:
        return {'at_minimum': float(np.mean(a == grid[0])),
                'at_maximum': float(np.mean(a == grid[-1]))}

    return {'masses_kg': masses.tolist(), 'cycle_periods_s': periods.tolist(),
            'k_s_opt_nm_per_rad': k_map.tolist(), 'i_G_of_k_s_opt': g_map_inertia.tolist(),
            'i_G_locked_opt': g_map_locked.tolist(),
            'k_s_range': [float(k_map.min()), float(k_map.max())],
            'i_G_locked_range': [float(g_map_locked.min()), float(g_map_locked.max())],
            'k_s_edges': edge_share(k_map, ks_grid),
            'i_G_of_k_s_edges': edge_share(g_map_inertia, g_grid),
            'i_G_locked_edges': edge_share(g_map_locked, g_grid)}


def _catalogue_rows(gait: DesignGait, cfg: StudyConfig, catalogue: Catalogue,
                    stiffnesses: list[float]) -> list[dict[str, Any]]:
    rows = []
    g_grid = cfg.gear_ratios()
    cyc = sample_cycle(gait.model, cfg.cycle_period_s, cfg.subject_mass_kg,
                       cfg.samples_electrical)
    for motor in catalogue.motors:
        for k in stiffnesses:
            lc = locked_cycle(gait.model, cfg.cycle_period_s, cfg.subject_mass_kg, k,
                              cfg.samples_electrical)
            drive = Drive(motor.params, cfg.drivetrain, electrical=True)
            best = optimise_locked(lc, k, g_grid, drive, cfg.brake, 'E_gc_rec')
            options = [('optimum', best.gear_ratio, cfg.drivetrain.gear_efficiency)] + [
                (gear.name, gear.ratio, gear.efficiency) for gear in catalogue.gears]
            for label, ratio, eff in options:
                d = Drive(motor.params, dataclasses.replace(cfg.drivetrain, gear_efficiency=eff),
                          electrical=True)
                r = evaluate_locked(lc, k, ratio, d, cfg.brake)
                da = objectives(direct_drive_power(cyc, np.array([[ratio]]), d), cyc.dt_s)
                rows.append({'motor': motor.name, 'motor_key': motor.key,
                             'motor_verified': motor.verified, 'gear': label, 'i_G': ratio,
                             'k_s_nm_per_rad': k, 'locked': r.to_dict(),
                             'da_E_gc': float(da['E_gc'][0]),
                             'da_E_gc_rec': float(da['E_gc_rec'][0]),
                             'torque_peak_motor_nm': _peak_motor_torque(lc, ratio, d)})
    return rows


def _peak_motor_torque(lc: Any, ratio: float, drive: Drive) -> float:
    tau_a = drive.inertia(ratio) * lc.actuator[2] + lc.torque[0]
    return float(np.max(np.abs(np.where(lc.stance, 0.0, tau_a))) / ratio)


def run_study(gait: DesignGait, cfg: StudyConfig, catalogue: Catalogue) -> dict[str, Any]:
    """Every table and map of chapter 4 for ``gait`` (JSON-serialisable) and its timings."""
    cfg.validate()
    timings: dict[str, float] = {}
    base_motor = catalogue.motors[0].params
    mech = Drive(base_motor, cfg.drivetrain, electrical=False)
    elec = Drive(base_motor, cfg.drivetrain, electrical=True)
    ks_grid, g_grid = cfg.stiffness_grid(), cfg.gear_ratios()
    out: dict[str, Any] = {'gait': {'name': gait.name, 'source': gait.source,
                                    'cycles_averaged': gait.cycles_averaged,
                                    'recorded_cycle_period_s': gait.cycle_period_s},
                           'config': {'subject_mass_kg': cfg.subject_mass_kg,
                                      'cycle_period_s': cfg.cycle_period_s,
                                      'stiffness_grid_nm_per_rad': list(
                                          cfg.stiffness_grid_nm_per_rad),
                                      'gear_grid': list(cfg.gear_grid),
                                      'motor': catalogue.motors[0].name}}
    t0 = time.perf_counter()
    out['table_4_1'] = gait_characteristics(gait, cfg.cycle_period_s)
    timings['table_4_1'] = time.perf_counter() - t0

    t0 = time.perf_counter()
    per_kg = sample_cycle(gait.model, cfg.cycle_period_s, 1.0, 400)
    spea = optimise_no_inertia(per_kg, parallel=True)
    sea = optimise_no_inertia(per_kg, parallel=False)
    da0 = objectives(per_kg.torque[0] * per_kg.knee[1], per_kg.dt_s)
    out['table_4_3'] = {'spea': {k: v.to_dict() for k, v in spea.items()},
                        'sea': {k: v.to_dict() for k, v in sea.items()},
                        'knee': {k: float(v) for k, v in da0.items()}}
    timings['table_4_3'] = time.perf_counter() - t0

    t0 = time.perf_counter()
    c_mech = sample_cycle(gait.model, cfg.cycle_period_s, cfg.subject_mass_kg,
                          cfg.samples_mechanical)
    t44, grids44 = brute_force(c_mech, ks_grid, g_grid, mech)
    out['table_4_4'] = {k: v.to_dict() for k, v in t44.items()}
    timings['table_4_4'] = time.perf_counter() - t0

    t0 = time.perf_counter()
    c_el = sample_cycle(gait.model, cfg.cycle_period_s, cfg.subject_mass_kg,
                        cfg.samples_electrical)
    t48, grids48 = brute_force(c_el, ks_grid, g_grid, elec)
    out['table_4_8'] = {k: v.to_dict() for k, v in t48.items()}
    timings['table_4_8'] = time.perf_counter() - t0

    t0 = time.perf_counter()
    k_lock = cfg.locked_stiffness_nm_per_rad
    lc = locked_cycle(gait.model, cfg.cycle_period_s, cfg.subject_mass_kg, k_lock,
                      cfg.samples_electrical)
    locked = optimise_locked(lc, k_lock, g_grid, elec, cfg.brake, 'E_gc_rec')
    unlocked = t48['E_gc_rec']
    da_l = objectives(direct_drive_power(c_el, np.array([[locked.gear_ratio]]), elec), c_el.dt_s)
    da_u = objectives(direct_drive_power(c_el, np.array([[unlocked.gear_ratio]]), elec),
                      c_el.dt_s)
    k_opt_mech = t44['E_gc'].stiffness_nm_per_rad
    lc_opt = locked_cycle(gait.model, cfg.cycle_period_s, cfg.subject_mass_kg, k_opt_mech,
                          cfg.samples_electrical)
    locked_opt = optimise_locked(lc_opt, k_opt_mech, g_grid, elec, cfg.brake, 'E_gc_rec')
    iu = int(np.searchsorted(ks_grid, unlocked.stiffness_nm_per_rad))
    unlocked_egc = float(grids48['E_gc'][iu, int(np.searchsorted(g_grid, unlocked.gear_ratio))])
    out['table_4_9'] = {
        'locked': locked.to_dict(), 'locked_at_k_s_opt': locked_opt.to_dict(),
        'unlocked': {'k_s_nm_per_rad': unlocked.stiffness_nm_per_rad,
                     'i_G': unlocked.gear_ratio, 'E_gc': unlocked_egc,
                     'E_gc_rec': unlocked.value},
        'da_at_locked_i_G': {'i_G': locked.gear_ratio, 'E_gc': float(da_l['E_gc'][0]),
                             'E_gc_rec': float(da_l['E_gc_rec'][0])},
        'da_at_unlocked_i_G': {'i_G': unlocked.gear_ratio, 'E_gc': float(da_u['E_gc'][0]),
                               'E_gc_rec': float(da_u['E_gc_rec'][0])}}
    timings['table_4_9'] = time.perf_counter() - t0

    t0 = time.perf_counter()
    leg = PendulumLeg()
    dyn_k = [k_lock, k_opt_mech]
    dyn_g = sorted(set(cfg.dynamics_gear_ratios) | {t44['E_gc'].gear_ratio, locked.gear_ratio})
    out['dynamics'] = {
        'leg': dataclasses.asdict(leg),
        'cases': [natural_dynamics(leg, k, g, base_motor.rotor_inertia_kg_m2).to_dict()
                  for k in dyn_k for g in dyn_g],
        'k_o_nm_per_rad': antiresonance_stiffness(leg, cfg.cycle_period_s),
        'gait_base_frequency_hz': 1.0 / cfg.cycle_period_s}
    timings['dynamics'] = time.perf_counter() - t0

    if cfg.maps:
        t0 = time.perf_counter()
        out['maps'] = _maps(gait, cfg, mech, elec)
        timings['maps'] = time.perf_counter() - t0

    t0 = time.perf_counter()
    out['catalogue'] = {'path': catalogue.path,
                        'rows': _catalogue_rows(gait, cfg, catalogue,
                                                sorted({k_lock, k_opt_mech}))}
    timings['catalogue'] = time.perf_counter() - t0
    out['timings_s'] = {**timings, 'total': float(sum(timings.values()))}
    out['_arrays'] = {'grids_4_4': grids44, 'grids_4_8': grids48, 'ks_grid': ks_grid,
                      'g_grid': g_grid, 'locked_cycle': lc, 'cycle_mech': c_mech,
                      'cycle_el': c_el}
    return out


__all__ = ['NAMES', 'THESIS', 'StudyConfig', 'gait_characteristics', 'run_study']
