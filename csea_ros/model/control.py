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

import copy
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

from .device_law import DeviceLaw, evaluate_law, law_setpoint
from .energy_tank import EnergyTank, GainBlend
from .filters import LowPass
from .friction import friction_magnitude, friction_torque
from .fsm import BrakeStateMachine, FsmState
from .params import ParameterError, StateGains, SystemParams

if TYPE_CHECKING:
    from .trajectory import GridSamples

__all__ = ['LowPass', 'friction_magnitude', 'friction_torque']  # re-exported: one home each

# -- the equations, one implementation each -----------------------------------------------------

def total_stiffness(series_nm_per_rad: float, desired_nm_per_rad: float) -> float:
    """k_t = k_s k_d / (k_s + k_d): series connection of spring and virtual stiffness (Eq 6.1)."""
    return series_nm_per_rad * desired_nm_per_rad / (series_nm_per_rad + desired_nm_per_rad)


def critical_damping(inertia_kg_m2: float, stiffness_nm_per_rad: float) -> float:
    """d_d,cr = 2 sqrt(I_a,d k_d) (Eq 6.32)."""
    return 2.0 * math.sqrt(inertia_kg_m2 * stiffness_nm_per_rad)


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
        if gains.damping_ratio is None:
            raise ParameterError('swing gains: set damping_ratio or damping_nm_s_per_rad')
        d_d = gains.damping_ratio * nominal * factor
    return ResolvedGains(inertia_d, k_d, d_d)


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
    law: DeviceLaw | None = None  # what the command carries to the device
    tank_energy_j: float = 0.0  # the passivity tank (model/energy_tank.py)


# A gap between two control steps longer than this is a stall of the controller: its FSM is
# re-synchronised from the last plan (:meth:`ImpedanceController.resync`).  Shorter gaps (a few
# missed samples of a best-effort input) keep the FSM's own, measured, transitions.
RESYNC_GAP_S = 0.05


