"""The safety supervisor: every limit of :class:`~csea_ros.model.params.SafetyParams` checked
every control period, each violation latched with its fault code and reason, the reaction of the
most severe latched fault applied (:mod:`.faults`), and a reset that is refused while a cause
persists.  The controller node runs it on each step; the in-process loop and the fault suite
run the same object.  No ROS, no clock: times are the samples' (s).
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

from ..model.control import RESYNC_GAP_S
from ..model.params import SystemParams
from .faults import REACTION, Fault, Reaction, most_severe, reaction_of
from .oscillation import StanceOscillationDetector
from .thermal import MotorThermal, motor_current_a

KNEE_VELOCITY_WINDOW_S = 0.05  # knee velocity from the angle over this (IMU noise averages out)
STALL_RECOVERY_GRACE_S = 1.5  # after a controller stall: no tracking fault while it recovers


@dataclass
class SupervisorInput:
    """One period's signals (SI, at the gear output and the knee)."""

    t_s: float
    knee_angle: float
    actuator_angle: float
    actuator_velocity: float
    spring_torque: float  # the controller's estimate k_s (theta_a - theta_k), filtered
    torque_command: float  # what the law gives now (N m at the gear output)
    actuator_error: float  # theta_a - theta_a,d
    brake_holding: bool  # the brake is engaged (stance)
    controlling: bool = True  # the law is in force (False while passive: no tracking, no current)


