"""Parameter sets of the CSEA knee, as frozen dataclasses validated once at load time.

Every number has its source in the thesis (cited in ``docs/thesis.md``); the YAML files in
``config/params/`` repeat the sources next to the values.  Loading is strict: an unknown key, a
missing key without default, a non-finite value or a value outside its physical range raises
:class:`ParameterError` naming the dotted key, so a typo never silently falls back to a default.
"""
from __future__ import annotations

import dataclasses
import math
import types
import typing
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal, TypeVar

import yaml

if TYPE_CHECKING:
    from _typeshed import DataclassInstance


class ParameterError(ValueError):
    """An invalid parameter value or file; the message names the offending key."""


# ---------------------------------------------------------------------------------------------
# Validation helpers: one rule per physical kind, reused by every dataclass below.

def _finite(key: str, value: float) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ParameterError(f'{key}: expected a finite number, got {value!r}')


def _positive(key: str, value: float) -> None:
    _finite(key, value)
    if value <= 0.0:
        raise ParameterError(f'{key}: must be > 0, got {value!r}')


def _non_negative(key: str, value: float) -> None:
    _finite(key, value)
    if value < 0.0:
        raise ParameterError(f'{key}: must be >= 0, got {value!r}')


def _fraction(key: str, value: float, *, closed_top: bool = True) -> None:
    _finite(key, value)
    if value < 0.0 or value > 1.0 or (not closed_top and value == 1.0):
        raise ParameterError(f'{key}: must lie in [0, 1{"]" if closed_top else ")"}, got {value!r}')


def _efficiency(key: str, value: float) -> None:
    _finite(key, value)
    if not 0.0 < value <= 1.0:
        raise ParameterError(f'{key}: an efficiency must lie in (0, 1], got {value!r}')


# ---------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class MotorParams:
    """EC45 flat 70 W electrical model (Table 4.6, Eq 4.13-4.17)."""

    torque_constant_nm_per_a: float = 0.0369
    terminal_resistance_ohm: float = 0.608
    speed_constant_rad_per_s_per_v: float = 27.12
    no_load_current_a: float = 0.234
    no_load_speed_rad_per_s: float = 639.84
    rotor_inertia_kg_m2: float = 1.81e-5
    max_efficiency: float = 0.85

    def validate(self, prefix: str = 'motor') -> None:
        for name in ('torque_constant_nm_per_a', 'terminal_resistance_ohm',
                     'speed_constant_rad_per_s_per_v', 'no_load_speed_rad_per_s',
                     'rotor_inertia_kg_m2'):
            _positive(f'{prefix}.{name}', getattr(self, name))
        _non_negative(f'{prefix}.no_load_current_a', self.no_load_current_a)
        _efficiency(f'{prefix}.max_efficiency', self.max_efficiency)

    @property
    def viscous_damping_nm_s_per_rad(self) -> float:
        """nu_m = k_tau I_nl / theta_dot_nl (Eq 4.16), at the motor shaft."""
        return self.torque_constant_nm_per_a * self.no_load_current_a / self.no_load_speed_rad_per_s


@dataclass(frozen=True)
class DrivetrainParams:
    """Constant component efficiencies of Table 4.7 (applied with Eq 4.18, 4.19)."""

    gear_efficiency: float = 0.7
    controller_efficiency: float = 0.92
    battery_efficiency: float = 0.8

    def validate(self, prefix: str = 'drivetrain') -> None:
        for name in ('gear_efficiency', 'controller_efficiency', 'battery_efficiency'):
            _efficiency(f'{prefix}.{name}', getattr(self, name))

    @property
    def product(self) -> float:
        return self.gear_efficiency * self.controller_efficiency * self.battery_efficiency


