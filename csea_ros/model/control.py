"""Impedance control of the CSEA (section 6.2) with friction compensation (Eq 7.3), the filters of
section 6.5, a torque limit and the brake FSM (section 6.3).

The control law, per FSM state with gains (I_a,d, k_d, d_d):

* tracking input  u_ci = I_a,d th_a,d'' + k_s (th_a,d - th_ext,d) - k_d e_a - d_d e_a'  (Eq 6.19)
  where k_s (th_a,d - th_ext,d) = tau_ext,d by Eq 6.24 and e_a = th_a - th_a,d;
* inertia shaping  tau_a = (I_a / I_a,d) u_ci + (1 - I_a / I_a,d) tau_s             (Eq 6.3)
  with the spring torque tau_s = k_s (th_a - th_ext) (measured, optionally low-passed);
* friction compensation tau_fr,m(th') of Eq 7.3 added to tau_a;
* the sum is limited to +-torque_limit_nm.
In state 1 (stance) the brake holds the actuator and u = 0, tau_a = 0 (Eq 6.34).

The controller only knows its *model* of the plant; ``parameter_error_factor`` (section 6.5)
multiplies every parameter of the control law (I_a, k_s, I_a,d, k_d, d_d).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .fsm import BrakeStateMachine, FsmState
from .params import FrictionParams, StateGains, SystemParams

# -- the equations, one implementation each -----------------------------------------------------

def total_stiffness(series_nm_per_rad: float, desired_nm_per_rad: float) -> float:
    """k_t = k_s k_d / (k_s + k_d): series connection of spring and virtual stiffness (Eq 6.1)."""
    return series_nm_per_rad * desired_nm_per_rad / (series_nm_per_rad + desired_nm_per_rad)


def critical_damping(inertia_kg_m2: float, stiffness_nm_per_rad: float) -> float:
    """d_d,cr = 2 sqrt(I_a,d k_d) (Eq 6.32)."""
    return 2.0 * math.sqrt(inertia_kg_m2 * stiffness_nm_per_rad)


def friction_torque(velocity_rad_per_s: np.ndarray | float, fr: FrictionParams) -> np.ndarray:
    """tau_fr,m = [a0 + a1 exp(-b1 |v|) + a2 (1 - exp(-b2 |v|))] sgn(v) (Eq 7.3)."""
    v = np.asarray(velocity_rad_per_s, dtype=float)
    av = np.abs(v)
    mag = (fr.coulomb_nm + fr.breakaway_nm * np.exp(-fr.breakaway_decay_s_per_rad * av)
           + fr.viscous_nm * (1.0 - np.exp(-fr.viscous_rate_s_per_rad * av)))
    return mag * np.sign(v)


def friction_magnitude(speed_rad_per_s: float, fr: FrictionParams) -> float:
    """|tau_fr,m| of Eq 7.3 at speed |v| (scalar fast path for the plant's inner loop)."""
    return (fr.coulomb_nm + fr.breakaway_nm * math.exp(-fr.breakaway_decay_s_per_rad
                                                       * speed_rad_per_s)
            + fr.viscous_nm * (1.0 - math.exp(-fr.viscous_rate_s_per_rad * speed_rad_per_s)))


def tracking_input(inertia_d: float, stiffness_s: float, stiffness_d: float, damping_d: float,
                   actuator_d: tuple[float, float, float], knee_d_angle: float,
                   actuator_angle: float, actuator_velocity: float) -> float:
    """u_ci of Eq 6.19."""
    e = actuator_angle - actuator_d[0]
    de = actuator_velocity - actuator_d[1]
    return (inertia_d * actuator_d[2] + stiffness_s * (actuator_d[0] - knee_d_angle)
            - stiffness_d * e - damping_d * de)


def inertia_shaping(u_ci: float, inertia: float, inertia_d: float,
                    spring_torque: float) -> tuple[float, float]:
    """tau_a of Eq 6.3, returned as (input part, spring-feedback part)."""
    ratio = inertia / inertia_d
    return ratio * u_ci, (1.0 - ratio) * spring_torque


def storage_function(inertia: float, stiffness_s: float, stiffness_d: float,
                     actuator_velocity_error: float, actuator_error: float,
                     knee_error: float) -> float:
    """S~_a = 1/2 I_a e_a'^2 + 1/2 k_s (e_a - e_ext)^2 + 1/2 k_d e_a^2 (Eq 6.16)."""
    return 0.5 * (inertia * actuator_velocity_error ** 2
                  + stiffness_s * (actuator_error - knee_error) ** 2
                  + stiffness_d * actuator_error ** 2)


@dataclass(frozen=True)
class ResolvedGains:
    """Gains of one state in absolute units (after Eq 6.32 and the error factor)."""

    inertia_d_kg_m2: float
    stiffness_d_nm_per_rad: float
    damping_d_nm_s_per_rad: float

    @property
    def damping_ratio(self) -> float:
        return self.damping_d_nm_s_per_rad / critical_damping(self.inertia_d_kg_m2,
                                                              self.stiffness_d_nm_per_rad)


def resolve_gains(gains: StateGains, actuator_inertia: float, factor: float = 1.0) -> ResolvedGains:
    """Absolute I_a,d, k_d, d_d of a state; a damping ratio refers to Eq 6.32."""
    inertia_d = gains.inertia_ratio * actuator_inertia * factor
    k_d = gains.stiffness_nm_per_rad * factor
    if gains.damping_nm_s_per_rad is not None:
        d_d = gains.damping_nm_s_per_rad * factor
    else:
        # The ratio refers to the nominal gains; the error factor then scales d_d like the rest.
        nominal = critical_damping(gains.inertia_ratio * actuator_inertia,
                                   gains.stiffness_nm_per_rad)
        d_d = gains.damping_ratio * nominal * factor
    return ResolvedGains(inertia_d, k_d, d_d)


class LowPass:
    """First-order low-pass, exact for a piecewise-constant input: y += (1 - e^{-w T})(x - y).

    A cutoff of 0 disables the filter (output = input).
    """

    __slots__ = ('alpha', 'y', 'initialised')

    def __init__(self, cutoff_rad_per_s: float, period_s: float) -> None:
        self.alpha = 1.0 if cutoff_rad_per_s <= 0 else 1.0 - math.exp(-cutoff_rad_per_s * period_s)
        self.y = 0.0
        self.initialised = False

    def reset(self, value: float) -> None:
        self.y = value
        self.initialised = True

    def __call__(self, x: float) -> float:
        if not self.initialised:
            self.reset(x)
            return x
        self.y += self.alpha * (x - self.y)
        return self.y


# -- the controller -----------------------------------------------------------------------------

@dataclass
class Measurement:
    """What the controller sees in one period (SI, at the gear output / knee)."""

    actuator_angle: float
    actuator_velocity: float  # raw (differentiated encoder or drive velocity)
    knee_angle: float


@dataclass
class ReferencePoint:
    """The reference at one instant (scalars)."""

    knee: tuple[float, float, float]
    torque: tuple[float, float, float]
    actuator: tuple[float, float, float]
    progress: float
    cycle_period_s: float


@dataclass
class ControlOutput:
    torque_nm: float
    brake_engage: bool
    fsm_state: FsmState
    control_input: float  # u_ci
    torque_impedance: float  # (I_a/I_a,d) u_ci
    torque_inertia_shaping: float  # (1 - I_a/I_a,d) tau_s
    torque_friction: float
    spring_torque_estimate: float
    actuator_velocity_filtered: float
    actuator_error: float
    actuator_velocity_error: float
    knee_error: float
    storage_function: float
    saturated: bool


class ImpedanceController:
    """One control period: FSM + Eq 6.19 + Eq 6.3 + Eq 7.3 + limit (no I/O, no clock)."""

    def __init__(self, params: SystemParams) -> None:
        c = params.controller
        f = c.parameter_error_factor
        self.params = params
        self.inertia = params.actuator.inertia_kg_m2 * f
        self.stiffness = params.actuator.stiffness_nm_per_rad * f
        self.torque_limit = params.actuator.torque_limit_nm
        self.friction = params.actuator.friction if c.friction_compensation else None
        self.friction_uses_desired = c.friction_compensation_velocity == 'desired'
        # Gains are looked up by FSM state; state 1 has none (u = 0).
        self.gains = {
            FsmState.SWING_FLEXION: resolve_gains(c.swing_flexion,
                                                  params.actuator.inertia_kg_m2, f),
            FsmState.SWING_EXTENSION: resolve_gains(c.swing_extension,
                                                    params.actuator.inertia_kg_m2, f),
        }
        self.fsm = BrakeStateMachine(c.fsm)
        self.velocity_filter = LowPass(c.velocity_filter_cutoff_rad_per_s, c.period_s)
        self.spring_filter = LowPass(c.spring_torque_filter_cutoff_rad_per_s, c.period_s)

    def reset(self) -> None:
        self.fsm.reset()
        self.velocity_filter.initialised = False
        self.spring_filter.initialised = False

    def step(self, t_s: float, meas: Measurement, ref: ReferencePoint,
             ground_contact: bool) -> ControlOutput:
        state = self.fsm.update(t_s, ref.progress, ref.cycle_period_s, ref.actuator[1],
                                ground_contact)
        velocity = self.velocity_filter(meas.actuator_velocity)
        spring = self.spring_filter(self.stiffness * (meas.actuator_angle - meas.knee_angle))
        e_a = meas.actuator_angle - ref.actuator[0]
        de_a = velocity - ref.actuator[1]
        e_k = meas.knee_angle - ref.knee[0]
        if state == FsmState.STANCE:
            return ControlOutput(0.0, True, state, 0.0, 0.0, 0.0, 0.0, spring, velocity, e_a,
                                 de_a, e_k, 0.0, False)
        g = self.gains[state]
        u = tracking_input(g.inertia_d_kg_m2, self.stiffness, g.stiffness_d_nm_per_rad,
                           g.damping_d_nm_s_per_rad, ref.actuator, ref.knee[0],
                           meas.actuator_angle, velocity)
        t_imp, t_shape = inertia_shaping(u, self.inertia, g.inertia_d_kg_m2, spring)
        t_fr = 0.0
        if self.friction is not None:
            v = ref.actuator[1] if self.friction_uses_desired else velocity
            t_fr = friction_magnitude(abs(v), self.friction) * (1.0 if v > 0 else
                                                                -1.0 if v < 0 else 0.0)
        total = t_imp + t_shape + t_fr
        saturated = abs(total) > self.torque_limit
        if saturated:
            total = math.copysign(self.torque_limit, total)
        storage = storage_function(self.inertia, self.stiffness, g.stiffness_d_nm_per_rad,
                                   de_a, e_a, e_k)
        return ControlOutput(total, False, state, u, t_imp, t_shape, t_fr, spring, velocity, e_a,
                             de_a, e_k, storage, saturated)
