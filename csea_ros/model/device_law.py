"""The impedance law as the command carries it, evaluated at the device every period.

The controller does not send a torque: it sends the law of section 6.2 over a short horizon, and
the device (``sim_plant``, ``hardware_bridge``, and the in-process loop) evaluates it every
period on its freshest measurement, as legged robots' motor drivers run
tau = tau_ff + K (theta_d - theta) + D (theta_d' - theta') locally.  Eq 6.3 with Eq 6.19,

    tau_a = r [I_a,d th_a,d'' + k_s (th_a,d - th_ext,d) - k_d e_a - d_d e_a'] + (1 - r) tau_s
            + tau_fr,            r = I_a / I_a,d,

is exactly that form with

    feed-forward  tau_ff = r (I_a,d th_a,d'' + k_s (th_a,d - th_ext,d)) (+ tau_fr(th_a,d'))
    stiffness     K = r k_d,   damping  D = r d_d,   spring-torque feedback  c = 1 - r,

so a command is: per knot (knot 0 now, then the reference segment's samples up to
``command_horizon_s`` ahead: the first ``first_spacing_s`` after knot 0, the rest every
``spacing_s``) the actuator setpoint with its rate, the feed-forward torque and the FSM state
the controller plans for that time; per FSM state K, D and c; the model's k_s (for the
spring-torque estimate); the torque limit; and, when friction is compensated on the measured
velocity, the coefficients of Eq 7.3.  A controller outage shorter than the horizon costs no
tracking.

The device's rules (:class:`LawEvaluator`), one implementation for every device:

* age a = device time - command stamp; knots are interpolated (cubic Hermite on setpoint and
  rate, linear feed-forward, the FSM state of the knot at or before a).  At a = 0 the knot's
  values are used unchanged: lockstep is bit-identical to the in-process loop.
* validity: a law is valid up to its last knot.  Past it, or after a command that carries no
  law (a controller fault), the device goes *passive*: stiffness, feed-forward and spring
  feedback ramp to zero over ``fallback_ramp_s`` while the damping stays (a damper dissipates;
  zero torque would let the loaded spring throw the actuator).  A fresh law is blended back in
  over ``recovery_ramp_s`` (bumpless); from the first blended period until the torque has
  caught up with its target and the actuator is back within ``brake_engage_tolerance_rad`` of
  its setpoint, the torque moves at most 2 tau_limit T / recovery_ramp_s per period;
  while the brake holds the blend waits, so a release after a fallback blends in too.
* brake: engaged where the knot's state is stance (state 1), but a brake that is not yet
  engaged locks only when the actuator is within ``brake_engage_tolerance_rad`` of its setpoint
  and slower than ``brake_engage_max_speed_rad_per_s`` (the brake never locks far off); a brake
  that holds is kept while the plan (or, past it, the last plan) says stance: it carries the
  person's weight.  Where the brake is refused the stance knots' law (the swing-flexion gains)
  holds the actuator on its setpoint until it may lock.  While the brake holds, the motor
  torque is zero (u = 0 in state 1, Eq 6.34), except while the load is handed over: after the
  brake engages the law's torque stays for ``brake_engage_overlap_s`` (the brake's torque
  rises with t_12, Eq 5.1) and then ramps out over ``brake_handover_s``; at a release the
  motor's torque ramps in over ``brake_handover_s`` while the brake still holds, then the brake
  lets go (0: at once, as the thesis).
Pure Python, no ROS.
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from .filters import LowPass
from .friction import friction_magnitude
from .fsm import FsmState
from .params import FrictionParams, SystemParams

STANCE = int(FsmState.STANCE)


@dataclass
class DeviceLaw:
    """One command's law (SI; angles at the gear output).  Knot 0 applies at the stamp, knot 1
    ``first_spacing_s`` after it, knot i > 1 at first_spacing_s + (i - 1) spacing_s."""

    first_spacing_s: float
    spacing_s: float
    angle: Sequence[float]  # actuator setpoint theta_a,d per knot (rad)
    velocity: Sequence[float]  # its rate (rad/s)
    feedforward: Sequence[float]  # tau_ff per knot (N m)
    fsm_state: Sequence[int]  # FSM state planned per knot (1 stance, 2, 3)
    stiffness: Sequence[float]  # K by FSM state 0..3 (N m/rad)
    damping: Sequence[float]  # D by FSM state 0..3 (N m s/rad)
    spring_gain: Sequence[float]  # c by FSM state 0..3 (dimensionless)
    spring_stiffness: float  # k_s of the controller's model (N m/rad)
    torque_limit: float  # N m
    friction: FrictionParams | None = None  # Eq 7.3 on the measured velocity (None: in tau_ff)

    def validate(self) -> DeviceLaw:
        """Check a law from outside (a message): ValueError with the reason, else self.  The
        controller's own laws are built from validated parameters and are not checked again
        (this runs in every control period otherwise)."""
        n = len(self.angle)
        if n < 1 or len(self.velocity) != n or len(self.feedforward) != n or \
                len(self.fsm_state) != n:
            raise ValueError(f'law: every knot array needs the same length >= 1 (angle {n}, '
                             f'velocity {len(self.velocity)}, feedforward '
                             f'{len(self.feedforward)}, fsm_state {len(self.fsm_state)})')
        for name in ('stiffness', 'damping', 'spring_gain'):
            if len(getattr(self, name)) != 4:
                raise ValueError(f'law: {name} needs one value per FSM state 0..3')
        # one vectorised check (a command arrives every period: per-element Python loops cost
        # the device a tenth of its period)
        values = np.concatenate([np.asarray(self.angle, dtype=float),
                                 np.asarray(self.velocity, dtype=float),
                                 np.asarray(self.feedforward, dtype=float),
                                 np.asarray(self.stiffness, dtype=float),
                                 np.asarray(self.damping, dtype=float),
                                 np.asarray(self.spring_gain, dtype=float),
                                 np.array([self.spring_stiffness, self.torque_limit])])
        if not np.all(np.isfinite(values)):
            raise ValueError('law: every value must be finite')
        if n > 1 and not (math.isfinite(self.spacing_s) and self.spacing_s > 0
                          and math.isfinite(self.first_spacing_s)
                          and 0 < self.first_spacing_s <= self.spacing_s * (1 + 1e-9)):
            raise ValueError(f'law: knot spacings must be > 0 (the first at most the others), '
                             f'got {self.first_spacing_s!r}, {self.spacing_s!r}')
        if n > 1 and self.horizon_s > 10.0:
            raise ValueError(f'law: horizon {self.horizon_s!r} s is over 10 s')
        states = np.asarray(self.fsm_state)
        if np.any((states < 1) | (states > 3)):
            raise ValueError(f'law: FSM states must be 1, 2 or 3, got {list(self.fsm_state)}')
        if min(self.damping) < 0 or min(self.stiffness) < 0 or self.torque_limit <= 0:
            raise ValueError('law: stiffness and damping must be >= 0, the torque limit > 0')
        return self

    @property
    def horizon_s(self) -> float:
        """Time of the last knot after the stamp (s): the law's validity."""
        n = len(self.angle)
        return 0.0 if n == 1 else self.first_spacing_s + (n - 2) * self.spacing_s