@dataclass(frozen=True)
class FrictionParams:
    """Actuator friction model of Eq 7.3 (coefficients of Table 7.2 on the test bench).

    All coefficients must be non-negative: that keeps the compensation passive (Eq 7.4).
    """

    coulomb_nm: float = 0.0  # alpha_0
    breakaway_nm: float = 0.0  # alpha_1 (static = alpha_0 + alpha_1 at zero velocity)
    viscous_nm: float = 0.0  # alpha_2 (saturating viscous part)
    breakaway_decay_s_per_rad: float = 0.0  # beta_1
    viscous_rate_s_per_rad: float = 0.0  # beta_2

    def validate(self, prefix: str = 'friction') -> None:
        for f in dataclasses.fields(self):
            _non_negative(f'{prefix}.{f.name}', getattr(self, f.name))

    @property
    def static_nm(self) -> float:
        """Breakaway torque at zero velocity: alpha_0 + alpha_1 (Eq 7.3 at theta_dot -> 0)."""
        return self.coulomb_nm + self.breakaway_nm

    @property
    def is_zero(self) -> bool:
        return self.static_nm == 0.0 and self.viscous_nm == 0.0

    def scaled(self, factor: float) -> FrictionParams:
        return dataclasses.replace(self, coulomb_nm=self.coulomb_nm * factor,
                                   breakaway_nm=self.breakaway_nm * factor,
                                   viscous_nm=self.viscous_nm * factor)


@dataclass(frozen=True)
class BrakeParams:
    """Electromagnetic brake KEB Combinorm 02.02.120 (section 5.4, Eq 5.1).

    The specimen's brake is energised = locked: it RELEASES on power loss (see
    ``docs/hardware.md``).  The datasheet's rise time is not public, so the
    first-order time constant t_12 of Eq 5.1 is a parameter (5 ms assumed).
    """

    torque_motor_side_nm: float = 0.75
    power_w: float = 6.0
    engage_time_constant_s: float = 0.005  # t_12 of Eq 5.1 (assumed; datasheet value not public)
    release_time_constant_s: float = 0.0  # Eq 5.1 releases instantly; > 0 models decay

    def validate(self, prefix: str = 'brake') -> None:
        _non_negative(f'{prefix}.torque_motor_side_nm', self.torque_motor_side_nm)
        _non_negative(f'{prefix}.power_w', self.power_w)
        _non_negative(f'{prefix}.engage_time_constant_s', self.engage_time_constant_s)
        _non_negative(f'{prefix}.release_time_constant_s', self.release_time_constant_s)


@dataclass(frozen=True)
class ActuatorParams:
    """Motor + harmonic drive + brake reflected to the gear output, and the series spring."""

    gear_ratio: float = 74.0
    inertia_kg_m2: float = 0.0991  # I_a = I_EC i_G^2 (Table 6.2) or Table 7.1
    stiffness_nm_per_rad: float = 296.0  # k_s
    torque_limit_nm: float = 60.0
    friction: FrictionParams = field(default_factory=FrictionParams)
    brake: BrakeParams = field(default_factory=BrakeParams)

    def validate(self, prefix: str = 'actuator') -> None:
        _positive(f'{prefix}.gear_ratio', self.gear_ratio)
        _positive(f'{prefix}.inertia_kg_m2', self.inertia_kg_m2)
        _positive(f'{prefix}.stiffness_nm_per_rad', self.stiffness_nm_per_rad)
        _positive(f'{prefix}.torque_limit_nm', self.torque_limit_nm)
        self.friction.validate(f'{prefix}.friction')
        self.brake.validate(f'{prefix}.brake')

    @property
    def brake_torque_output_nm(self) -> float:
        """tau_EMB,max i_G: brake capacity at the gear output (Eq 5.1)."""
        return self.brake.torque_motor_side_nm * self.gear_ratio