class Supervisor:
    """See the module docstring.  ``latched`` keeps the faults in the order they latched."""

    def __init__(self, params: SystemParams) -> None:
        sp = params.safety
        self.params = sp
        self.enabled = sp.enabled
        period = params.controller.period_s
        self.period_s = period
        load = params.load
        self.knee_range = (load.knee_min_rad + sp.range_margin_rad,
                           load.knee_max_rad - sp.range_margin_rad)
        self.max_actuator_velocity = sp.max_motor_speed_rad_per_s / params.actuator.gear_ratio
        self.lock_tolerance_rad = params.controller.brake_engage_tolerance_rad
        self.lock_max_speed_rad_per_s = params.controller.brake_engage_max_speed_rad_per_s
        self.gear_ratio = params.actuator.gear_ratio
        self.torque_constant = params.motor.torque_constant_nm_per_a
        self.continuous_torque_nm = (sp.motor_continuous_current_a * self.gear_ratio
                                     * self.torque_constant)
        self.thermal = MotorThermal(sp.motor_continuous_current_a, sp.thermal_time_constant_s,
                                    period)
        self.oscillation = StanceOscillationDetector(
            sp.oscillation_amplitude_nm, int(sp.oscillation_half_cycles),
            sp.oscillation_window_s, sp.oscillation_mean_cutoff_hz, period,
            sp.oscillation_filter_hz)
        # the brake's lock position is checked only where the brake's state is the device's
        # (in process and lockstep: the law at age 0); a real-time controller only knows what
        # it commanded, and the device may hold a lock back (its guard) or drop it (a stall)
        self.check_brake_slip = True
        self.latched: dict[Fault, str] = {}
        self.first_latched_s: dict[Fault, float] = {}
        self._present: dict[Fault, str] = {}  # causes seen in the last check
        self._since: dict[Fault, float] = {}  # a debounced cause first seen
        self._knee: deque[tuple[float, float]] = deque()
        self._lock_angle: float | None = None
        self._holding_since: float | None = None
        self._tracking_since: float | None = None
        self.knee_velocity = 0.0
        self.current_a = 0.0
        self._last_t: float | None = None
        self._tracking_grace_until = -math.inf

    # -- the reaction -------------------------------------------------------------------------
    @property
    def reaction(self) -> Reaction:
        return reaction_of(self.latched)

    @property
    def fault_code(self) -> Fault:
        return most_severe(self.latched)

    @property
    def fault_reason(self) -> str:
        f = self.fault_code
        return self.latched.get(f, '')

    @property
    def torque_limit_nm(self) -> float | None:
        """The torque limit of the degraded CURRENT_LIMITED reaction (None: no limit)."""
        if Fault.MOTOR_THERMAL in self.latched:
            return self.continuous_torque_nm
        return None

    def latch(self, fault: Fault, reason: str, t_s: float, persists: bool = True) -> bool:
        """Latch ``fault`` (a cause found outside :meth:`check`: estop, bad or stale input).
        True if it is new.  ``persists``: the cause is still present (a reset is refused)."""
        if persists:
            self._present[fault] = reason
        else:
            self._present.pop(fault, None)
        if fault in self.latched or not self.enabled:
            return False
        self.latched[fault] = reason
        self.first_latched_s[fault] = t_s
        return True

    def clear_cause(self, fault: Fault) -> None:
        """An external cause is gone (the latch stays until a reset)."""
        self._present.pop(fault, None)

    # -- the check ----------------------------------------------------------------------------
    def _debounced(self, fault: Fault, reason: str | None, t_s: float,
                   hold_s: float) -> str | None:
        if reason is None:
            self._since.pop(fault, None)
            return None
        start = self._since.setdefault(fault, t_s)
        return reason if t_s - start >= hold_s - 1e-12 else None

    def check(self, x: SupervisorInput) -> Reaction:
        """Every limit on one period's signals; new violations latch.  Returns the reaction."""
        sp = self.params
        t = x.t_s
        if self._last_t is not None and t - self._last_t > RESYNC_GAP_S:
            # the controller stalled: what was timed across the gap starts again (the brake's
            # lock position, the tracking timer, the knee-velocity window, the debounces)
            self._holding_since = self._lock_angle = self._tracking_since = None
            self._since.clear()
            self._knee.clear()
            # the device blends the law back in from its fallback: the error that the stall
            # left is not a tracking fault while it does (issue 9's recovery, about 1 s)
            self._tracking_grace_until = t + STALL_RECOVERY_GRACE_S
        self._last_t = t
        values = (x.knee_angle, x.actuator_angle, x.actuator_velocity, x.spring_torque,
                  x.torque_command, x.actuator_error)
        present: dict[Fault, str] = {f: r for f, r in self._present.items()
                                     if f in (Fault.ESTOP, Fault.BAD_INPUT, Fault.STALE_STATE,
                                              Fault.STALE_REFERENCE)}
        if not all(math.isfinite(v) for v in values):
            present[Fault.BAD_INPUT] = 'a non-finite signal reached the supervisor'
            self._present = present
            self._latch_new(present, t)
            return self.reaction
        debounce = sp.limit_debounce_s
        lo, hi = self.knee_range
        r = None
        if not lo <= x.knee_angle <= hi:
            r = (f'knee at {math.degrees(x.knee_angle):.1f} deg, outside '
                 f'[{math.degrees(lo):.1f}, {math.degrees(hi):.1f}] deg')
        self._put(present, Fault.RANGE_OF_MOTION, self._debounced(Fault.RANGE_OF_MOTION, r, t,
                                                                   debounce))
        self.knee_velocity = self._knee_velocity(t, x.knee_angle)
        r = None
        if abs(self.knee_velocity) > sp.max_knee_velocity_rad_per_s:
            r = (f'knee velocity {self.knee_velocity:.2f} rad/s over '
                 f'{sp.max_knee_velocity_rad_per_s:g} rad/s')
        self._put(present, Fault.KNEE_VELOCITY, self._debounced(Fault.KNEE_VELOCITY, r, t,
                                                                 debounce))
        r = None
        if abs(x.actuator_velocity) > self.max_actuator_velocity:
            r = (f'actuator velocity {x.actuator_velocity:.2f} rad/s over '
                 f'{self.max_actuator_velocity:.2f} rad/s (motor '
                 f'{sp.max_motor_speed_rad_per_s:g} rad/s / i_G)')
        self._put(present, Fault.ACTUATOR_VELOCITY,
                  self._debounced(Fault.ACTUATOR_VELOCITY, r, t, debounce))
        r = None
        if abs(x.spring_torque) > sp.spring_allowable_torque_nm:
            r = (f'spring torque {x.spring_torque:.1f} N m over tau_s,a = '
                 f'{sp.spring_allowable_torque_nm:g} N m')
        self._put(present, Fault.SPRING_OVERLOAD,
                  self._debounced(Fault.SPRING_OVERLOAD, r, t, debounce))
        self.current_a = motor_current_a(
            x.torque_command if x.controlling and not x.brake_holding else 0.0,
            self.gear_ratio, self.torque_constant)
        if abs(self.current_a) > sp.motor_peak_current_a:
            present[Fault.MOTOR_CURRENT] = (f'motor current {self.current_a:.2f} A over '
                                            f'{sp.motor_peak_current_a:g} A')
        h = self.thermal.update(self.current_a)
        if h >= 1.0 or (Fault.MOTOR_THERMAL in self.latched and h > sp.thermal_reset_level):
            present[Fault.MOTOR_THERMAL] = (f'I2t at {h:.2f} of the continuous rating '
                                            f'({sp.motor_continuous_current_a:g} A)')
        if x.brake_holding:
            self._tracking_since = None
            # the device locks only near its setpoint and slow (its guard, device_law.py): the
            # lock counts from the first such period, its position after the brake settled
            if self._holding_since is None and \
                    abs(x.actuator_error) <= self.lock_tolerance_rad and \
                    abs(x.actuator_velocity) <= self.lock_max_speed_rad_per_s:
                self._holding_since, self._lock_angle = t, None
            if self._holding_since is not None and self._lock_angle is None and \
                    t - self._holding_since >= sp.brake_settle_s:
                self._lock_angle = x.actuator_angle
            if self.check_brake_slip and self._lock_angle is not None and \
                    abs(x.actuator_angle - self._lock_angle) > sp.brake_slip_rad:
                present[Fault.BRAKE_SLIP] = (
                    f'actuator moved {math.degrees(x.actuator_angle - self._lock_angle):.2f} '
                    f'deg while the brake holds')
        else:
            self._holding_since, self._lock_angle = None, None
            if x.controlling and t >= self._tracking_grace_until and \
                    abs(x.actuator_error) > sp.max_tracking_error_rad:
                if self._tracking_since is None:
                    self._tracking_since = t
                if t - self._tracking_since >= sp.tracking_error_time_s - 1e-12:
                    present[Fault.TRACKING_ERROR] = (
                        f'actuator error {math.degrees(x.actuator_error):.1f} deg over '
                        f'{math.degrees(sp.max_tracking_error_rad):.1f} deg for '
                        f'{sp.tracking_error_time_s:g} s')
            else:
                self._tracking_since = None
        if self.oscillation.update(t, x.spring_torque, x.brake_holding):
            present[Fault.OSCILLATION_IN_STANCE] = (
                f'spring torque oscillating (>= {int(sp.oscillation_half_cycles)} swings of '
                f'+-{sp.oscillation_amplitude_nm:g} N m in {sp.oscillation_window_s:g} s) '
                f'while the brake holds')
        self._present = present
        self._latch_new(present, t)
        return self.reaction

    def check_brake_lock(self, t_s: float, actuator_error: float,
                         actuator_velocity: float) -> bool:
        """A lock the FSM commands now: False (and BRAKE_REFUSED latched) when it would catch
        the actuator far off or fast."""
        sp = self.params
        if abs(actuator_error) > sp.brake_refuse_error_rad or \
                abs(actuator_velocity) > sp.brake_refuse_speed_rad_per_s:
            self.latch(Fault.BRAKE_REFUSED,
                       f'lock refused: actuator {math.degrees(actuator_error):.1f} deg off, '
                       f'{actuator_velocity:.2f} rad/s', t_s, persists=False)
            return False
        return True

    def _put(self, present: dict[Fault, str], fault: Fault, reason: str | None) -> None:
        if reason is not None:
            present[fault] = reason

    def _latch_new(self, present: dict[Fault, str], t_s: float) -> None:
        if not self.enabled:
            return
        for f, r in present.items():
            if f not in self.latched:
                self.latched[f] = r
                self.first_latched_s[f] = t_s

    def _knee_velocity(self, t_s: float, knee: float) -> float:
        q = self._knee
        q.append((t_s, knee))
        while len(q) > 2 and q[1][0] <= t_s - KNEE_VELOCITY_WINDOW_S:
            q.popleft()
        t0, k0 = q[0]
        return (knee - k0) / (t_s - t0) if t_s > t0 else 0.0

    # -- the reset ----------------------------------------------------------------------------
    def persisting(self) -> dict[Fault, str]:
        """Latched faults whose cause is still present (the last check's)."""
        return {f: self._present[f] for f in self.latched if f in self._present}

    def reset(self) -> tuple[bool, str]:
        """Clear every latch, unless a cause persists (then nothing changes)."""
        if not self.latched:
            return True, 'no fault latched'
        still = self.persisting()
        if still:
            return False, 'refused: ' + '; '.join(f'{f.name.lower()}: {r}'
                                                  for f, r in still.items())
        cleared = ', '.join(f.name.lower() for f in self.latched)
        self.latched.clear()
        self.first_latched_s.clear()
        self._since.clear()
        self._tracking_since = None
        self.oscillation.reset()
        return True, f'cleared: {cleared}'


__all__ = ['REACTION', 'Fault', 'Reaction', 'Supervisor', 'SupervisorInput']
