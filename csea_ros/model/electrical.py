"""Electrical and energy model of the drive train (Eq 4.13-4.19, Tables 4.6 and 4.7).

Per sample, from the actuator torque tau_a and velocity th_a' at the gear output:

* motor side: tau_m = tau_a / i_G, th_m' = th_a' i_G;
* current I = (tau_m + nu_m th_m') / k_m (Eq 4.14) with nu_m = k_tau I_nl / th_nl' (Eq 4.16);
* voltage U = R I + th_m' / k_b (Eq 4.15; the speed constant k_b is in rad/s/V, so the back-EMF
  is th_m' / k_b);
* motor electrical power P_el = U I (Eq 4.13), with the motor efficiency of Eq 4.17 capped at
  ``max_efficiency`` (0.85, datasheet): driving, P_el >= P_mech / 0.85; recuperating,
  P_el >= 0.85 P_mech (at most 85 % of the mechanical power comes back);
* drive-train efficiencies (gear, controller, battery) with Eq 4.18: drawn power is divided by
  their product, recuperated power multiplied by it (Eq 4.19);
* the brake draws its rated power (6 W) from the supply while engaged (section 6.4 counts it).

Energies: ``electrical`` = integral of |P| (no recuperation: the thesis's E_gc, Table 4.2 and the
Table 4.4 figures imply the absolute value), ``electrical_with_recuperation`` = integral of P.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .params import DrivetrainParams, MotorParams, SystemParams


@dataclass(frozen=True)
class PowerSeries:
    current_a: np.ndarray
    voltage_v: np.ndarray
    mechanical_w: np.ndarray  # tau_a th_a'
    motor_w: np.ndarray  # drawn from the supply by motor + drive train (signed)
    brake_w: np.ndarray
    total_w: np.ndarray  # motor_w + brake_w


def supply_power(motor: MotorParams, drivetrain: DrivetrainParams,
                 gear_ratio: float | np.ndarray, torque_nm: np.ndarray,
                 velocity_rad_per_s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(current A, voltage V, power drawn from the supply W, signed) of Eq 4.13-4.19.

    Every argument broadcasts, so a design study can evaluate a whole grid of gear ratios at once
    (``gear_ratio`` of shape (G, 1) against torques of shape (G, N)); :func:`power_series` is this
    function for one parameter set.
    """
    i_g = np.asarray(gear_ratio, dtype=float)
    tau = np.asarray(torque_nm, dtype=float)
    vel = np.asarray(velocity_rad_per_s, dtype=float)
    tau_m = tau / i_g
    vel_m = vel * i_g
    current = (tau_m + motor.viscous_damping_nm_s_per_rad * vel_m) / motor.torque_constant_nm_per_a
    voltage = motor.terminal_resistance_ohm * current + vel_m / motor.speed_constant_rad_per_s_per_v
    p_el = voltage * current
    p_mech = tau * vel
    eta = motor.max_efficiency
    p_el = np.where(p_mech > 0, np.maximum(p_el, p_mech / eta), p_el)
    p_el = np.where(p_mech < 0, np.maximum(p_el, eta * p_mech), p_el)
    chain = drivetrain.product
    p_supply = np.where(p_el > 0, p_el / chain, p_el * chain)
    return current, voltage, p_supply


def power_series(params: SystemParams, torque_nm: np.ndarray, velocity_rad_per_s: np.ndarray,
                 brake_engaged: np.ndarray) -> PowerSeries:
    tau = np.asarray(torque_nm, dtype=float)
    vel = np.asarray(velocity_rad_per_s, dtype=float)
    current, voltage, p_supply = supply_power(params.motor, params.drivetrain,
                                              params.actuator.gear_ratio, tau, vel)
    brake = np.where(np.asarray(brake_engaged, dtype=bool), params.actuator.brake.power_w, 0.0)
    return PowerSeries(current, voltage, tau * vel, p_supply, brake, p_supply + brake)


def energy(power_w: np.ndarray, dt_s: float | np.ndarray, recuperation: bool) -> float:
    """Integral of P (recuperation) or |P| (none) for samples held over dt (zero-order hold)."""
    p = np.asarray(power_w, dtype=float)
    integrand = p if recuperation else np.abs(p)
    return float(np.sum(integrand * dt_s))
