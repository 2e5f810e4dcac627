"""Plant: two-mass dynamics (Eq 4.10), natural frequencies (section 4.3), brake stick/slip
(Eq 5.1), friction, sensors (section 6.5)."""
import dataclasses
import math

import numpy as np
import pytest

from csea_ros.model.params import (
    ActuatorParams,
    BrakeParams,
    LoadParams,
    SensorParams,
    SystemParams,
    load_system_params,
)
from csea_ros.model.plant import Plant, Sensors
from csea_ros.paths import config_dir


def _linear_frequencies_hz(i_a, i_p, k_s, mgl):
    """Undamped roots of the denominator of Eq 4.11 (Table 4.5) and the numerator's root."""
    a4, a2, a0 = i_a * i_p, i_a * k_s + i_p * k_s + i_a * mgl, k_s * mgl
    roots = np.roots([a4, a2, a0])  # in s^2 -> -w^2
    w = np.sort(np.sqrt(-roots.real))
    anti = math.sqrt((mgl + k_s) / i_p)
    return w / (2 * math.pi), anti / (2 * math.pi)


@pytest.mark.parametrize('gear, second_hz', [(26, 25.0), (31, 21.1), (36, 18.3)])
def test_natural_frequencies_of_section_4_3(gear, second_hz):
    # Pendulum of section 4.3: I_p = 0.536, m_p = 4.18 kg, l_p = 0.295 m; EC45 flat rotor.
    (f1, f2), anti = _linear_frequencies_hz(1.81e-5 * gear ** 2, 0.536, 296.0, 4.18 * 0.295 * 9.81)
    assert f1 == pytest.approx(0.744, abs=0.01)
    assert anti == pytest.approx(3.82, abs=0.01)
    assert f2 == pytest.approx(second_hz, rel=0.01)


def _free_pendulum(substeps=4):
    p = SystemParams(
        actuator=ActuatorParams(gear_ratio=31, inertia_kg_m2=1.81e-5 * 31 ** 2,
                                stiffness_nm_per_rad=296.0),
        load=LoadParams(kind='pendulum', inertia_kg_m2=0.536, mass_moment_kg_m=4.18 * 0.295,
                        damping_nm_s_per_rad=0.0)).validate()
    return p, Plant(p, substeps)


def test_simulated_free_oscillation_matches_the_linearised_model():
    """Small release from rest: the slow mode's period matches the first eigenfrequency."""
    p, plant = _free_pendulum()
    theta0 = math.radians(1.0)
    plant.reset(theta0, 0.0, theta0, 0.0)
    t, x = [], []
    for k in range(8000):
        plant.advance(1e-3, 0.0, False, 0.0, 0.0)
        t.append((k + 1) * 1e-3)
        x.append(plant.state.knee_angle)
    x = np.asarray(x)
    crossings = np.flatnonzero((x[:-1] > 0) & (x[1:] <= 0))
    period = np.mean(np.diff(np.asarray(t)[crossings]))
    (f1, _), _ = _linear_frequencies_hz(p.actuator.inertia_kg_m2, 0.536, 296.0,
                                        4.18 * 0.295 * 9.81)
    # sin(1 deg) differs from 1 deg by 5e-5 relative: the period agrees to 1e-3.
    assert 1.0 / period == pytest.approx(f1, rel=1e-3)


def test_rk4_conserves_energy_without_losses():
    _, plant = _free_pendulum()
    plant.reset(0.3, 0.0, 0.1, 0.0)
    e0 = plant.mechanical_energy()
    for _ in range(2000):
        plant.advance(1e-3, 0.0, False, 0.0, 0.0)
    # RK4 energy drift ~ (w h)^4 per unit time with w h = 0.157 * 0.25 ms steps: << 1e-6.
    assert plant.mechanical_energy() == pytest.approx(e0, rel=1e-6)


def _gait_plant(brake_nm=0.75, friction=None):
    a = ActuatorParams(gear_ratio=74, inertia_kg_m2=0.0991, stiffness_nm_per_rad=296.0,
                       brake=BrakeParams(torque_motor_side_nm=brake_nm,
                                         engage_time_constant_s=0.0))
    if friction is not None:
        a = dataclasses.replace(a, friction=friction)
    p = SystemParams(actuator=a, load=LoadParams(kind='gait')).validate()
    return p, Plant(p, 4)


