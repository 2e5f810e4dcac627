"""The locked-stance energy of the design study (Table 4.9) against the closed-loop simulation of
the model core (``thesis_sim``: the same k_s, i_G, I_a, reference and electrical model)."""
import numpy as np
import pytest

from csea_ros.design.gait_input import shipped_gait
from csea_ros.design.inertia import Drive
from csea_ros.design.locked import brake_energy_j, evaluate_locked, locked_cycle
from csea_ros.model.params import BrakeParams
from csea_ros.model.scenario import load_scenario
from csea_ros.model.simulation import simulate, summarise


@pytest.fixture(scope='module')
def sim():
    sc = load_scenario('thesis_sim', sets=[('cycles', 8)])
    log = simulate(sc)
    return sc, log, summarise(log)


def test_locked_energy_agrees_with_closed_loop(sim):
    """The design study assumes perfect tracking: tau_a = I_a theta_a,d'' + tau_ext,d in swing,
    zero torque and motion in stance, the brake on for exactly 50 %.  The closed loop differs by
    (a) the impedance law's feedback torque and (b) the FSM's own stance time.  Tolerance: with
    r = rms(feedback torque) / rms(feed-forward torque) in swing (measured below, < 0.15), the
    copper losses, quadratic in the torque, change by at most 2 r + r^2 of the motor energy, and
    the brake energy by 6 W x the stance-time difference.  We assert the motor energy within
    that bound and the brake energy within 6 W x |stance difference| + one control period."""
    sc, log, summary = sim
    p = sc.params
    lc = locked_cycle(shipped_gait().model, 1.3, 75.0, p.actuator.stiffness_nm_per_rad, 2000)
    drive = Drive(p.motor, p.drivetrain, electrical=True)
    design = evaluate_locked(lc, p.actuator.stiffness_nm_per_rad, p.actuator.gear_ratio, drive,
                             p.actuator.brake)
    c = log.columns
    swing = (c['fsm_state'] != 1) & (c['cycle_index'] >= 1)
    ff = p.actuator.inertia_kg_m2 * c['actuator_acceleration_d'] + c['torque_ext_d']
    fb = c['torque_command'] - ff
    r = float(np.sqrt(np.mean(fb[swing] ** 2) / np.mean(ff[swing] ** 2)))
    assert r < 0.15
    e = summary['energy_per_cycle_j']
    motor_sim = e['electrical'] - e['brake']  # |P| of the motor while the brake is off
    tol = (2 * r + r * r) * design.objectives['E_gc']
    assert motor_sim == pytest.approx(design.objectives['E_gc'], abs=tol)
    stance_sim = summary['fsm_time_fraction']['1'] * 1.3
    brake_tol = 6.0 * abs(stance_sim - 0.65) + 6.0 * p.controller.period_s
    assert e['brake'] == pytest.approx(design.brake_j, abs=brake_tol)
    total_design = design.with_brake['E_gc']
    assert e['electrical'] == pytest.approx(total_design, abs=tol + brake_tol)


def test_brake_energy_section_5_4():
    lc = locked_cycle(shipped_gait().model, 1.3, 75.0, 296.0, 1000)
    assert brake_energy_j(lc, BrakeParams()) == pytest.approx(3.9, abs=1e-9)  # 6 W x 0.65 s
    lc2 = locked_cycle(shipped_gait().model, 2.6, 75.0, 296.0, 1000)
    assert brake_energy_j(lc2, BrakeParams()) == pytest.approx(7.8, abs=1e-9)  # linear in t_gc
