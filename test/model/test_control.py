"""Impedance control equations (section 6.2), friction (Eq 7.3), filters, limits, FSM."""
import math

import numpy as np
import pytest

from csea_ros.model.control import (
    ImpedanceController,
    LowPass,
    Measurement,
    ReferencePoint,
    critical_damping,
    friction_torque,
    inertia_shaping,
    resolve_gains,
    total_stiffness,
    tracking_input,
)
from csea_ros.model.fsm import BrakeStateMachine, FsmState
from csea_ros.model.params import FrictionParams, FsmParams, load_system_params
from csea_ros.paths import config_dir

THESIS = load_system_params(config_dir() / 'params' / 'thesis_sim.yaml')
BENCH = load_system_params(config_dir() / 'params' / 'test_bench.yaml')


def test_critical_damping_reproduces_eq_6_34():
    i_ad = 0.9 * 0.0991
    assert critical_damping(i_ad, 200.0) == pytest.approx(8.45, abs=0.005)  # state 2
    g2 = resolve_gains(THESIS.controller.swing_flexion, THESIS.actuator.inertia_kg_m2)
    g3 = resolve_gains(THESIS.controller.swing_extension, THESIS.actuator.inertia_kg_m2)
    assert g2.damping_d_nm_s_per_rad == pytest.approx(8.45, abs=0.005)
    assert g3.damping_d_nm_s_per_rad == pytest.approx(16.9, abs=0.01)
    assert g2.inertia_d_kg_m2 == pytest.approx(0.08919)


def test_total_stiffness_eq_6_1():
    assert total_stiffness(296.0, 200.0) == pytest.approx(296 * 200 / 496)
    assert total_stiffness(269.95, 1e9) == pytest.approx(269.95, rel=1e-6)


def test_inertia_shaping_eq_6_3_gives_eq_6_4():
    """With tau_a of Eq 6.3, I_a th'' = tau_a - tau_s equals I_a,d th'' = u - tau_s."""
    i_a, i_ad, u, tau_s = 0.0991, 0.9 * 0.0991, 3.0, 12.0
    a, b = inertia_shaping(u, i_a, i_ad, tau_s)
    acc_plant = (a + b - tau_s) / i_a
    acc_shaped = (u - tau_s) / i_ad
    assert acc_plant == pytest.approx(acc_shaped)


def test_tracking_input_eq_6_19_feeds_forward_the_desired_torque():
    # On the reference (zero errors) u = I_a,d th_a,d'' + tau_ext,d.
    u = tracking_input(0.09, 296.0, 200.0, 8.45, (0.2, 1.0, 3.0), 0.2 - 10.0 / 296.0, 0.2, 1.0)
    assert u == pytest.approx(0.09 * 3.0 + 10.0)
    # An actuator error e and rate error de add -k_d e - d_d de.
    u2 = tracking_input(0.09, 296.0, 200.0, 8.45, (0.2, 1.0, 3.0), 0.2 - 10.0 / 296.0,
                        0.21, 1.1)
    assert u2 - u == pytest.approx(-200.0 * 0.01 - 8.45 * 0.1)


def test_friction_eq_7_3_limits_and_passivity_eq_7_4():
    f = BENCH.actuator.friction
    v = np.linspace(-5, 5, 2001)
    tau = friction_torque(v, f)
    assert friction_torque(1e-9, f) == pytest.approx(0.15 + 1.86, abs=1e-6)  # breakaway
    assert friction_torque(-1e3, f) == pytest.approx(-(0.15 + 37.39))  # Coulomb + viscous
    assert np.all(-tau * v <= 0.0)  # u = -tau_fr is passive (Eq 7.4)
    assert friction_torque(0.0, f) == 0.0


def test_low_pass_is_exact_for_a_step():
    lp = LowPass(100.0, 1e-3)
    lp.reset(0.0)
    out = [lp(1.0) for _ in range(30)]
    expected = 1.0 - np.exp(-100.0 * 1e-3 * np.arange(1, 31))
    np.testing.assert_allclose(out, expected, rtol=1e-12)
    passthrough = LowPass(0.0, 1e-3)
    assert passthrough(5.0) == 5.0 and passthrough(-2.0) == -2.0


