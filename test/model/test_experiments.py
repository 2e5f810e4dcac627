"""Identification trajectories (csea_ros.model.experiments) and the detached-pendulum plant."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from csea_ros.model.experiments import (
    StaircaseTrajectory,
    VelocityRampTrajectory,
    smootherstep_derivatives,
    staircase_levels,
)
from csea_ros.model.params import ParameterError
from csea_ros.model.plant import Plant
from csea_ros.model.scenario import load_scenario


def _numeric_derivative(f, t: np.ndarray, h: float = 1e-5) -> np.ndarray:
    return (f(t + h) - f(t - h)) / (2 * h)


def test_staircase_levels_follow_section_7_3() -> None:
    levels = staircase_levels(math.radians(30), math.radians(1))
    assert len(levels) == 121  # 0..30 (31), 29..-30 (60), -29..0 (30)
    deg = np.rad2deg(levels)
    assert deg[0] == 0 and deg[30] == pytest.approx(30) and deg[90] == pytest.approx(-30)
    assert deg[-1] == pytest.approx(0)
    assert np.allclose(np.abs(np.diff(deg)), 1.0)
    with pytest.raises(ValueError):
        staircase_levels(0.5, 0.0)


def test_smootherstep_is_c3() -> None:
    s = smootherstep_derivatives(np.array([0.0, 1.0]), 4)
    assert s[0].tolist() == [0.0, 1.0]
    for k in (1, 2, 3):
        assert np.allclose(s[k], 0.0)
    u = np.linspace(0.01, 0.99, 50)
    d = smootherstep_derivatives(u, 4)
    for k in range(4):
        num = _numeric_derivative(lambda x, k=k: smootherstep_derivatives(x, 4)[k], u)
        assert np.allclose(num, d[k + 1], atol=1e-4)


def test_staircase_holds_levels_and_derivatives_are_analytic() -> None:
    tr = StaircaseTrajectory((0.0, 0.2, -0.1), hold_s=2.0, transition_s=0.5)
    assert not tr.periodic and math.isinf(tr.period_s()) and tr.duration_s == 6.0
    d = tr.derivatives(np.array([0.0, 1.9, 2.6, 3.9, 4.6, 5.9, 100.0]), 4)
    assert np.allclose(d[0], [0.0, 0.0, 0.2, 0.2, -0.1, -0.1, -0.1])
    assert np.allclose(d[1:], 0.0)
    t = np.linspace(2.01, 2.49, 40)
    d = tr.derivatives(t, 4)
    for k in range(4):
        num = _numeric_derivative(lambda x, k=k: tr.derivatives(x, 4)[k], t)
        assert np.allclose(num, d[k + 1], rtol=1e-4, atol=1e-4)
    assert [h[2] for h in tr.hold_intervals()] == [0.0, 0.2, -0.1]
    with pytest.raises(ValueError):
        StaircaseTrajectory((), 1.0, 0.5)
    with pytest.raises(ValueError):
        StaircaseTrajectory((0.1,), 1.0, 2.0)


def test_velocity_ramp_profile_and_integral() -> None:
    tr = VelocityRampTrajectory(2.1, 960.0)
    t = np.array([0.0, 240.0, 480.0, 720.0, 960.0, 1000.0])
    d = tr.derivatives(t, 4)
    assert np.allclose(d[1], [0.0, 2.1, 0.0, -2.1, 0.0, 0.0])
    assert d[0][0] == 0.0 and d[0][4] == pytest.approx(0.0, abs=1e-9)  # back where it started
    assert d[0][2] == pytest.approx(0.5 * 2.1 * 240 + 0.5 * 2.1 * 240)  # area of the triangle
    tt = np.linspace(1.0, 959.0, 300)
    num = _numeric_derivative(lambda x: tr.derivatives(x, 1)[0], tt, 1e-4)
    assert np.allclose(num, tr.derivatives(tt, 1)[1], atol=1e-6)
    assert np.all(tr.derivatives(tt, 4)[3:] == 0.0)
    with pytest.raises(ValueError):
        VelocityRampTrajectory(0.0, 10.0)


def test_scenarios_load_and_validate() -> None:
    st = load_scenario('identify_stiffness')
    assert len(st.reference.staircase().levels_rad) == 121
    assert st.run_duration_s == pytest.approx(484.0)
    pe = load_scenario('identify_pendulum')
    assert pe.params.load.detached and pe.params.load.fixture_release_s == 32.0
    assert len(pe.reference.levels_rad) == 8
    fr = load_scenario('identify_friction')
    assert fr.params.load.detached and fr.reference.trajectory == 'velocity_ramp'
    with pytest.raises(ParameterError):
        load_scenario('identify_stiffness', [('reference.staircase_step_rad', 0.0)])
    with pytest.raises(ParameterError):
        load_scenario('identify_pendulum', [('reference.levels_rad', 'x')])
    with pytest.raises(ParameterError):
        load_scenario('thesis_sim', [('params.load.detached', True)])  # gait load


def _bench(**load):
    sc = load_scenario('bench_hold')
    return dataclasses.replace(sc.params, load=dataclasses.replace(sc.params.load, **load))


def test_detached_pendulum_swings_freely_with_energy_decaying_by_its_damping() -> None:
    params = _bench(detached=True)
    plant = Plant(params, 4)
    plant.reset(0.0, 0.0, 0.5, 0.0)
    ld = params.load
    e0 = ld.gravity_torque_gain_nm * (1 - math.cos(0.5))
    peak = 0.0
    for _ in range(3000):  # 3 s, the actuator is pushed but the pendulum does not feel it
        plant.advance(0.001, 5.0, False, 0.0, 0.0)
        peak = max(peak, abs(plant.state.knee_angle))
        assert plant.state.spring_torque == 0.0
    s = plant.state
    e = 0.5 * ld.inertia_kg_m2 * s.knee_velocity ** 2 + ld.gravity_torque_gain_nm * (
        1 - math.cos(s.knee_angle))
    # d_p = 0.0073: E(t) ~ E0 exp(-d_p t / I_p) for a lightly damped oscillation
    assert e == pytest.approx(e0 * math.exp(-ld.damping_nm_s_per_rad * 3.0 / ld.inertia_kg_m2),
                              rel=0.01)
    assert peak == pytest.approx(0.5, abs=1e-3)
    assert s.actuator_velocity > 0.0  # the actuator turned on its own (minus friction)


def test_fixture_clamps_until_release_and_measures_the_gravity_torque() -> None:
    params = _bench(detached=True, fixture_stiffness_nm_per_rad=2000.0,
                    fixture_damping_nm_s_per_rad=50.0, fixture_release_s=2.0)
    plant = Plant(params, 4)
    plant.reset(0.3, 0.0, 0.3, 0.0, locked=True, brake_activation=1.0)
    for _ in range(1999):
        plant.advance(0.001, 0.0, True, 0.0, 0.0)
    s = plant.state
    gravity = params.load.gravity_torque_gain_nm * math.sin(s.knee_angle)
    assert s.spring_torque == pytest.approx(gravity, rel=1e-3)  # Eq 7.1 equilibrium
    assert abs(s.knee_angle - 0.3) < 0.01
    for _ in range(500):
        plant.advance(0.001, 0.0, True, 0.0, 0.0)
    assert plant.state.spring_torque == 0.0
    assert plant.state.knee_angle < 0.2  # released: falling


def test_attached_plant_is_unchanged_by_the_detached_option() -> None:
    params = _bench()
    a, b = Plant(params, 4), Plant(dataclasses.replace(
        params, load=dataclasses.replace(params.load, fixture_stiffness_nm_per_rad=99.0,
                                         fixture_release_s=5.0)), 4)
    for p in (a, b):
        p.reset(0.1, 0.0, 0.05, 0.0)
        for k in range(500):
            p.advance(0.001, 3.0 * math.sin(0.01 * k), False, 0.0, 0.0)
    assert a.state == b.state  # fixture settings have no effect unless detached