@dataclass(frozen=True)
class LoadParams:
    """The knee side.

    ``gait``: the orthosis of Eq 6.2, the leg is massless on the actuator's side (I_ext = 0) and
    imposes the gait torque; the knee angle follows algebraically from the spring,
    theta_ext = theta_a - tau_ext / k_s (Eq 4.5).  ``pendulum``: the test bench of Eq 4.10.
    """

    kind: Literal['gait', 'pendulum'] = 'gait'
    inertia_kg_m2: float = 0.0  # I_p (Table: section 7.3, 0.4943 for the CSEA)
    mass_moment_kg_m: float = 0.0  # m_p l_p,cg (Eq 7.1: 1.2806 for the CSEA)
    damping_nm_s_per_rad: float = 0.0  # d_p (0.0073)
    gravity_m_per_s2: float = 9.81
    # Identification set-ups of section 7.3 (pendulum only; defaults: the normal bench).
    # ``detached``: the series spring is removed, the pendulum swings on its own (free
    # oscillation, Eq 7.2) and the actuator turns without load (friction ramp, Eq 7.3).  Until
    # ``fixture_release_s`` a fixture with a load cell clamps the pendulum to the actuator output
    # (a stiff, damped coupling; its torque is the reaction torque tau_r of Eq 7.1).
    detached: bool = False
    fixture_stiffness_nm_per_rad: float = 0.0
    fixture_damping_nm_s_per_rad: float = 0.0
    fixture_release_s: float = 0.0
    # Mechanical end stops of the knee (a stiff spring-damper outside [min, max]).  Orthosis
    # default: -10 deg (hyperextension) to 120 deg flexion -- an assumption (the thesis gives no
    # range): outside the gait's 4-62 deg (Fukuchi 2018 data) and inside the human knee's
    # passive range of about 0-140 deg.  The massless gait leg (Eq 6.2) has no stop damping
    # (no knee mass to damp); the pendulum's stop is damped.
    knee_min_rad: float = -0.17453292519943295
    knee_max_rad: float = 2.0943951023931953
    stop_stiffness_nm_per_rad: float = 5000.0
    stop_damping_nm_s_per_rad: float = 50.0

    def validate(self, prefix: str = 'load') -> None:
        if self.kind not in ('gait', 'pendulum'):
            raise ParameterError(f"{prefix}.kind: expected 'gait' or 'pendulum', got {self.kind!r}")
        _non_negative(f'{prefix}.mass_moment_kg_m', self.mass_moment_kg_m)
        _non_negative(f'{prefix}.damping_nm_s_per_rad', self.damping_nm_s_per_rad)
        _positive(f'{prefix}.gravity_m_per_s2', self.gravity_m_per_s2)
        for name in ('fixture_stiffness_nm_per_rad', 'fixture_damping_nm_s_per_rad',
                     'fixture_release_s'):
            _non_negative(f'{prefix}.{name}', getattr(self, name))
        _finite(f'{prefix}.knee_min_rad', self.knee_min_rad)
        _finite(f'{prefix}.knee_max_rad', self.knee_max_rad)
        if not self.knee_min_rad < self.knee_max_rad:
            raise ParameterError(f'{prefix}.knee_max_rad: must exceed knee_min_rad, got '
                                 f'[{self.knee_min_rad!r}, {self.knee_max_rad!r}]')
        _positive(f'{prefix}.stop_stiffness_nm_per_rad', self.stop_stiffness_nm_per_rad)
        _non_negative(f'{prefix}.stop_damping_nm_s_per_rad', self.stop_damping_nm_s_per_rad)
        if self.detached and self.kind != 'pendulum':
            raise ParameterError(f'{prefix}.detached: only a pendulum load can be detached')
        if self.kind == 'pendulum':
            _positive(f'{prefix}.inertia_kg_m2', self.inertia_kg_m2)
        else:
            _non_negative(f'{prefix}.inertia_kg_m2', self.inertia_kg_m2)
            if self.inertia_kg_m2 != 0.0:
                raise ParameterError(f'{prefix}.inertia_kg_m2: the gait load is massless '
                                     '(Eq 6.2, I_ext = 0); use kind: pendulum for a leg inertia')

    @property
    def gravity_torque_gain_nm(self) -> float:
        """m_p l_p,cg g: amplitude of the gravitational torque (Eq 4.10)."""
        return self.mass_moment_kg_m * self.gravity_m_per_s2


@dataclass(frozen=True)
class StateGains:
    """Impedance parameters of one FSM state (Eq 6.34).

    The damping is given either absolute (``damping_nm_s_per_rad``) or as a ratio to critical
    damping d_d,cr = 2 sqrt(I_a,d k_d) (Eq 6.32) (``damping_ratio``); exactly one is set.
    """

    inertia_ratio: float = 0.9  # I_a,d / I_a
    stiffness_nm_per_rad: float = 200.0  # k_d
    damping_ratio: float | None = 1.0
    damping_nm_s_per_rad: float | None = None

    def validate(self, prefix: str) -> None:
        _positive(f'{prefix}.inertia_ratio', self.inertia_ratio)
        _non_negative(f'{prefix}.stiffness_nm_per_rad', self.stiffness_nm_per_rad)
        if (self.damping_ratio is None) == (self.damping_nm_s_per_rad is None):
            raise ParameterError(f'{prefix}: set exactly one of damping_ratio and '
                                 'damping_nm_s_per_rad')
        if self.damping_ratio is not None:
            _positive(f'{prefix}.damping_ratio', self.damping_ratio)
        if self.damping_nm_s_per_rad is not None:
            # d_d > 0 is the passivity condition of Eq 6.25.
            _positive(f'{prefix}.damping_nm_s_per_rad', self.damping_nm_s_per_rad)
        if self.damping_ratio is not None and self.stiffness_nm_per_rad == 0.0:
            raise ParameterError(f'{prefix}.damping_ratio: undefined for k_d = 0, give '
                                 'damping_nm_s_per_rad instead')


