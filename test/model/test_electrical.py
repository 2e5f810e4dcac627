"""Electrical model (Eq 4.13-4.19) by hand."""
import dataclasses
import math

import numpy as np
import pytest

from csea_ros.model.electrical import energy, power_series
from csea_ros.model.params import load_system_params
from csea_ros.paths import config_dir

P = load_system_params(config_dir() / 'params' / 'thesis_sim.yaml')


def test_current_voltage_and_power_by_hand():
    tau_a, vel_a = 7.4, 2.0  # N m and rad/s at the output
    s = power_series(P, np.array([tau_a]), np.array([vel_a]), np.array([False]))
    tau_m, vel_m = tau_a / 74, vel_a * 74
    nu = 0.0369 * 0.234 / 639.84
    current = (tau_m + nu * vel_m) / 0.0369  # Eq 4.14
    voltage = 0.608 * current + vel_m / 27.12  # Eq 4.15
    p_el = voltage * current  # Eq 4.13
    assert s.current_a[0] == pytest.approx(current)
    assert s.voltage_v[0] == pytest.approx(voltage)
    # Driving: motor efficiency p_mech / p_el < 0.85 here, so P_el stands; then the chain.
    assert tau_a * vel_a / p_el < 0.85
    assert s.motor_w[0] == pytest.approx(p_el / (0.7 * 0.92 * 0.8))  # Eq 4.18, 4.19


def test_motor_efficiency_cap_eq_4_17():
    """With EC45 data the bare model stays just below 85 %; a lower cap must bind instead."""
    s = power_series(P, np.array([2.0]), np.array([8.0]), np.array([False]))
    p_mech = 16.0
    raw = s.voltage_v[0] * s.current_a[0]
    assert 0.5 < p_mech / raw < 0.85
    capped = dataclasses.replace(P, motor=dataclasses.replace(P.motor, max_efficiency=0.5))
    c = power_series(capped, np.array([2.0, -2.0]), np.array([8.0, 8.0]), np.array([False] * 2))
    assert c.motor_w[0] == pytest.approx(p_mech / 0.5 / (0.7 * 0.92 * 0.8))
    # Recuperating, at most half of the mechanical power comes back, times the chain.
    assert c.motor_w[1] >= -0.5 * p_mech * 0.7 * 0.92 * 0.8 - 1e-12


def test_recuperation_returns_less_than_the_mechanical_power():
    s = power_series(P, np.array([-2.0]), np.array([8.0]), np.array([False]))
    assert s.mechanical_w[0] < 0 and s.motor_w[0] < 0
    assert abs(s.motor_w[0]) <= 0.85 * 16.0 * 0.7 * 0.92 * 0.8 + 1e-12


def test_brake_power_and_energy_integrals():
    s = power_series(P, np.zeros(4), np.zeros(4), np.array([True, True, False, False]))
    np.testing.assert_allclose(s.brake_w, [6.0, 6.0, 0.0, 0.0])
    assert energy(s.total_w, 0.5, recuperation=True) == pytest.approx(6.0)
    assert energy(np.array([2.0, -1.0]), 1.0, recuperation=False) == 3.0
    assert energy(np.array([2.0, -1.0]), 1.0, recuperation=True) == 1.0
    assert math.isfinite(s.total_w.sum())