def test_locked_brake_holds_below_its_capacity_and_slips_above():
    p, plant = _gait_plant()
    capacity = p.actuator.brake_torque_output_nm  # 55.5 N m
    plant.reset(0.1, 0.0, 0.0, 0.0, load_torque=0.0, locked=True, brake_activation=1.0)
    for _ in range(100):
        plant.advance(1e-3, 0.0, True, 0.95 * capacity, 0.95 * capacity)
    assert plant.state.locked and plant.state.actuator_angle == 0.1
    # The knee still moves through the spring (Eq 4.5): th_ext = th_a - tau_ext / k_s.
    assert plant.state.knee_angle == pytest.approx(0.1 - 0.95 * capacity / 296.0)
    plant.advance(1e-3, 0.0, True, 1.1 * capacity, 1.1 * capacity)
    assert not plant.state.locked
    # Slipping: I_a th'' = -(load - capacity): the kinetic brake torque is the capacity.
    v_expected = -(1.1 * capacity - capacity) / 0.0991 * 1e-3
    assert plant.state.actuator_velocity == pytest.approx(v_expected, rel=1e-6)


def test_engaging_brake_stops_a_moving_actuator_with_coulomb_deceleration():
    p, plant = _gait_plant(brake_nm=0.1)  # 7.4 N m at the output
    plant.reset(0.0, 1.0, 0.0, 0.0)
    c = p.actuator.brake_torque_output_nm
    stop_time = 0.0991 * 1.0 / c  # v0 / (C / I_a) = 13.4 ms
    steps = 0
    while not plant.state.locked and steps < 1000:
        plant.advance(1e-3, 0.0, True, 0.0, 0.0)
        steps += 1
    assert steps * 1e-3 == pytest.approx(stop_time, abs=1.01e-3)
    assert plant.state.actuator_angle == pytest.approx(0.5 * 1.0 * stop_time, rel=0.01)
    angle = plant.state.actuator_angle
    for _ in range(50):
        plant.advance(1e-3, 3.0, True, 0.0, 0.0)  # 3 N m < 7.4 N m: stays locked
    assert plant.state.locked and plant.state.actuator_angle == angle


def test_brake_activation_is_first_order_eq_5_1():
    a = ActuatorParams(brake=BrakeParams(engage_time_constant_s=0.005))
    plant = Plant(SystemParams(actuator=a).validate(), 4)
    plant.reset(0.0, 0.0, 0.0, 0.0)
    plant.advance(5e-3, 0.0, True, 0.0, 0.0)
    assert plant.state.brake_activation == pytest.approx(1 - math.exp(-1), rel=1e-9)
    plant.advance(1e-3, 0.0, False, 0.0, 0.0)
    assert plant.state.brake_activation == 0.0  # released instantly (Eq 5.1)


def test_static_friction_holds_the_actuator_eq_7_3():
    bench = load_system_params(config_dir() / 'params' / 'test_bench.yaml')
    p, plant = _gait_plant(brake_nm=0.0, friction=bench.actuator.friction)
    plant.reset(0.0, 0.0, 0.0, 0.0, locked=True)
    plant.advance(1e-3, 1.9, False, 0.0, 0.0)  # below alpha_0 + alpha_1 = 2.01 N m
    assert plant.state.locked and plant.state.actuator_velocity == 0.0
    plant.advance(1e-3, 2.2, False, 0.0, 0.0)
    assert not plant.state.locked and plant.state.actuator_velocity > 0.0


def test_sensors_quantise_and_hold_the_imu_sample():
    p = dataclasses.replace(
        SystemParams(), sensors=SensorParams(encoder_counts_per_output_rev=4000 * 30,
                                             imu_rate_hz=50.0)).validate()
    plant = Plant(p, 1)
    sensors = Sensors(p, np.random.default_rng(0), 1e-3)
    step = 2 * math.pi / 120000
    plant.reset(0.123456, 0.0, 0.2, 0.0)
    a, _, knee = sensors.measure(plant.state)
    assert abs(a - 0.123456) <= step / 2 and a / step == pytest.approx(round(a / step))
    assert knee == pytest.approx(plant.state.knee_angle) and sensors.imu_fresh
    first = knee
    for k in range(19):  # 20 ms between IMU frames at 50 Hz
        plant.state.t_s = (k + 1) * 1e-3
        plant.state.knee_angle += 0.01
        _, _, knee = sensors.measure(plant.state)
        assert knee == first and not sensors.imu_fresh
    plant.state.t_s = 0.020
    _, _, knee = sensors.measure(plant.state)
    assert knee == pytest.approx(plant.state.knee_angle) and sensors.imu_fresh


def test_plant_rejects_non_finite_input():
    _, plant = _gait_plant()
    plant.reset(0.0, 0.0, 0.0, 0.0)
    with pytest.raises(ValueError):
        plant.advance(1e-3, float('nan'), False, 0.0, 0.0)