@dataclass(frozen=True)
class FsmParams:
    """Brake state machine of section 6.3.

    ``reference``: heel strike (ground contact) -> 1, rise of theta_a,d -> 2,
    theta_a,d velocity < 0 -> 3 (thesis simulation).  ``cycle_time``: 0 / 50 / 75 % of the gait
    cycle (thesis test bench, section 7.5).  ``off``: no brake, state 2 gains throughout
    (Table 7.3 experiments).
    """

    trigger: Literal['reference', 'cycle_time', 'off'] = 'reference'
    stance_end_fraction: float = 0.5
    swing_extension_fraction: float = 0.75
    rise_velocity_rad_per_s: float = 0.25  # theta_a,d rate that counts as "rise" (state 1 -> 2)
    # Guard against the stance ripple of the Fourier reference (section 6.4): a rise counts
    # only after this fraction of the cycle period has passed since heel strike.
    min_stance_fraction: float = 0.4

    def validate(self, prefix: str = 'fsm') -> None:
        if self.trigger not in ('reference', 'cycle_time', 'off'):
            raise ParameterError(f"{prefix}.trigger: expected 'reference', 'cycle_time' or 'off', "
                                 f'got {self.trigger!r}')
        _fraction(f'{prefix}.stance_end_fraction', self.stance_end_fraction, closed_top=False)
        _fraction(f'{prefix}.swing_extension_fraction', self.swing_extension_fraction,
                  closed_top=False)
        if not self.stance_end_fraction < self.swing_extension_fraction:
            raise ParameterError(f'{prefix}.swing_extension_fraction: must exceed '
                                 'stance_end_fraction')
        _non_negative(f'{prefix}.rise_velocity_rad_per_s', self.rise_velocity_rad_per_s)
        _fraction(f'{prefix}.min_stance_fraction', self.min_stance_fraction, closed_top=False)