def _ref(actuator=(0.1, 0.0, 0.0), knee=0.1, progress=0.6):
    return ReferencePoint((knee, 0.0, 0.0), (0.0, 0.0, 0.0), actuator, progress, 1.3)


def test_stance_state_means_brake_and_zero_torque():
    c = ImpedanceController(THESIS)
    out = c.step(0.0, Measurement(0.3, 0.0, 0.1), _ref(progress=0.0), ground_contact=True)
    assert out.fsm_state == FsmState.STANCE and out.brake_engage and out.torque_nm == 0.0


def test_torque_limit_saturates_symmetrically():
    c = ImpedanceController(THESIS)
    c.step(0.0, Measurement(0.1, 0.0, 0.1), _ref(), ground_contact=False)  # leaves NONE -> 2
    out = c.step(0.001, Measurement(0.1 + 1.0, 0.0, 0.1), _ref(), ground_contact=False)
    assert out.saturated and out.torque_nm == -THESIS.actuator.torque_limit_nm
    out = c.step(0.002, Measurement(0.1 - 1.0, 0.0, 0.1), _ref(), ground_contact=False)
    assert out.saturated and out.torque_nm == THESIS.actuator.torque_limit_nm


def test_parameter_error_factor_scales_every_law_parameter():
    import dataclasses
    p = dataclasses.replace(THESIS, controller=dataclasses.replace(THESIS.controller,
                                                                   parameter_error_factor=1.2))
    c = ImpedanceController(p)
    assert c.inertia == pytest.approx(1.2 * 0.0991)
    assert c.stiffness == pytest.approx(1.2 * 296.0)
    g = c.gains[FsmState.SWING_FLEXION]
    assert g.stiffness_d_nm_per_rad == pytest.approx(240.0)
    assert g.damping_d_nm_s_per_rad == pytest.approx(1.2 * 8.45, abs=0.01)


def test_fsm_cycle_time_triggers_of_section_7_5():
    fsm = BrakeStateMachine(FsmParams(trigger='cycle_time'))
    states = [fsm.update(0.0, p, 3.33, 0.0, False) for p in (0.0, 0.49, 0.5, 0.74, 0.75, 0.99)]
    assert states == [1, 1, 2, 2, 3, 3]


def test_fsm_reference_triggers_of_section_6_3():
    fsm = BrakeStateMachine(FsmParams(trigger='reference', rise_velocity_rad_per_s=0.25,
                                      min_stance_fraction=0.4))
    T = 1.0
    assert fsm.update(0.00, 0.00, T, 0.0, True) == 1  # heel strike
    assert fsm.update(0.20, 0.20, T, 0.5, True) == 1  # a rise too early (stance ripple)
    assert fsm.update(0.45, 0.45, T, 0.1, True) == 1  # late enough but no rise
    assert fsm.update(0.50, 0.50, T, 0.3, True) == 2  # rise of theta_a,d
    assert fsm.update(0.70, 0.70, T, 0.1, False) == 2
    assert fsm.update(0.76, 0.76, T, -0.01, False) == 3  # after full flexion
    assert fsm.update(0.90, 0.90, T, 0.2, False) == 3  # stays until heel strike
    assert fsm.update(1.00, 0.00, T, 0.0, True) == 1
    assert fsm.transitions == 4


def test_friction_compensation_uses_the_chosen_velocity():
    c = ImpedanceController(BENCH)
    ref = ReferencePoint((0.0, 0.5, 0.0), (0.0, 0.0, 0.0), (0.0, 0.5, 0.0), 0.1, 10.0)
    out = c.step(0.0, Measurement(0.0, -0.5, 0.0), ref, False)
    expected = float(friction_torque(0.5, FrictionParams(0.15, 1.86, 37.39, 0.2847, 0.2843)))
    assert out.torque_friction == pytest.approx(expected)
    assert math.copysign(1, out.torque_friction) == 1.0
