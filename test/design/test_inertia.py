"""Eq 4.3, 4.9 and the efficiency chain on the grid (Tables 4.4, 4.8)."""
import dataclasses

import numpy as np
import pytest

from csea_ros.design.gait_input import sample_cycle, shipped_gait
from csea_ros.design.inertia import (
    Drive,
    brute_force,
    direct_drive_power,
    grid_objectives,
    min_energy_over_gear,
    sea_power,
)
from csea_ros.design.objectives import objectives
from csea_ros.model.electrical import power_series
from csea_ros.model.params import DrivetrainParams, SystemParams

from .helpers import spring_gait

GAIT = shipped_gait()
C = sample_cycle(GAIT.model, 1.3, 75.0, 500)


def test_spring_carrying_the_torque_needs_no_energy_for_any_gear():
    """tau = -K theta: at k_s = K, theta_a is constant, so tau_a theta_a' = 0 whatever I_a."""
    c = sample_cycle(spring_gait(4.0).model, 1.3, 75.0, 400)
    ks = np.arange(250.0, 351.0)
    g = np.arange(1.0, 201.0, 10.0)
    best, grids = brute_force(c, ks, g, Drive())
    assert best['E_gc'].stiffness_nm_per_rad == 300.0
    row = grids['E_gc'][list(ks).index(300.0)]
    assert np.all(row < 1e-9 * grids['E_gc'].max())


def test_direct_drive_limit_for_stiff_springs():
    """Eq 4.9 -> Eq 4.3 as k_s -> infinity; the gap shrinks like 1/k_s."""
    g = np.array([32.0])
    da = objectives(direct_drive_power(C, g[:, None], Drive()), C.dt_s)['E_gc'][0]
    ks = np.array([1e3, 1e4, 1e5, 1e6])
    e = grid_objectives(C, ks, g, Drive())['E_gc'][:, 0]
    gap = np.abs(e - da)
    assert np.all(np.diff(gap) < 0)
    assert gap[-1] < 1e-4 * da
    assert gap[1] / gap[0] == pytest.approx(0.1, rel=0.2)  # first order in 1/k_s


def test_model_power_series_is_what_the_grid_uses():
    """The grid's electrical power equals the model's power_series at one parameter set."""
    k, g = 168.0, 100.0
    p_grid = sea_power(C, np.array(k), np.array(g), Drive(electrical=True))
    act_v = C.knee[1] + C.torque[1] / k
    act_a = C.knee[2] + C.torque[2] / k
    tau = 1.81e-5 * g * g * act_a + C.torque[0]
    params = SystemParams(actuator=dataclasses.replace(SystemParams().actuator, gear_ratio=g))
    ps = power_series(params, tau, act_v, np.zeros(tau.shape, bool))
    assert np.allclose(p_grid, ps.motor_w, rtol=1e-12, atol=1e-12)


def test_convex_reduction_equals_brute_force():
    ks = np.arange(20.0, 400.0, 7.0)
    g = np.arange(1.0, 201.0, 3.0)
    best, _ = brute_force(C, ks, g, Drive())
    e, k, gg = min_energy_over_gear(C, ks, g, Drive())
    assert e == pytest.approx(best['E_gc'].value, rel=1e-12)
    assert (k, gg) == (best['E_gc'].stiffness_nm_per_rad, best['E_gc'].gear_ratio)


def test_direct_drive_energy_convex_in_inertia():
    """E_gc(I_a) = integral |I_a theta'' theta' + tau theta'| is convex (abs of an affine map)."""
    g = np.sqrt(np.linspace(1.0, 200.0 ** 2, 60))[:, None]
    e = objectives(direct_drive_power(C, g, Drive()), C.dt_s)['E_gc']
    assert np.all(np.diff(e, 2) >= -1e-9 * e.max())


def test_supply_energy_monotone_in_component_efficiencies():
    """Lower efficiency never lowers the supply power: P_supply >= P_mech pointwise, and
    E_gc,rec rises as any one efficiency of Table 4.7 falls."""
    ks, g = np.array([168.0]), np.array([100.0])
    mech = sea_power(C, ks[:, None, None], g[None, :, None], Drive())
    prev = None
    for eta in (1.0, 0.9, 0.8, 0.7, 0.5):
        d = Drive(drivetrain=DrivetrainParams(gear_efficiency=eta), electrical=True)
        p = sea_power(C, ks[:, None, None], g[None, :, None], d)
        assert np.all(p >= mech - 1e-12)
        e = objectives(p, C.dt_s)['E_gc_rec'].item()
        if prev is not None:
            assert e > prev
        prev = e


def test_table_4_4_optimum_matches_no_inertia_limit_on_shipped_data():
    """On the shipped data the least inertia wins (i_G = 1, the grid's edge); there I_a is
    negligible, so the optimal k_s is the Table 4.3 SEA optimum times m_h (1 N m/rad grid)."""
    from csea_ros.design.no_inertia import optimise_no_inertia
    best, _ = brute_force(C, np.arange(1.0, 1001.0), np.arange(1.0, 201.0), Drive())
    assert best['E_gc'].gear_ratio == 1.0 and best['E_gc'].on_edge
    per_kg = optimise_no_inertia(sample_cycle(GAIT.model, 1.3, 1.0, 500), parallel=False)
    assert best['E_gc'].stiffness_nm_per_rad == pytest.approx(
        75.0 * per_kg['E_gc'].stiffness_nm_per_kg_rad, abs=1.0)
    assert best['E_gc_rec'].degenerate  # mechanical E_gc,rec: the knee's net work everywhere