@dataclass(frozen=True)
class ControllerParams:
    """Impedance controller with inertia shaping, friction compensation, filters and limits."""

    rate_hz: float = 1000.0
    swing_flexion: StateGains = field(default_factory=StateGains)  # FSM state 2
    swing_extension: StateGains = field(
        default_factory=lambda: StateGains(damping_ratio=2.0))  # FSM state 3 (Eq 6.34)
    friction_compensation: bool = False
    friction_compensation_velocity: Literal['desired', 'measured'] = 'desired'
    velocity_filter_cutoff_rad_per_s: float = 0.0  # 0 = off; section 6.5 uses 100
    spring_torque_filter_cutoff_rad_per_s: float = 0.0  # 0 = off; section 6.5 uses 100
    parameter_error_factor: float = 1.0  # section 6.5: every control-law parameter x 1.2
    max_state_age_s: float = 0.005
    fsm: FsmParams = field(default_factory=FsmParams)
    # The real-time path (csea_ros.model.device_law): the command carries the law over a
    # horizon, evaluated at the device every period; past it the device goes passive.
    # law knots reach this far ahead (0: knot 0 only); the knots are the reference segment's
    command_horizon_s: float = 0.5
    reference_horizon_s: float = 1.0  # a reference segment reaches this far ahead
    reference_knot_spacing_s: float = 0.01  # spacing of its samples (and of the law's knots)
    fallback_ramp_s: float = 0.1  # past validity: stiffness and feed-forward ramp to 0 in this
    recovery_ramp_s: float = 0.05  # fresh law after a fallback: blended back in over this
    brake_engage_tolerance_rad: float = 0.035  # the brake locks only this near its setpoint
    brake_engage_max_speed_rad_per_s: float = 0.5  # ... and only this slow
    # FSM switches: the gains move to the new state's over this (0: at once, as the thesis);
    # stiffness increases are paid from the energy tank (safety.energy_tank_*)
    gain_blend_s: float = 0.0
    # the device keeps the law's torque this long after it engages the brake (its torque rises
    # with t_12 of Eq 5.1): the loaded spring is never left to an unheld actuator
    brake_engage_overlap_s: float = 0.0
    # ... and then hands the load over to the brake over this (a ramp to zero instead of a
    # step); a release ramps the motor up to the law's torque over this while the brake still
    # holds, then releases (0: both at once, as the thesis)
    brake_handover_s: float = 0.0

    def validate(self, prefix: str = 'controller') -> None:
        _positive(f'{prefix}.rate_hz', self.rate_hz)
        self.swing_flexion.validate(f'{prefix}.swing_flexion')
        self.swing_extension.validate(f'{prefix}.swing_extension')
        if self.friction_compensation_velocity not in ('desired', 'measured'):
            raise ParameterError(f"{prefix}.friction_compensation_velocity: 'desired' or "
                                 f"'measured', got {self.friction_compensation_velocity!r}")
        _non_negative(f'{prefix}.velocity_filter_cutoff_rad_per_s',
                      self.velocity_filter_cutoff_rad_per_s)
        _non_negative(f'{prefix}.spring_torque_filter_cutoff_rad_per_s',
                      self.spring_torque_filter_cutoff_rad_per_s)
        _positive(f'{prefix}.parameter_error_factor', self.parameter_error_factor)
        _positive(f'{prefix}.max_state_age_s', self.max_state_age_s)
        self.fsm.validate(f'{prefix}.fsm')
        for name in ('command_horizon_s', 'fallback_ramp_s', 'recovery_ramp_s',
                     'brake_engage_tolerance_rad', 'brake_engage_max_speed_rad_per_s',
                     'gain_blend_s', 'brake_engage_overlap_s', 'brake_handover_s'):
            _non_negative(f'{prefix}.{name}', getattr(self, name))
        for name in ('reference_horizon_s', 'reference_knot_spacing_s'):
            _positive(f'{prefix}.{name}', getattr(self, name))
        if self.command_horizon_s > 10.0 or self.reference_horizon_s > 10.0:
            raise ParameterError(f'{prefix}: command_horizon_s and reference_horizon_s must be '
                                 f'at most 10 s (the messages carry every knot)')
        if self.reference_knot_spacing_s < self.period_s * (1 - 1e-9):
            raise ParameterError(f'{prefix}.reference_knot_spacing_s: must be at least the '
                                 f'control period {self.period_s!r}, got '
                                 f'{self.reference_knot_spacing_s!r}')

    @property
    def period_s(self) -> float:
        return 1.0 / self.rate_hz

    @property
    def command_knots_ahead(self) -> int:
        """Reference samples after now that a law takes, so that it reaches at least
        ``command_horizon_s`` (the first lies within one spacing of now)."""
        if self.command_horizon_s <= 0:
            return 0
        return int(math.ceil(self.command_horizon_s / self.reference_knot_spacing_s - 1e-9)) + 1


