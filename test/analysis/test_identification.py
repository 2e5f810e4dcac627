"""Identification of section 7.3 (csea_ros.analysis.identification) on exact data and on simulated
runs of the identify_* scenarios, in process and through MCAP files.

Tolerances, from the sensors of config/params/test_bench.yaml (the simulator's truth is the file's
values: m_p l = 1.2806 kg m, I_p = 0.4943 kg m^2, d_p = 0.0073 N m s/rad, k_s = 269.95 N m/rad,
friction of Table 7.2):

* m_p l_p,cg, 1 %: each hold averages ~75 IMU samples of 0.0017 rad noise, 2e-4 rad at 10 deg is
  0.1 % of sin(theta); the clamp is stiff (2000 N m/rad) but not rigid, residual motion after
  the steps adds a few 0.1 %.
* I_p, 1.5 %: the fit itself is good to ~1e-5 relative (Jacobian standard error); I_p scales with
  the m_p l_p,cg it is given (Eq 7.2), so it inherits that tolerance plus margin.
* d_p, 5 %: ~1500 IMU samples over 30 s, amplitude decay 20 %: standard error ~0.1 %; margin for
  the inherited m_p l_p,cg error and the RK4 model error.
* k_s, 2 %: per hold the IMU mean error (~2e-4 rad) is 1-2 % of the deflection (8-23 mrad);
  14 holds above 10 deg (5 deg steps in the test) average it to below 1 %.
* friction: Eq 7.3 has flat directions on 0..2.1 rad/s (alpha_0 vs alpha_1 e^{-beta_1 v},
  alpha_2 vs beta_2), so single coefficients are not identifiable; what the controller needs is
  the curve: max |error| 0.05 N m over 0.05-2 rad/s (the encoder's 1e-5 rad quantisation,
  differentiated twice through the Savitzky-Golay window, is ~1e-3 N m), every coefficient >= 0.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import run_cli

from csea_ros.analysis import identification as idn
from csea_ros.analysis.synthetic import write_run_mcap
from csea_ros.model.control import friction_torque
from csea_ros.model.params import FrictionParams, ParameterError, load_system_params
from csea_ros.model.scenario import load_scenario
from csea_ros.model.simulation import simulate


def _truth():
    from csea_ros.paths import config_dir
    return load_system_params(config_dir() / 'params' / 'test_bench.yaml')


P = _truth()
ML, IP, DP = P.load.mass_moment_kg_m, P.load.inertia_kg_m2, P.load.damping_nm_s_per_rad
KS = P.actuator.stiffness_nm_per_rad
FR = P.actuator.friction
SPEEDS = np.linspace(0.05, 2.0, 200)


# -- exact data ---------------------------------------------------------------------------------
def test_find_holds_takes_the_settled_part() -> None:
    t = np.arange(0, 6.0, 0.001)
    d = np.where(t < 2, 0.0, np.where(t < 4, 0.2, 0.1))
    d[(t > 4) & (t < 4.3)] = np.linspace(0.2, 0.1, np.count_nonzero((t > 4) & (t < 4.3)))
    holds = idn.find_holds(t, d)
    assert [round(h.level_rad, 3) for h in holds] == [0.0, 0.2, 0.1]
    assert holds[1].t_start_s == pytest.approx(3.0, abs=0.002)
    assert idn.find_holds(t[:1], d[:1]) == []


def test_mass_moment_and_stiffness_from_exact_holds() -> None:
    th = np.deg2rad([-30, -20, -10, 0, 10, 20, 30])
    tau = 1.3 * 9.81 * np.sin(th)
    fit = idn.mass_moment_from_holds(th, tau)
    assert fit.mass_moment_kg_m == pytest.approx(1.3, rel=1e-12)
    assert len(fit.per_hold_kg_m) == 6  # the 0 deg hold carries no information
    tp = np.deg2rad(np.arange(-30, 31, 1.0))
    ta = tp + 1.3 * 9.81 * np.sin(tp) / 270.0 + 0.002  # with an offset (section 7.3)
    st = idn.stiffness_from_holds(ta, tp, 1.3)
    assert st.stiffness_nm_per_rad == pytest.approx(270.0, rel=1e-9)
    assert st.offset_rad == pytest.approx(0.002, abs=1e-12)
    assert st.holds_used == 40
    with pytest.raises(idn.IdentificationError):
        idn.stiffness_from_holds(ta[25:36], tp[25:36], 1.3)  # nothing above 10 deg


def test_free_oscillation_fit_on_an_exact_trajectory() -> None:
    t = np.arange(0.0, 30.0, 0.02)
    y = idn._simulate_pendulum(t, 0.5, 0.01, 1.3 * 9.81, 0.5, 0.0, 0.002)
    fit = idn.fit_free_oscillation(t, y + 0.01, 1.3)
    assert fit.inertia_kg_m2 == pytest.approx(0.5, rel=1e-4)
    assert fit.damping_nm_s_per_rad == pytest.approx(0.01, rel=1e-2)
    assert fit.angle_offset_rad == pytest.approx(0.01, abs=1e-4)
    with pytest.raises(idn.IdentificationError):
        idn.fit_free_oscillation(t[:10], y[:10], 1.3)


def test_friction_fit_recovers_the_curve_and_stays_passive() -> None:
    rng = np.random.default_rng(1)
    v = np.concatenate([np.linspace(-2.1, -0.01, 4000), np.linspace(0.01, 2.1, 4000)])
    tau = friction_torque(v, FR) + rng.normal(0, 0.05, v.size)
    fit = idn.fit_friction(v, tau)
    fr = fit.friction
    assert min(fr.coulomb_nm, fr.breakaway_nm, fr.viscous_nm, fr.breakaway_decay_s_per_rad,
               fr.viscous_rate_s_per_rad) >= 0.0  # Eq 7.4
    err = np.abs(friction_torque(SPEEDS, fr) - friction_torque(SPEEDS, FR))
    assert err.max() < 0.05
    # no breakaway hidden below the slowest data (it would be compensated near standstill)
    assert max(fr.breakaway_decay_s_per_rad, fr.viscous_rate_s_per_rad) <= 1 / 0.05 + 1e-9
    assert fr.static_nm == pytest.approx(FR.static_nm, rel=0.1)
    # data that want a negative coefficient (friction falling with speed) stay bounded
    fit = idn.fit_friction(v, 3.0 - 0.5 * np.abs(v) * np.sign(v) + 0 * v)
    assert min(getattr(fit.friction, f) for f in ('coulomb_nm', 'breakaway_nm', 'viscous_nm',
                                                  'breakaway_decay_s_per_rad',
                                                  'viscous_rate_s_per_rad')) >= 0.0


def test_parameter_file_keeps_the_schema(tmp_path) -> None:
    out = idn.write_params_file(tmp_path / 'p.yaml', {'load.inertia_kg_m2': 0.5,
                                                      'actuator.friction.coulomb_nm': 0.2})
    p = load_system_params(out)
    assert p.load.inertia_kg_m2 == 0.5 and p.actuator.friction.coulomb_nm == 0.2
    assert p.actuator.stiffness_nm_per_rad == KS
    assert out.read_text().startswith('# Identified by csea-analyze')
    with pytest.raises(ParameterError):
        idn.write_params_file(tmp_path / 'bad.yaml', {'load.inertia_kg_m2': -1.0})
    assert not (tmp_path / 'bad.yaml').exists() and not list(tmp_path.glob('*.tmp'))


# -- simulated runs -----------------------------------------------------------------------------
@pytest.fixture(scope='module')
def pendulum_log():
    return simulate(load_scenario('identify_pendulum', [('duration_s', 62.0)]))  # 30 s free


@pytest.fixture(scope='module')
def stiffness_log():
    # 5 deg steps instead of 1 deg (25 holds, 100 s): the same regression, a shorter test
    return simulate(load_scenario('identify_stiffness', [
        ('reference.staircase_step_rad', math.radians(5.0)), ('duration_s', 100.0)]))


@pytest.fixture(scope='module')
def friction_log():
    return simulate(load_scenario('identify_friction', [('reference.ramp_duration_s', 60.0),
                                                        ('duration_s', 61.0)]))


def test_pendulum_identification_in_process(pendulum_log) -> None:
    res = idn.identify_pendulum(pendulum_log.columns)
    assert res['release_s'] == pytest.approx(32.0, abs=0.3)
    assert res['mass_moment'].mass_moment_kg_m == pytest.approx(ML, rel=0.01)
    fo = res['free_oscillation']
    assert fo.inertia_kg_m2 == pytest.approx(IP, rel=0.015)
    assert fo.damping_nm_s_per_rad == pytest.approx(DP, rel=0.05)
    assert fo.residual_rms_rad == pytest.approx(P.sensors.imu_noise_std_rad, rel=0.2)


def test_stiffness_identification_in_process(stiffness_log) -> None:
    res = idn.identify_stiffness(stiffness_log.columns, ML)
    assert res['stiffness'].stiffness_nm_per_rad == pytest.approx(KS, rel=0.02)
    assert res['stiffness'].holds_used >= 12


def test_friction_identification_in_process(friction_log) -> None:
    res = idn.identify_friction(friction_log.columns, P.actuator.inertia_kg_m2)
    fr: FrictionParams = res['friction'].friction
    err = np.abs(friction_torque(SPEEDS, fr) - friction_torque(SPEEDS, FR))
    assert err.max() < 0.05
    assert fr.static_nm == pytest.approx(FR.static_nm, rel=0.1)


def test_identification_through_mcap_and_cli(pendulum_log, stiffness_log, friction_log,
                                             tmp_path) -> None:
    topics = ['joint_states', 'actuator_command', 'controller_state', 'reference',
              'ground_contact', 'sim/ground_truth']  # what the identification reads
    runs = [write_run_mcap(log, tmp_path / f'{name}.mcap', topics=topics) for name, log in
            (('pendulum', pendulum_log), ('stiffness', stiffness_log),
             ('friction', friction_log))]
    out = tmp_path / 'identified.yaml'
    proc = run_cli('identify', *map(str, reversed(runs)), '--out', str(out), '--json',
                   str(tmp_path / 'id.json'), timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert 'Traceback' not in proc.stderr
    p = load_system_params(out)  # the controller can load it
    assert p.load.mass_moment_kg_m == pytest.approx(ML, rel=0.01)
    assert p.load.inertia_kg_m2 == pytest.approx(IP, rel=0.015)
    assert p.load.damping_nm_s_per_rad == pytest.approx(DP, rel=0.05)
    assert p.actuator.stiffness_nm_per_rad == pytest.approx(KS, rel=0.02)
    err = np.abs(friction_torque(SPEEDS, p.actuator.friction) - friction_torque(SPEEDS, FR))
    assert err.max() < 0.05
    assert not p.load.detached  # the base is the bench file, not the experiment's set-up


def test_identify_rejects_a_run_that_is_no_experiment(tmp_path, sine_mcap) -> None:
    proc = run_cli('identify', str(sine_mcap), '--out', str(tmp_path / 'x.yaml'))
    assert proc.returncode == 2
    assert 'not an identification run' in proc.stderr and 'Traceback' not in proc.stderr
    proc = run_cli('identify', str(sine_mcap), '--experiment', 'stiffness', '--out',
                   str(tmp_path / 'x.yaml'))
    assert proc.returncode == 3 and 'no static hold' in proc.stderr, proc.stderr
    assert not (tmp_path / 'x.yaml').exists()