@dataclass(frozen=True)
class Setpoint:
    """The law at one instant."""

    angle: float
    velocity: float
    feedforward: float
    fsm_state: int


def law_setpoint(law: DeviceLaw, age_s: float) -> Setpoint:
    """The law's setpoint ``age_s`` after its stamp, clamped to [0, horizon]."""
    n = len(law.angle)
    if age_s <= 0.0 or n == 1:
        return Setpoint(law.angle[0], law.velocity[0], law.feedforward[0], law.fsm_state[0])
    a = min(age_s, law.horizon_s)
    h = law.first_spacing_s
    if a < h:
        i, s = 0, a / h
    else:
        x = (a - h) / law.spacing_s
        i = min(1 + int(x), n - 2) if n > 2 else 0
        h = law.spacing_s if n > 2 else h
        s = (x - (i - 1)) if n > 2 else 1.0
    if s <= 0.0:
        return Setpoint(law.angle[i], law.velocity[i], law.feedforward[i], law.fsm_state[i])
    if s >= 1.0:
        j = i + 1
        return Setpoint(law.angle[j], law.velocity[j], law.feedforward[j], law.fsm_state[j])
    p0, p1 = law.angle[i], law.angle[i + 1]
    m0, m1 = law.velocity[i] * h, law.velocity[i + 1] * h
    s2, s3 = s * s, s * s * s
    angle = (2 * s3 - 3 * s2 + 1) * p0 + (s3 - 2 * s2 + s) * m0 + (3 * s2 - 2 * s3) * p1 \
        + (s3 - s2) * m1
    rate = ((6 * s2 - 6 * s) * (p0 - p1) + (3 * s2 - 4 * s + 1) * m0 + (3 * s2 - 2 * s) * m1) / h
    ff = law.feedforward[i] + s * (law.feedforward[i + 1] - law.feedforward[i])
    return Setpoint(angle, rate, ff, law.fsm_state[i])


@dataclass(frozen=True)
class LawTorque:
    """The law's torque and its parts (N m)."""

    total: float
    feedforward: float
    stiffness: float  # K (theta_d - theta)
    damping: float  # D (theta_d' - theta')
    spring_feedback: float  # c tau_s
    friction: float  # measured-velocity friction compensation