@dataclass(frozen=True)
class SafetyParams:
    """Limits of the safety supervisor (:mod:`csea_ros.safety`), one fault code each.

    Sources: the spring's allowable torque tau_s,a = 58.2 N m (thesis section 5.4); the motor's
    continuous current from the thesis's 12.8 N m continuous output torque with i_G = 100
    (section 5.4): 0.128 N m / k_tau = 3.47 A; the winding's thermal time constant 43.1 s and
    the maximum speed 10 000 rpm from maxon's EC 45 flat 70 W data sheet (current catalogue
    edition; the thesis's Appendix B.6 copy is not in this repository: check the motor on the
    rig); the peak current 10 A is the EPOS 24/5's maximum output current.  Range, velocity and
    tracking limits are our choices (README, "Safety supervisor").
    """

    enabled: bool = True
    range_margin_rad: float = 0.05  # the knee's allowed range: the end stops narrowed by this
    max_knee_velocity_rad_per_s: float = 12.0
    max_motor_speed_rad_per_s: float = 1047.2  # 10 000 rpm; at the output / gear_ratio
    spring_allowable_torque_nm: float = 58.2  # tau_s,a (section 5.4)
    motor_peak_current_a: float = 10.0  # EPOS 24/5 maximum output current
    motor_continuous_current_a: float = 3.47  # 12.8 N m at i_G 100 / k_tau (section 5.4)
    thermal_time_constant_s: float = 43.1  # winding (maxon data sheet)
    thermal_reset_level: float = 0.8  # I2t load (1 = continuous) below which a reset is allowed
    max_tracking_error_rad: float = 0.26  # actuator error outside stance (15 deg)
    tracking_error_time_s: float = 0.1  # ... for this long
    brake_slip_rad: float = 0.035  # actuator motion while the brake holds (2 deg)
    brake_settle_s: float = 0.05  # the lock position is taken this long after engaging
    brake_refuse_error_rad: float = 0.087  # a lock commanded this far off is refused (5 deg)
    brake_refuse_speed_rad_per_s: float = 1.5  # ... or this fast
    limit_debounce_s: float = 0.005  # range, velocity and spring limits hold this long first
    stale_input_limit_s: float = 2.0  # inputs missing this long latch (shorter: degrade only)
    oscillation_amplitude_nm: float = 5.0  # spring-torque swing about its slow mean
    oscillation_half_cycles: float = 4.0  # ... this many sign changes (a whole number)
    oscillation_window_s: float = 1.0  # ... within this window, while the brake holds
    oscillation_mean_cutoff_hz: float = 1.0  # the slow mean's low-pass
    oscillation_filter_hz: float = 8.0  # the spring torque smoothed first (noise)
    energy_tank_initial_j: float = 0.5  # the passivity tank (Franken et al. 2011)
    energy_tank_max_j: float = 2.0
    energy_tank_min_j: float = 0.01

    def validate(self, prefix: str = 'safety') -> None:
        for f in dataclasses.fields(self):
            if f.name != 'enabled':
                _positive(f'{prefix}.{f.name}', getattr(self, f.name))
        n = self.oscillation_half_cycles
        if n < 2 or n != int(n):
            raise ParameterError(f'{prefix}.oscillation_half_cycles: a whole number >= 2, got '
                                 f'{n!r}')
        if self.motor_continuous_current_a > self.motor_peak_current_a:
            raise ParameterError(f'{prefix}.motor_continuous_current_a: must not exceed '
                                 'motor_peak_current_a')
        if not self.energy_tank_min_j < self.energy_tank_initial_j <= self.energy_tank_max_j:
            raise ParameterError(f'{prefix}: need energy_tank_min_j < energy_tank_initial_j <= '
                                 'energy_tank_max_j')
        if self.thermal_reset_level >= 1.0:
            raise ParameterError(f'{prefix}.thermal_reset_level: must be below 1 (the '
                                 'continuous rating)')


@dataclass(frozen=True)
class SensorParams:
    """Measurement models (section 6.5): encoder quantisation, IMU rate and noise."""

    encoder_counts_per_output_rev: float = 0.0  # 0 = ideal; section 6.5: 4000 x 30
    imu_rate_hz: float = 0.0  # 0 = knee angle sampled at the control rate
    imu_noise_std_rad: float = 0.0
    # Harmonic-drive kinematic error seen by the motor encoder: A sin(2 i_G theta_a).
    hd_ripple_amplitude_rad: float = 0.0

    def validate(self, prefix: str = 'sensors') -> None:
        for f in dataclasses.fields(self):
            _non_negative(f'{prefix}.{f.name}', getattr(self, f.name))

    @property
    def encoder_step_rad(self) -> float:
        if self.encoder_counts_per_output_rev == 0.0:
            return 0.0
        return 2.0 * math.pi / self.encoder_counts_per_output_rev