class ImpedanceController:
    """One control period: FSM + Eq 6.19 + Eq 6.3 + Eq 7.3 + limit (no I/O, no clock).

    :meth:`step` returns the torque of this period (for the controller's own state and logs)
    and the law over the horizon (:class:`~csea_ros.model.device_law.DeviceLaw`) that the device
    evaluates; at age 0 both give the same torque, by the same function."""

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
        # The law's tables by FSM state 0..3; states 0 and 1 use the swing-flexion gains: the
        # device holds a stance setpoint with them where the brake may not lock.
        plan = [self.gains[FsmState.SWING_FLEXION]] * 2 + [self.gains[FsmState.SWING_FLEXION],
                                                          self.gains[FsmState.SWING_EXTENSION]]
        ratios = [self.inertia / g.inertia_d_kg_m2 for g in plan]
        self.plan_gains = plan
        pairs = list(zip(ratios, plan, strict=True))
        self.law_stiffness = tuple(r * g.stiffness_d_nm_per_rad for r, g in pairs)
        self.law_damping = tuple(r * g.damping_d_nm_s_per_rad for r, g in pairs)
        self.law_spring_gain = tuple(1.0 - r for r in ratios)
        self.law_ratio = tuple(ratios)
        sp = params.safety
        self.tank = EnergyTank(sp.energy_tank_initial_j, sp.energy_tank_max_j,
                               sp.energy_tank_min_j)
        self.blend = GainBlend(c.gain_blend_s, c.period_s, max(self.law_stiffness),
                               max(self.law_damping), self.tank)
        # set by the safety supervisor's reaction (csea_ros.safety): NO_BRAKE holds stance by
        # impedance (swing-extension gains, the higher damping), CURRENT_LIMITED lowers the limit
        self.brake_allowed = True
        self.torque_limit_override: float | None = None
        # asked when the FSM enters stance: (t_s, actuator error, velocity) -> lock allowed
        self.lock_guard: Callable[[float, float, float], bool] | None = None
        self._lock_refused = False  # the guard refused this stance's lock
        self.fsm = BrakeStateMachine(c.fsm)
        self._ahead_key: tuple | None = None
        self._ahead: tuple = ([], [], [], [])
        # the FSM as the last plan predicted it per knot: (t, state, stance start, contact)
        self._trace: list[tuple[float, FsmState, float, bool]] = []
        self._last_step_s: float | None = None
        self.velocity_filter = LowPass(c.velocity_filter_cutoff_rad_per_s, c.period_s)
        self.spring_filter = LowPass(c.spring_torque_filter_cutoff_rad_per_s, c.period_s)

    def reset(self) -> None:
        self.fsm.reset()
        self.velocity_filter.initialised = False
        self.spring_filter.initialised = False

    def feedforward(self, state: int, ref: ReferencePoint) -> float:
        """tau_ff of a knot: r (I_a,d th_a,d'' + k_s (th_a,d - th_ext,d)) + tau_fr(th_a,d')."""
        g = self.plan_gains[state]
        ff = self.law_ratio[state] * (g.inertia_d_kg_m2 * ref.actuator[2]
                                      + self.stiffness * (ref.actuator[0] - ref.knee[0]))
        if self.friction is not None and self.friction_uses_desired:
            v = ref.actuator[1]
            if v != 0.0:
                ff += math.copysign(friction_magnitude(abs(v), self.friction), v)
        return ff

    def plan(self, state: FsmState, ref: ReferencePoint, ahead: GridSamples | None = None,
             t_ns: int = 0, gains: tuple[int, float, float] | None = None) -> DeviceLaw:
        """The law from now (knot 0 at ``t_ns``: ``ref`` in ``state``) over the reference's
        samples ``ahead``.  Their FSM states are predicted by a copy of the FSM on the reference
        and its expected ground contact; that part is kept while neither the samples nor the
        FSM change (it is the same for the next periods until the next sample is passed)."""
        law_state = self._law_state(int(state))
        ff0 = self.feedforward(law_state, ref)
        measured_friction = self.friction if (self.friction is not None
                                              and not self.friction_uses_desired) else None
        stiffness, damping = self.law_stiffness, self.law_damping
        if gains is not None:  # the blended gains of the state applied now
            i, k, d = gains
            if k != stiffness[i] or d != damping[i]:
                stiffness = tuple(k if j == i else x for j, x in enumerate(stiffness))
                damping = tuple(d if j == i else x for j, x in enumerate(damping))
        limit = self.torque_limit if self.torque_limit_override is None else \
            min(self.torque_limit, self.torque_limit_override)
        if ahead is None or not ahead.t_s:
            return DeviceLaw(0.0, 0.0, [ref.actuator[0]], [ref.actuator[1]], [ff0],
                             [law_state], stiffness, damping,
                             self.law_spring_gain, self.stiffness, limit,
                             measured_friction)
        fsm = self.fsm
        key = (ahead.first_ns, len(ahead.t_s), ahead.t_s[-1],
               fsm.state, fsm._stance_start_s, fsm._last_contact)
        if key != self._ahead_key:
            self._ahead_key = key
            self._ahead = self._plan_ahead(ahead)
        angle, velocity, ff, states = self._ahead
        if not self.brake_allowed:
            states = [self._law_state(x) for x in states]
        elif self._lock_refused:  # this stance only: the next one may lock again
            first_swing = next((i for i, x in enumerate(states) if x != FsmState.STANCE),
                               len(states))
            states = [int(FsmState.SWING_EXTENSION)] * first_swing + list(states[first_swing:])
        return DeviceLaw((ahead.first_ns - t_ns) * 1e-9, ahead.spacing_ns * 1e-9,
                         [ref.actuator[0], *angle], [ref.actuator[1], *velocity], [ff0, *ff],
                         [law_state, *states], stiffness, damping,
                         self.law_spring_gain, self.stiffness, limit,
                         measured_friction)

    def _law_state(self, state: int) -> int:
        """The state the law carries: stance without the brake (the supervisor's NO_BRAKE, or a
        lock refused for this stance) is held by impedance with the swing-extension gains."""
        if state == FsmState.STANCE and (not self.brake_allowed or self._lock_refused):
            return int(FsmState.SWING_EXTENSION)
        return state

    def _plan_ahead(self, ahead: GridSamples) -> tuple[list[float], list[float], list[float],
                                                        list[int]]:
        fsm = copy.copy(self.fsm)
        period = ahead.cycle_period_s
        ff, states = [], []
        trace = self._trace = []
        for t_i, knee, a, v, acc, prog, contact in zip(
                ahead.t_s, ahead.knee_angle, ahead.actuator_angle, ahead.actuator_velocity,
                ahead.actuator_acceleration, ahead.progress, ahead.contact_expected,
                strict=True):
            st = int(fsm.update(t_i, prog, period, v, contact))
            trace.append((t_i, fsm.state, fsm._stance_start_s, fsm._last_contact))
            g = self.plan_gains[st]
            f = self.law_ratio[st] * (g.inertia_d_kg_m2 * acc + self.stiffness * (a - knee))
            if self.friction is not None and self.friction_uses_desired and v != 0.0:
                f += math.copysign(friction_magnitude(abs(v), self.friction), v)
            ff.append(f)
            states.append(st)
        return ahead.actuator_angle, ahead.actuator_velocity, ff, states

    def resync(self, t_s: float) -> bool:
        """After a stall of the controller: take the FSM as the last plan predicted it for
        ``t_s`` (the device followed that plan meanwhile, the brake included); the update with
        the measured contact then follows.  Without this a heel strike seen late would start the
        stance guard late and keep the brake locked into swing.  True if a knot was taken."""
        snap = None
        for entry in self._trace:
            if entry[0] > t_s:
                break
            snap = entry
        if snap is None:
            return False
        _t, self.fsm.state, self.fsm._stance_start_s, self.fsm._last_contact = snap
        self._ahead_key = None
        return True

    def step(self, t_s: float, meas: Measurement, ref: ReferencePoint, ground_contact: bool,
             ahead: GridSamples | None = None, t_ns: int = 0) -> ControlOutput:
        last, self._last_step_s = self._last_step_s, t_s
        if last is not None and t_s - last > RESYNC_GAP_S:
            self.resync(t_s)
        before = self.fsm.state
        state = self.fsm.update(t_s, ref.progress, ref.cycle_period_s, ref.actuator[1],
                                ground_contact)
        velocity = self.velocity_filter(meas.actuator_velocity)
        spring = self.spring_filter(self.stiffness * (meas.actuator_angle - meas.knee_angle))
        e_a = meas.actuator_angle - ref.actuator[0]
        de_a = velocity - ref.actuator[1]
        e_k = meas.knee_angle - ref.knee[0]
        # a lock at heel strike (from swing) asks the guard; the stance a run starts in does
        # not (the brake already holds there)
        if state != FsmState.STANCE:
            self._lock_refused = False
        elif before in (FsmState.SWING_FLEXION, FsmState.SWING_EXTENSION) \
                and self.brake_allowed \
                and self.lock_guard is not None and not self.lock_guard(t_s, e_a, velocity):
            self._lock_refused = True  # refused far off: impedance holds this stance
        if state == FsmState.STANCE and self.brake_allowed and not self._lock_refused:
            self.blend.hold(e_a)
            law = self.plan(state, ref, ahead, t_ns)
            return ControlOutput(0.0, True, state, 0.0, 0.0, 0.0, 0.0, spring, velocity, e_a,
                                 de_a, e_k, 0.0, False, law, self.tank.energy_j)
        law_state = self._law_state(int(state))
        k, d = self.blend.update(self.law_stiffness[law_state], self.law_damping[law_state],
                                 e_a, de_a)
        law = self.plan(state, ref, ahead, t_ns, (law_state, k, d))
        g = self.gains[FsmState(law_state)]
        # the torque of this period: the device's function at age 0
        lt = evaluate_law(law, law_setpoint(law, 0.0), meas.actuator_angle, velocity, spring)
        total = lt.total
        saturated = abs(total) > law.torque_limit
        if saturated:
            total = math.copysign(law.torque_limit, total)
        # its parts in the thesis's terms, for the logs: u_ci of Eq 6.19 and Eq 6.3's two terms
        u = tracking_input(g.inertia_d_kg_m2, self.stiffness, g.stiffness_d_nm_per_rad,
                           g.damping_d_nm_s_per_rad, ref.actuator, ref.knee[0],
                           meas.actuator_angle, velocity)
        t_imp, t_shape = inertia_shaping(u, self.inertia, g.inertia_d_kg_m2, spring)
        t_fr = lt.total - t_imp - t_shape
        storage = storage_function(self.inertia, self.stiffness, g.stiffness_d_nm_per_rad,
                                   de_a, e_a, e_k)
        return ControlOutput(total, False, state, u, t_imp, t_shape, t_fr, spring, velocity, e_a,
                             de_a, e_k, storage, saturated, law, self.tank.energy_j)
