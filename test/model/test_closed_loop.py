"""Closed-loop behaviour of the thesis scenarios (sections 6.2-6.5), in process."""
import dataclasses
import math

import numpy as np
import pytest
from scipy import signal

from csea_ros.model.control import inertia_shaping, resolve_gains
from csea_ros.model.params import ActuatorParams, LoadParams, SystemParams
from csea_ros.model.plant import Plant
from csea_ros.model.scenario import load_scenario
from csea_ros.model.simulation import simulate, summarise


@pytest.fixture(scope='module')
def thesis_run():
    sc = load_scenario('thesis_sim')
    return sc, simulate(sc)


def _runs(values):
    """(value, start index, end index) of each run of equal values."""
    edges = np.flatnonzero(np.diff(values)) + 1
    starts = np.concatenate([[0], edges])
    ends = np.concatenate([edges, [len(values)]])
    return [(values[s], s, e) for s, e in zip(starts, ends, strict=True)]


def test_thesis_sim_is_stable_over_20_cycles(thesis_run):
    sc, log = thesis_run
    s = summarise(log)
    assert sc.cycles == 20 and len(log) == 26000
    assert s['stable'] and s['cycles'] == 18  # first and last excluded (section 7.6)
    assert s['saturation_fraction'] == 0.0
    # No cycle grows: the last analysed cycle's error equals the second's (periodic steady state).
    first, last = s['per_cycle'][0], s['per_cycle'][-1]
    assert last['actuator_error_max_deg']['all'] == pytest.approx(
        first['actuator_error_max_deg']['all'], abs=0.01)


def test_fsm_visits_1_2_3_every_cycle_at_the_right_moments(thesis_run):
    sc, log = thesis_run
    c = log.columns
    contact = c['ground_contact'] > 0.5
    heel_strikes = np.flatnonzero(contact[1:] & ~contact[:-1]) + 1
    assert len(heel_strikes) == 20  # cycle 0 starts in stance; one strike at 99.5 % of each
    for cyc in range(20):
        sel = np.flatnonzero(c['cycle_index'] == cyc)
        states = [int(v) for v, _, _ in _runs(c['fsm_state'][sel])]
        # A cycle (0..100 %) is 1 -> 2 -> 3; heel strike at 99.5 % (GRF > 0.3 N/kg) puts the next
        # cycle's stance start at the very end of this one.
        assert states in ([1, 2, 3], [1, 2, 3, 1]), f'cycle {cyc}: {states}'
    runs = _runs(c['fsm_state'])
    for state, start, _ in runs:
        p = c['progress'][start]
        if state == 1 and start > 0:
            assert start in heel_strikes  # state 1 exactly at heel strike
        elif state == 2:
            # released once theta_a,d rises, before toe-off (63.9 % in PROVENANCE.md)
            assert 0.40 <= p < 0.639
            assert c['actuator_velocity_d'][start] > 0.25
        elif state == 3:
            # after full flexion: theta_a,d has just passed its maximum
            cyc = int(c['cycle_index'][start])
            sel = c['cycle_index'] == cyc
            peak = np.argmax(np.where(sel, c['actuator_angle_d'], -np.inf))
            assert abs(start - peak) <= 1
    assert c['brake_engage'][c['fsm_state'] == 1].all()
    assert not c['brake_engage'][c['fsm_state'] != 1].any()


def test_without_unknown_torque_the_actuator_error_decays_eq_6_29(thesis_run):
    """tau_ext,dev = 0: after the brake releases, e_a obeys the homogeneous Eq 6.30, so it decays
    with the critically damped rate w = sqrt(k_d / I_a,d); what remains is the ZOH residue."""
    sc, log = thesis_run
    c = log.columns
    g = resolve_gains(sc.params.controller.swing_flexion, sc.params.actuator.inertia_kg_m2)
    w = math.sqrt(g.stiffness_d_nm_per_rad / g.inertia_d_kg_m2)  # 47.4 rad/s
    err = c['actuator_angle'] - c['actuator_angle_d']
    derr = c['actuator_velocity'] - c['actuator_velocity_d']
    for state, start, end in _runs(c['fsm_state']):
        if state != 2:
            continue
        e0, de0 = err[start], derr[start]
        t = (np.arange(start, end) - start) * log.period_s
        # Critically damped free response bound: |e| <= (|e0| + |de0 + w e0| t) exp(-w t).
        bound = (abs(e0) + abs(de0 + w * e0) * t) * np.exp(-w * t)
        assert np.all(np.abs(err[start:end]) <= bound + math.radians(0.02))
        late = t > 6.0 / w
        assert np.max(np.abs(err[start:end][late])) < math.radians(0.02)