def evaluate_law(law: DeviceLaw, sp: Setpoint, angle: float, velocity: float,
                 spring_torque: float) -> LawTorque:
    """tau = tau_ff + K (theta_d - theta) + D (theta_d' - theta') + c tau_s (+ tau_fr(theta'))
    at the setpoint ``sp`` (Eq 6.3 with Eq 6.19 and Eq 7.3; see the module docstring)."""
    st = sp.fsm_state
    k_part = law.stiffness[st] * (sp.angle - angle)
    d_part = law.damping[st] * (sp.velocity - velocity)
    c_part = law.spring_gain[st] * spring_torque
    fr = 0.0
    if law.friction is not None and velocity != 0.0:
        fr = math.copysign(friction_magnitude(abs(velocity), law.friction), velocity)
    total = sp.feedforward + k_part + d_part + c_part + fr
    return LawTorque(total, sp.feedforward, k_part, d_part, c_part, fr)


def saturate(torque: float, limit: float) -> float:
    return torque if abs(torque) <= limit else math.copysign(limit, torque)


@dataclass(frozen=True)
class DeviceLawConfig:
    """What a device needs to evaluate laws (from the parameter set, validated there)."""

    period_s: float
    velocity_filter_cutoff_rad_per_s: float
    spring_torque_filter_cutoff_rad_per_s: float
    fallback_ramp_s: float
    recovery_ramp_s: float
    brake_engage_tolerance_rad: float
    brake_engage_max_speed_rad_per_s: float
    passive_damping_nm_s_per_rad: float  # before any law has come
    torque_limit_nm: float  # the device's own limit (the law's may be lower)
    spring_stiffness_nm_per_rad: float  # before any law has come
    brake_engage_overlap_s: float = 0.0  # the law's torque stays this long after engaging
    brake_handover_s: float = 0.0  # then ramps out over this; a release ramps in over this

    @staticmethod
    def from_params(params: SystemParams) -> DeviceLawConfig:
        from .control import resolve_gains  # the controller's gains, one implementation
        c = params.controller
        g = resolve_gains(c.swing_flexion, params.actuator.inertia_kg_m2)
        ratio = params.actuator.inertia_kg_m2 / g.inertia_d_kg_m2
        return DeviceLawConfig(c.period_s, c.velocity_filter_cutoff_rad_per_s,
                               c.spring_torque_filter_cutoff_rad_per_s, c.fallback_ramp_s,
                               c.recovery_ramp_s, c.brake_engage_tolerance_rad,
                               c.brake_engage_max_speed_rad_per_s,
                               ratio * g.damping_d_nm_s_per_rad,
                               params.actuator.torque_limit_nm,
                               params.actuator.stiffness_nm_per_rad,
                               c.brake_engage_overlap_s, c.brake_handover_s)


@dataclass
class DeviceOutput:
    """What the device applies in one period, and why."""

    torque_nm: float
    brake_engage: bool
    weight: float  # 1 = the law, 0 = passive damping only
    valid: bool  # a law was valid at this instant
    fsm_state: int
    setpoint: Setpoint | None
    law_torque: LawTorque | None
    velocity_filtered: float
    spring_torque_estimate: float