def test_gait_knee_meets_its_end_stop_and_the_spring_takes_the_difference():
    """Massless leg at the flexion stop: th_ext = (k_s th_a + k_stop lim - tau) / (k_s + k_stop)
    and the actuator feels k_s (th_a - th_ext), not the gait torque; inside the range Eq 4.5."""
    p, plant = _gait_plant()
    ld = p.load
    k_s, k_stop, lim = 296.0, ld.stop_stiffness_nm_per_rad, ld.knee_max_rad
    plant.reset(1.0, 0.0, 0.0, 0.0, load_torque=10.0)
    assert plant.state.knee_angle == pytest.approx(1.0 - 10.0 / k_s)  # inside: Eq 4.5
    plant.reset(lim + 0.5, 0.0, 0.0, 0.0, load_torque=10.0)
    knee = (k_s * (lim + 0.5) + k_stop * lim - 10.0) / (k_s + k_stop)
    assert plant.state.knee_angle == pytest.approx(knee)
    assert lim < plant.state.knee_angle < lim + 0.03  # the stop holds the knee
    assert plant.gait_spring_torque(lim + 0.5, 10.0) == pytest.approx(k_s * (lim + 0.5 - knee))


def test_an_actuator_thrown_by_the_gait_torque_leaves_the_knee_inside_its_stops():
    """Zero motor torque against 40 N m of imposed torque for 1 s (what a dead controller gave
    before the passive fallback): the actuator runs into the stop and bounces (the massless leg
    has no damping of its own), but the knee never passes its stop by more than
    k_s / (k_s + k_stop) of the actuator's overrun."""
    p, plant = _gait_plant()
    lim, k_s, k_stop = p.load.knee_max_rad, 296.0, p.load.stop_stiffness_nm_per_rad
    plant.reset(0.3, 0.0, 0.0, 0.0, load_torque=-40.0)
    worst_overrun, worst_knee = 0.0, -math.inf
    for _ in range(1000):
        plant.advance(1e-3, 0.0, False, -40.0, -40.0)
        s = plant.state
        worst_overrun = max(worst_overrun, s.actuator_angle - lim)
        worst_knee = max(worst_knee, s.knee_angle)
    assert worst_overrun > 0.1  # thrown past the knee's range
    assert worst_knee < lim + (worst_overrun + 40.0 / k_s) * k_s / (k_s + k_stop) + 1e-9
    assert worst_knee < lim + math.radians(5.0)  # against 225 deg without stops


def test_pendulum_stop_is_a_damped_spring_that_never_pulls():
    p = load_system_params(config_dir() / 'params' / 'test_bench.yaml')
    plant = Plant(p, 4)
    lim = p.load.knee_max_rad
    assert plant.stop_torque(lim - 0.1, 5.0) == 0.0
    assert plant.stop_torque(lim + 0.01, 0.0) == pytest.approx(-5000.0 * 0.01)
    assert plant.stop_torque(lim + 0.01, -10.0) == 0.0  # leaving fast: no pull back into it
    assert plant.stop_torque(-lim - 0.01, 0.0) == pytest.approx(5000.0 * 0.01)
    # a pendulum released above the stop comes back inside it and stays bounded
    plant.reset(0.0, 0.0, lim + 0.05, 0.0)
    peak = 0.0
    for _ in range(2000):
        plant.advance(1e-3, 0.0, False, 0.0, 0.0)
        peak = max(peak, plant.state.knee_angle)
    assert peak <= lim + 0.05 + 1e-9 and plant.state.knee_angle < lim


def test_an_engaged_brake_that_can_hold_stops_a_creeping_actuator() -> None:
    """Gait load 20.5 N m (the standing posture of a 75 kg subject), brake engaged (capacity
    55.5 N m at the output), the actuator still moving at -0.08 rad/s: the kinetic resistance
    stops it within a fraction of a millisecond (|a| = (55.5 - 20.5) / I_a = 350 rad/s^2), and
    then it stays locked.  RK4 alone, whose later stages see the resistance reversed, let it
    creep on at about 0.05 rad/s for seconds."""
    from csea_ros.model.params import load_system_params
    from csea_ros.paths import config_dir
    params = load_system_params(config_dir() / 'params' / 'thesis_sim.yaml')
    p = Plant(params, 4)
    p.reset(0.14, -0.08, 0.07, 0.0, load_torque=20.49, brake_activation=1.0)
    for _ in range(1000):
        p.advance(0.001, 0.0, True, 20.49, 20.49)
    assert p.state.locked
    assert p.state.actuator_velocity == 0.0
    assert abs(p.state.actuator_angle - 0.14) < 0.08 ** 2 / (2 * 300.0) + 1e-9