def test_deviation_torque_gives_the_single_mass_oscillator_eq_6_31():
    """Knee held, state-2 gains throughout, a 10 N m rectangular load: e_a follows
    1 / (I_a,d s^2 + d_d s + k_d) driven by -tau_dev (Eq 6.30, 6.31)."""
    sc = load_scenario('thesis_sim', sets=[
        ('params.controller.fsm.trigger', 'off'), ('reference.trajectory', 'hold'),
        ('reference.torque', 'zero'), ('reference.stance_lock_fraction', None),
        ('disturbance.pulses', [{'start_s': 0.2, 'end_s': 0.9, 'torque_nm': 10.0}]),
        ('cycles', None), ('duration_s', 1.5)])
    log = simulate(sc)
    c = log.columns
    g = resolve_gains(sc.params.controller.swing_flexion, sc.params.actuator.inertia_kg_m2)
    sys = signal.lti([1.0], [g.inertia_d_kg_m2, g.damping_d_nm_s_per_rad,
                             g.stiffness_d_nm_per_rad])
    _, expected, _ = signal.lsim(sys, -c['disturbance_torque'], c['t_s'])
    err = c['actuator_angle'] - c['actuator_angle_d']
    peak = 10.0 / g.stiffness_d_nm_per_rad  # static deflection 0.05 rad
    assert np.max(np.abs(err)) == pytest.approx(peak, rel=0.02)
    # A ZOH at 1 kHz lags by T/2 against w = 47 rad/s: about w T / 2 = 2.4 % of the peak.
    assert np.max(np.abs(err - expected)) < 0.03 * peak


def test_robustness_scenario_stays_stable():
    s = summarise(simulate(load_scenario('thesis_robustness')))
    assert s['stable'] and s['cycles'] == 18
    assert s['actuator_error_max_deg']['swing'] < 10.0


def test_same_seed_same_figures_different_seed_different():
    a = summarise(simulate(load_scenario('thesis_robustness', sets=[('cycles', 3)], seed=3)))
    b = summarise(simulate(load_scenario('thesis_robustness', sets=[('cycles', 3)], seed=3)))
    c = summarise(simulate(load_scenario('thesis_robustness', sets=[('cycles', 3)], seed=4)))
    assert a == b
    assert a['actuator_error_max_deg'] != c['actuator_error_max_deg']


def _damping_only(sign: float):
    """u = sign * d_d th_a' with inertia shaping on the pendulum; returns storage per step."""
    p = SystemParams(
        actuator=ActuatorParams(gear_ratio=160, inertia_kg_m2=0.7475,
                                stiffness_nm_per_rad=269.95),
        load=LoadParams(kind='pendulum', inertia_kg_m2=0.4943, mass_moment_kg_m=1.2806,
                        damping_nm_s_per_rad=0.0)).validate()
    plant = Plant(p, 4)
    plant.reset(0.0, 0.0, 0.4, 0.0)
    i_a, i_ad, d_d, k_s = 0.7475, 0.9 * 0.7475, 8.0, 269.95
    storage = []
    for _ in range(3000):
        s = plant.state
        spring = k_s * (s.actuator_angle - s.knee_angle)
        a, b = inertia_shaping(sign * d_d * s.actuator_velocity, i_a, i_ad, spring)
        # Storage of the shaped system (Eq 6.4, 6.7, 6.9): I_a,d replaces I_a.
        storage.append(plant.mechanical_energy(inertia_actuator=i_ad))
        plant.advance(1e-3, a + b, False, 0.0, 0.0)
    return np.asarray(storage)


def test_storage_function_never_increases_with_damping_eq_6_13():
    s = _damping_only(-1.0)
    # dS/dt = th_a' u = -d_d th_a'^2 <= 0.  The 1 ms ZOH holds the spring feedback of Eq 6.3
    # over a period while the spring torque moves; that adds O(T^2) per step (seen: at most
    # 1.3e-7 S0 in a step, 1.9e-7 S0 in all), far below what any energy-injecting law gives.
    assert np.all(np.diff(s) <= 5e-7 * s[0])
    assert np.sum(np.clip(np.diff(s), 0, None)) < 1e-6 * s[0]
    assert s[-1] < 0.5 * s[0]
    # The same test must fail for an active (energy-injecting) law: u = +d_d th_a'.
    assert np.any(np.diff(_damping_only(+1.0)) > 1e-6 * s[0])


def test_knee_side_of_the_orthosis_follows_eq_4_5(thesis_run):
    _, log = thesis_run
    c = log.columns
    np.testing.assert_allclose(c['knee_angle'], c['actuator_angle'] - c['load_torque'] / 296.0,
                               atol=1e-12)
    assert dataclasses.is_dataclass(log.scenario.params)