@dataclass
class LawEvaluator:
    """The device side: the newest law, the filters, the passive fallback and the brake guard."""

    config: DeviceLawConfig
    law: DeviceLaw | None = None
    stamp_ns: int = 0
    weight: float = 1.0
    brake_on: bool = False
    fallback_since_ns: int | None = None
    velocity_filter: LowPass = field(init=False)
    spring_filter: LowPass = field(init=False)

    def __post_init__(self) -> None:
        c = self.config
        self.velocity_filter = LowPass(c.velocity_filter_cutoff_rad_per_s, c.period_s)
        self.spring_filter = LowPass(c.spring_torque_filter_cutoff_rad_per_s, c.period_s)
        self._up = 1.0 if c.recovery_ramp_s <= 0 else c.period_s / c.recovery_ramp_s
        self._down = 1.0 if c.fallback_ramp_s <= 0 else c.period_s / c.fallback_ramp_s
        self._passive = False  # the newest command carried no law (a controller fault)
        # while blending (weight < 1) the torque moves at most this much per period: the full
        # range 2 tau_limit within the recovery ramp
        ramp = c.recovery_ramp_s if c.recovery_ramp_s > 0 else c.period_s
        self._max_step = 2.0 * c.torque_limit_nm * c.period_s / ramp
        self.last_torque = 0.0
        self._rate_limited = False
        self._overlap_ns = int(round(c.brake_engage_overlap_s * 1e9))
        self._handover_ns = int(round(c.brake_handover_s * 1e9))
        self._engaged_at_ns: int | None = None
        self._release_at_ns: int | None = None  # a release's ramp-in started here

    def start_locked(self) -> None:
        """The run starts with the brake holding (stance at t = 0)."""
        self.brake_on = True

    def command(self, law: DeviceLaw | None, stamp_ns: int) -> None:
        """A new command: its law from ``stamp_ns`` on, or None = go passive (controller
        fault).  A law older than the one held is ignored (out-of-order delivery)."""
        if law is None:
            self._passive = True
            return
        if self.law is not None and stamp_ns < self.stamp_ns:
            return
        self.law, self.stamp_ns, self._passive = law, int(stamp_ns), False

    def step(self, now_ns: int, actuator_angle: float, actuator_velocity: float,
             knee_angle: float) -> DeviceOutput:
        """One device period on the freshest measurement (raw velocity; filtered here)."""
        law = self.law
        k_s = law.spring_stiffness if law is not None else self.config.spring_stiffness_nm_per_rad
        velocity = self.velocity_filter(actuator_velocity)
        spring = self.spring_filter(k_s * (actuator_angle - knee_angle))
        if law is None:
            self.weight = 0.0
            torque = saturate(-self.config.passive_damping_nm_s_per_rad * velocity,
                              self.config.torque_limit_nm)
            self.brake_on = False
            return DeviceOutput(torque, False, 0.0, False, 0, None, None, velocity, spring)
        age = max(0.0, (now_ns - self.stamp_ns) * 1e-9)
        # half a period of slack: a knot exactly at the horizon is still valid
        valid = not self._passive and age <= law.horizon_s + 0.5 * self.config.period_s
        if valid:
            # not while the brake holds (the motor is off): a release after a fallback then
            # starts from the damper and blends in, instead of stepping to a law that may be
            # far off (the brake kept the actuator while the reference went on)
            if self.weight < 1.0 and not self.brake_on:
                self.weight = min(1.0, self.weight + self._up)
            self.fallback_since_ns = None
        else:
            self.weight = max(0.0, self.weight - self._down)
            if self.fallback_since_ns is None:
                self.fallback_since_ns = now_ns
        sp = law_setpoint(law, age)
        # the share of the law's torque while the brake hands over (1: the law alone)
        share = 1.0
        if sp.fsm_state == STANCE:
            self._release_at_ns = None
            if not self.brake_on:
                c = self.config
                self.brake_on = (abs(actuator_angle - sp.angle) <= c.brake_engage_tolerance_rad
                                 and abs(velocity) <= c.brake_engage_max_speed_rad_per_s)
                if self.brake_on:
                    self._engaged_at_ns = now_ns
            if self.brake_on:  # engaged at start_locked(): long since handed over
                since = (now_ns - self._engaged_at_ns - self._overlap_ns
                         if self._engaged_at_ns is not None else self._handover_ns)
                share = 1.0 if since < 0 else (
                    1.0 - since / self._handover_ns if since < self._handover_ns else 0.0)
        elif self.brake_on and self._handover_ns and valid and self.weight >= 1.0:
            # a release: the motor takes the load first, then the brake lets go
            if self._release_at_ns is None:
                self._release_at_ns = now_ns
            since = now_ns - self._release_at_ns
            if since < self._handover_ns:
                share = since / self._handover_ns
            else:
                self.brake_on = False
        else:
            self.brake_on = False
        if self.brake_on and share <= 0.0:
            self.last_torque = 0.0
            return DeviceOutput(0.0, True, self.weight, valid, sp.fsm_state, sp, None, velocity,
                                spring)
        lt = evaluate_law(law, sp, actuator_angle, velocity, spring)
        torque = lt.total
        limit = min(law.torque_limit, self.config.torque_limit_nm)
        if self.brake_on:  # handing over (Eq 5.1: the brake's torque rises with t_12)
            torque = saturate(share * torque, limit)
            self.last_torque = torque
            return DeviceOutput(torque, True, self.weight, valid, sp.fsm_state, sp, lt, velocity,
                                spring)
        if self.weight < 1.0:
            # a blend of the law and a pure damper: stiffness, feed-forward and spring feedback
            # scaled by the weight, the damping kept
            torque = self.weight * torque - (1.0 - self.weight) * law.damping[sp.fsm_state] * \
                velocity
            self._rate_limited = True
        torque = saturate(torque, limit)
        if self._rate_limited:
            # and a rate limit from the first blended period until the torque has caught up
            # with its target and the actuator is back near its setpoint: neither the ramp nor
            # a law far from the measurement, nor a gain switch of the FSM meanwhile (state 3
            # doubles the damping of a large velocity error), gives a step
            last = self.last_torque
            if self.weight >= 1.0 and abs(torque - last) <= self._max_step and \
                    abs(actuator_angle - sp.angle) <= self.config.brake_engage_tolerance_rad:
                self._rate_limited = False
            torque = min(max(torque, last - self._max_step), last + self._max_step)
        self.last_torque = torque
        return DeviceOutput(torque, False, self.weight, valid, sp.fsm_state, sp, lt, velocity,
                            spring)