@dataclass(frozen=True)
class SystemParams:
    """One complete parameter set: plant, controller model and sensors."""

    name: str = 'unnamed'
    actuator: ActuatorParams = field(default_factory=ActuatorParams)
    load: LoadParams = field(default_factory=LoadParams)
    motor: MotorParams = field(default_factory=MotorParams)
    drivetrain: DrivetrainParams = field(default_factory=DrivetrainParams)
    controller: ControllerParams = field(default_factory=ControllerParams)
    sensors: SensorParams = field(default_factory=SensorParams)
    safety: SafetyParams = field(default_factory=SafetyParams)

    def validate(self) -> SystemParams:
        self.actuator.validate('actuator')
        self.load.validate('load')
        self.motor.validate('motor')
        self.drivetrain.validate('drivetrain')
        self.controller.validate('controller')
        self.sensors.validate('sensors')
        self.safety.validate('safety')
        if self.safety.range_margin_rad * 2 >= self.load.knee_max_rad - self.load.knee_min_rad:
            raise ParameterError('safety.range_margin_rad: leaves no range inside the end stops')
        return self


# ---------------------------------------------------------------------------------------------
# Strict construction from nested mappings (YAML).

T = TypeVar('T', bound='DataclassInstance')


def _convert(key: str, tp: Any, value: Any) -> Any:
    origin = typing.get_origin(tp)
    if isinstance(tp, type) and dataclasses.is_dataclass(tp):
        return from_mapping(tp, value, key)
    if origin is Literal:
        if value not in typing.get_args(tp):
            raise ParameterError(f'{key}: expected one of {typing.get_args(tp)}, got {value!r}')
        return value
    if origin is tuple:  # tuple[float, ...] from a YAML list
        if not isinstance(value, (list, tuple)):
            raise ParameterError(f'{key}: expected a list, got {value!r}')
        item = typing.get_args(tp)[0]
        return tuple(_convert(f'{key}[{i}]', item, v) for i, v in enumerate(value))
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if value is None:
            return None
        return _convert(key, args[0], value)
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ParameterError(f'{key}: expected a number, got {value!r}')
        if not math.isfinite(float(value)):
            raise ParameterError(f'{key}: expected a finite number, got {value!r}')
        return float(value)
    if tp is bool:
        if not isinstance(value, bool):
            raise ParameterError(f'{key}: expected true/false, got {value!r}')
        return value
    if tp is str:
        if not isinstance(value, str):
            raise ParameterError(f'{key}: expected a string, got {value!r}')
        return value
    raise ParameterError(f'{key}: unsupported parameter type {tp!r}')


def from_mapping(cls: type[T], data: Any, prefix: str = '') -> T:
    """Build dataclass ``cls`` from a nested mapping, rejecting unknown keys."""
    if data is None:
        data = {}
    if not isinstance(data, Mapping):
        raise ParameterError(f'{prefix or cls.__name__}: expected a mapping, got {data!r}')
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - names)
    if unknown:
        where = f'{prefix}.' if prefix else ''
        raise ParameterError(f'unknown key(s) {", ".join(where + str(k) for k in unknown)}; '
                             f'known: {", ".join(sorted(names))}')
    kwargs = {}
    for name, value in data.items():
        key = f'{prefix}.{name}' if prefix else name
        kwargs[name] = _convert(key, hints[name], value)
    obj = cls(**kwargs)
    return obj


def to_mapping(obj: Any) -> Any:
    """Nested plain dict of a parameter dataclass (for metadata, --set and ROS parameters)."""
    if dataclasses.is_dataclass(obj):
        return {f.name: to_mapping(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    return obj


def system_from_mapping(data: Any, name: str | None = None) -> SystemParams:
    params = from_mapping(SystemParams, data)
    if name is not None and params.name == 'unnamed':
        params = dataclasses.replace(params, name=name)
    return params.validate()


def load_yaml(path: str | Path) -> Any:
    """Read a YAML file with a clear error for a missing or malformed file."""
    p = Path(path)
    if not p.is_file():
        raise ParameterError(f'parameter file not found: {p}')
    try:
        with p.open(encoding='utf-8') as fh:
            return yaml.safe_load(fh)
    except yaml.YAMLError as exc:
        raise ParameterError(f'{p}: malformed YAML: {exc}') from exc


def load_system_params(path: str | Path) -> SystemParams:
    """Load and validate a parameter set (``config/params/*.yaml``)."""
    data = load_yaml(path)
    try:
        return system_from_mapping(data, name=Path(path).stem)
    except ParameterError as exc:
        raise ParameterError(f'{path}: {exc}') from None
