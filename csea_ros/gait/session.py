"""The knee's high-level interface as a pure state machine that produces the reference.

What the orthosis's high-level controller (section 2.3) may ask, and what it gets:

* modes IDLE (the standing posture held, brake locked), GAIT (standing, or walking), HOLD (a
  knee angle), TRANSPARENT (zero torque reference at the current angle; the controller's
  impedance set ``transparent`` removes the stiffness) and SINE (bench).  A mode change blends
  the old reference into the new one over ``transition_s`` with a quintic smoothstep w(t):
  r = (1 - w) r_old + w r_new, r' and r'' by the product rule, so angle, velocity,
  acceleration and torque stay continuous;
* in GAIT: walk from standing (optionally N cycles), change the cycle period, stop (land on the
  next heel strike and stand: knee extended, cadence 0, the stance's brake locked), follow the
  person's cadence (:class:`~csea_ros.gait.estimator.CadenceEstimator` on heel strikes) or only
  the commanded one;
* the subject mass and the impedance set, while not walking.

A command that is invalid in the current state is refused with a reason and changes nothing.
Commands take effect at a reference time ``t`` the caller gives (the first sample not yet
published: what is published is never changed) or at a later ``apply_at``.  Deterministic: the
same commands and heel strikes at the same times give the same reference.  Pure numpy, no ROS.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import IntEnum

import numpy as np

from ..model.params import ParameterError
from ..model.reference import (
    HoldTrajectory,
    Reference,
    ReferenceSamples,
    SineTrajectory,
    ZeroTorque,
)
from .estimator import CadenceEstimator, EstimatorParams
from .phase_profile import CadenceProfile, smoothstep
from .reference import GaitShape, PhaseGaitReference


class Mode(IntEnum):
    IDLE = 0
    GAIT = 1
    HOLD = 2
    TRANSPARENT = 3
    SINE = 4


class WalkState(IntEnum):
    STANDING = 0
    STARTING = 1
    WALKING = 2
    STOPPING = 3


@dataclass(frozen=True)
class SessionParams:
    transition_s: float = 1.0  # default blend between modes (s)
    min_cycle_period_s: float = 1.0  # Table 5.1: down to 1 s
    max_cycle_period_s: float = 3.0
    initial_cycle_period_s: float = 1.3  # Table 6.2
    follow_person: bool = True
    transition_cycles: float = 1.0  # a commanded change of cadence takes this many cycles
    toe_off_correction_cycles: float = 0.25  # the swing's correction ramp after a toe off
    impedance_sets: tuple[str, ...] = ('default', 'transparent')
    estimator: EstimatorParams = field(default_factory=EstimatorParams)

    def validate(self) -> SessionParams:
        if not (math.isfinite(self.transition_s) and 0.05 <= self.transition_s <= 10):
            raise ParameterError('high_level.transition_s: must lie in [0.05, 10] s')
        if not (0.5 <= self.min_cycle_period_s < self.max_cycle_period_s <= 10):
            raise ParameterError('high_level: need 0.5 <= min_cycle_period_s < '
                                 'max_cycle_period_s <= 10')
        if not self.min_cycle_period_s <= self.initial_cycle_period_s <= self.max_cycle_period_s:
            raise ParameterError('high_level.initial_cycle_period_s: outside the period range')
        if not (math.isfinite(self.transition_cycles) and 0.2 <= self.transition_cycles <= 5):
            raise ParameterError('high_level.transition_cycles: must lie in [0.2, 5]')
        if not self.impedance_sets or 'default' not in self.impedance_sets:
            raise ParameterError("high_level.impedance_sets: must name 'default'")
        self.estimator.validate()
        return self


class _Static:
    """A non-gait reference (hold, sine) whose time starts at ``t0_s``."""

    def __init__(self, reference: Reference, t0_s: float) -> None:
        self.reference, self.t0_s = reference, t0_s

    def evaluate(self, t: np.ndarray) -> ReferenceSamples:
        r = self.reference.evaluate(t - self.t0_s)
        return ReferenceSamples(t, r.knee, r.torque, r.actuator, r.progress, r.cycle_index,
                                r.cycle_period_s, np.zeros(t.shape, dtype=bool))


@dataclass
class _Entry:
    start_s: float
    blend_s: float
    piece: object  # PhaseGaitReference or _Static
    mode: Mode


def blend(a: ReferenceSamples, b: ReferenceSamples, w: np.ndarray, dw: np.ndarray,
          ddw: np.ndarray) -> ReferenceSamples:
    """(1 - w) a + w b with the product rule for the derivatives (rows 0..2)."""
    def mix(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        d = y - x
        return np.stack([x[0] + w * d[0], x[1] + w * d[1] + dw * d[0],
                         x[2] + w * d[2] + 2.0 * dw * d[1] + ddw * d[0]])
    late = w >= 0.5
    none = np.zeros(w.shape, dtype=bool)
    ca = a.contact if a.contact is not None else none
    cb = b.contact if b.contact is not None else none
    contact: np.ndarray = np.where(late, cb, ca)
    return ReferenceSamples(a.t_s, mix(a.knee, b.knee), mix(a.torque, b.torque),
                            mix(a.actuator, b.actuator), np.where(late, b.progress, a.progress),
                            np.where(late, b.cycle_index, a.cycle_index),
                            b.cycle_period_s if bool(late.reshape(-1)[0]) else a.cycle_period_s,
                            contact)


class Refused(Exception):
    """A command invalid in the current state; the message is the reason."""


class Session:
    def __init__(self, params: SessionParams, shape: GaitShape) -> None:
        self.params = params.validate()
        self.shape = shape
        self.stiffness = shape.stiffness_nm_per_rad
        self.profile = CadenceProfile(0.0, 0.0)
        self.timeline = [_Entry(0.0, 0.0, PhaseGaitReference(shape, self.profile), Mode.GAIT)]
        self.estimator = CadenceEstimator(params.estimator, params.initial_cycle_period_s)
        self.commanded_period_s = params.initial_cycle_period_s
        self.follow = params.follow_person
        self.impedance_set = 'default'
        self.hold_angle_rad = 0.0
        self.sine = (0.0, 0.0)
        self.walk_start_phase = 0.0
        self.steps_goal = 0
        self.stop_end_s: float | None = None  # end of the stop ramp (standing from then on)
        self.start_end_s: float | None = None
        self.walking = False  # a walk is running (start ramp .. stop ramp end)
        self.phase_error = 0.0
        self.heel_strikes = 0
        self.person_phase_at_hs = 0.0
        self.last_refusal = ''
        self.pending: list[tuple[float, str, tuple]] = []  # (apply_at, command, args)
        self.events: list[tuple[float, str]] = []  # (time, what) of executed commands

    # -- what the reference is ----------------------------------------------------------------
    @property
    def mode(self) -> Mode:
        return self.timeline[-1].mode

    def _entry_index(self, t: np.ndarray) -> np.ndarray:
        starts = np.array([e.start_s for e in self.timeline])
        return np.clip(np.searchsorted(starts, t, side='right') - 1, 0, len(self.timeline) - 1)

    def evaluate(self, t_s: np.ndarray | float) -> ReferenceSamples:
        t = np.atleast_1d(np.asarray(t_s, dtype=float))
        idx = self._entry_index(t)
        parts = []
        for i in np.unique(idx):
            e = self.timeline[int(i)]
            tt = t[idx == i]
            r = e.piece.evaluate(tt)  # type: ignore[attr-defined]
            if i > 0 and e.blend_s > 0 and tt[0] < e.start_s + e.blend_s:
                u = np.clip((tt - e.start_s) / e.blend_s, 0.0, 1.0)
                _, w, dw, ddw = smoothstep(u)
                prev = self.timeline[int(i) - 1].piece.evaluate(tt)  # type: ignore
                r = blend(prev, r, w, dw / e.blend_s, ddw / e.blend_s ** 2)
            parts.append(r)
        if len(parts) == 1:
            return parts[0]
        cat = np.concatenate
        return ReferenceSamples(t, cat([p.knee for p in parts], axis=1),
                                cat([p.torque for p in parts], axis=1),
                                cat([p.actuator for p in parts], axis=1),
                                cat([p.progress for p in parts]),
                                cat([p.cycle_index for p in parts]), parts[0].cycle_period_s,
                                cat([p.contact for p in parts]))

    def in_transition(self, t: float) -> bool:
        e = self.timeline[-1]
        return t < e.start_s + e.blend_s or \
            self.walk_state(t) in (WalkState.STARTING, WalkState.STOPPING)

    def walk_state(self, t: float) -> WalkState:
        if self.mode != Mode.GAIT or not self.walking:
            return WalkState.STANDING
        if self.stop_end_s is not None:
            return WalkState.STOPPING
        if self.start_end_s is not None and t < self.start_end_s:
            return WalkState.STARTING
        return WalkState.WALKING

    def phase(self, t: float) -> float:
        return self.profile.state(t)[0]

    def steps_done(self, t: float) -> int:
        if self.mode != Mode.GAIT:
            return 0
        return max(0, int(math.floor(self.phase(t) - self.walk_start_phase + 1e-9)))

    # -- commands -------------------------------------------------------------------------------
    def _check_period(self, period_s: float) -> float:
        p = self.params
        if not (math.isfinite(period_s) and p.min_cycle_period_s <= period_s
                <= p.max_cycle_period_s):
            raise Refused(f'cycle period {period_s!r} s outside [{p.min_cycle_period_s}, '
                          f'{p.max_cycle_period_s}] s')
        return period_s

    def _standing(self, t: float, what: str) -> None:
        if self.mode == Mode.GAIT and self.walking:
            raise Refused(f'{what}: not while walking (stop first)')
        if self.in_transition(t):
            raise Refused(f'{what}: a transition is running until '
                          f'{self.timeline[-1].start_s + self.timeline[-1].blend_s:.3f} s')

    def request(self, t: float, command: str, *args, apply_at: float = 0.0) -> None:
        """Validate ``command`` now and execute it at max(t, apply_at) (queued when later).
        Raises :class:`Refused` with the reason; then nothing changes."""
        try:
            self._validate(t, command, args)
        except Refused as exc:
            self.last_refusal = str(exc)
            raise
        if apply_at > t:
            self.pending.append((apply_at, command, args))
            self.pending.sort(key=lambda p: p[0])
        else:
            self._execute(t, command, args)

    def _validate(self, t: float, command: str, args: tuple) -> None:
        if command == 'walk':
            steps, period, follow = args
            if self.mode != Mode.GAIT:
                raise Refused(f'walk: mode is {self.mode.name}, not GAIT')
            if self.walking:
                raise Refused('walk: already walking')
            if self.in_transition(t):
                raise Refused('walk: a mode transition is running')
            if period:
                self._check_period(period)
            if steps < 0:
                raise Refused('walk: steps must be >= 0')
        elif command == 'stop':
            if self.mode != Mode.GAIT or not self.walking:
                raise Refused('stop: not walking')
            if self.stop_end_s is not None:
                raise Refused('stop: already stopping')
        elif command == 'period':
            period, _follow = args
            if self.mode != Mode.GAIT:
                raise Refused(f'cycle period: mode is {self.mode.name}, not GAIT')
            self._check_period(period)
            if self.stop_end_s is not None:
                raise Refused('cycle period: the walk is stopping')
        elif command == 'mass':
            (mass,) = args
            self._standing(t, 'subject mass')
            if not (math.isfinite(mass) and 20.0 <= mass <= 200.0):
                raise Refused(f'subject mass {mass!r} kg outside [20, 200] kg')
        elif command == 'impedance':
            (name,) = args
            self._standing(t, 'impedance set')
            if name not in self.params.impedance_sets:
                raise Refused(f'impedance set {name!r} unknown (known: '
                              f'{", ".join(self.params.impedance_sets)})')
        elif command == 'mode':
            mode, hold, amp, freq, transition = args
            self._standing(t, 'mode')
            try:
                mode = Mode(mode)
            except ValueError:
                raise Refused(f'mode {mode!r} unknown') from None
            if mode == Mode.HOLD and not (math.isfinite(hold) and abs(hold) <= 1.2):
                raise Refused(f'hold angle {hold!r} rad: |.| must be <= 1.2')
            if mode == Mode.SINE:
                try:
                    SineTrajectory(amp, freq)
                except ValueError as exc:
                    raise Refused(f'sine: {exc}') from None
                if not (0.0 < freq <= 5.0 and abs(amp) <= 1.2):
                    raise Refused('sine: need 0 < frequency <= 5 Hz, |amplitude| <= 1.2 rad')
            if transition and not (math.isfinite(transition) and 0.05 <= transition <= 10):
                raise Refused(f'transition {transition!r} s outside [0.05, 10] s')
        else:
            raise Refused(f'unknown command {command!r}')

    def _execute(self, t: float, command: str, args: tuple) -> None:
        self.events.append((t, command))
        if command == 'walk':
            steps, period, follow = args
            period = period or self.commanded_period_s
            self.commanded_period_s = period
            self.follow = follow
            ramp = self.profile.start(t, 1.0 / period)
            self.walk_start_phase = round(ramp.phase0)
            self.steps_goal = int(steps)
            self.start_end_s = ramp.end_s
            self.stop_end_s = None
            self.walking = True
            self.estimator.reset(period)
        elif command == 'stop':
            self.stop_end_s = self._stop(t)
        elif command == 'period':
            period, follow = args
            self.commanded_period_s = period
            self.follow = follow
            if self.walking:
                self.profile.change(t, 1.0 / period, self.params.transition_cycles * period)
                self.estimator.reset(period)
        elif command == 'mass':
            (mass,) = args
            self.shape = GaitShape(self.shape.gait, mass, self.stiffness,
                                   self.shape.stance_lock_fraction)
            if self.mode in (Mode.GAIT, Mode.IDLE):
                self._switch(t, self.mode, PhaseGaitReference(self.shape, self.profile),
                             self.params.transition_s)
        elif command == 'impedance':
            self.impedance_set = args[0]
        elif command == 'mode':
            mode, hold, amp, freq, transition = args
            mode = Mode(mode)
            blend_s = transition or self.params.transition_s
            here = float(self.evaluate(t).knee[0][0])
            if mode in (Mode.GAIT, Mode.IDLE):
                piece: object = PhaseGaitReference(self.shape, self.profile)
            elif mode == Mode.HOLD:
                self.hold_angle_rad = hold
                piece = _Static(Reference(HoldTrajectory(hold), ZeroTorque(), self.stiffness), t)
            elif mode == Mode.TRANSPARENT:
                self.hold_angle_rad = here
                piece = _Static(Reference(HoldTrajectory(here), ZeroTorque(), self.stiffness), t)
            else:
                self.sine = (amp, freq)
                piece = _Static(Reference(SineTrajectory(amp, freq, here), ZeroTorque(),
                                          self.stiffness), t)
            self._switch(t, mode, piece, blend_s)

    def _switch(self, t: float, mode: Mode, piece: object, blend_s: float) -> None:
        self.timeline = [e for e in self.timeline if e.start_s < t]
        # the blend starts from the piece in force at t (earlier ones are past)
        self.timeline = self.timeline[-1:] + [_Entry(t, blend_s, piece, mode)]

    def _stop(self, t: float) -> float:
        """Start the stop ramp; when following, land where and when the person is predicted
        to land (its next heel strike at least half a cycle ahead), else on the reference's
        own.  Returns the time the knee stands."""
        person = self.estimator.phase(t, self.person_phase_at_hs) if self.follow else None
        phi0 = self.phase(t)
        if person is not None and self.estimator.predicted_s and abs(person - phi0) < 0.5:
            return self.profile.land(t, person, 1.0 / self.estimator.predicted_s).end_s
        return self.profile.stop(t).end_s

    # -- time and the person ----------------------------------------------------------------
    def advance(self, t: float) -> None:
        """Called before the samples from ``t`` on are made: due commands, the end of a walk of
        N cycles, the end of a stop."""
        while self.pending and self.pending[0][0] <= t:
            at, command, args = self.pending.pop(0)
            try:
                self._validate(t, command, args)
                self._execute(max(at, t), command, args)
            except Refused as exc:
                self.last_refusal = f'at {at:.3f} s: {exc}'
        if self.walking and self.start_end_s is not None and t >= self.start_end_s:
            self.start_end_s = None
        if self.walking and self.stop_end_s is None and self.steps_goal > 0 and \
                self.phase(t) >= self.walk_start_phase + self.steps_goal - 0.6:
            self._execute(t, 'stop', ())
        if self.stop_end_s is not None and t >= self.stop_end_s:
            self.walking = False
            self.stop_end_s = None

    def heel_strike(self, t_hs: float, t: float) -> bool:
        """The person's heel strike at ``t_hs``, known at reference time ``t`` (>= t_hs):
        the estimator updates the cadence and, when following, a ramp from ``t`` removes the
        phase error by the end of ``correction_cycles`` (inside the stance, where the locked
        actuator's reference does not move).  Returns whether the reference was corrected."""
        if self.mode != Mode.GAIT or not self.walking or (
                self.start_end_s is not None and t_hs < self.start_end_s):
            return False  # the start ramp's stance is no cycle to measure from
        phi_hs = self.phase(t_hs)
        n = round(phi_hs)
        self.phase_error = phi_hs - n
        self.heel_strikes += 1
        upd = self.estimator.heel_strike(t_hs)
        if upd is None or self.stop_end_s is not None or not self.follow:
            return False
        p = self.params
        period = min(max(upd.predicted_s or self.commanded_period_s, p.min_cycle_period_s),
                     p.max_cycle_period_s)
        self.person_phase_at_hs = float(n)
        d = p.estimator.correction_cycles * period
        target = n + (t + d - t_hs) / period
        self.profile.change(t, 1.0 / period, d, target, min_cadence_fraction=0.3)
        return True

    def toe_off(self, t_to: float, t: float) -> bool:
        """The person's toe off at ``t_to`` (known at ``t``): its phase is the gait data's toe
        off (``GaitShape.toe_off_fraction``) after the last heel strike; the stance lasted
        that fraction of the cycle, which gives a second estimate of the period within the cycle
        (a person who speeds up is seen half a cycle earlier).  A ramp over
        ``toe_off_correction_cycles`` of the swing takes the reference there."""
        if self.mode != Mode.GAIT or not self.walking or not self.follow or \
                self.stop_end_s is not None or self.estimator.last_s is None:
            return False
        frac = self.shape.toe_off_fraction
        stance = t_to - self.estimator.last_s
        p = self.params
        period = stance / frac
        if not p.min_cycle_period_s <= period <= p.max_cycle_period_s:
            return False
        self.estimator.predicted_s = period
        d = p.toe_off_correction_cycles * period
        target = self.person_phase_at_hs + frac + (t + d - t_to) / period
        self.profile.change(t, 1.0 / period, d, target, min_cadence_fraction=0.3)
        return True

    def state(self, t: float) -> dict:
        """The fields of csea_msgs/HighLevelState at reference time ``t``."""
        phi, f, _ = self.profile.state(t)
        walk = self.walk_state(t)
        target = self.profile.cadence_after()
        est = self.estimator.period_s if self.estimator.last_s is not None else None
        return {
            'mode': int(self.mode), 'walk_state': int(walk),
            'in_transition': bool(self.in_transition(t)), 'phase_cycles': phi,
            'cycle_period_s': 1.0 / f if f > 1e-9 else 0.0,
            'target_cycle_period_s': 1.0 / target if target > 1e-9 else 0.0,
            'estimated_cycle_period_s': float(est or 0.0),
            'phase_error_cycles': self.phase_error, 'heel_strikes': self.heel_strikes,
            'steps_done': self.steps_done(t) if self.walking else 0,
            'steps_goal': self.steps_goal, 'follows_person': bool(self.follow),
            'subject_mass_kg': self.shape.subject_mass_kg, 'impedance_set': self.impedance_set,
            'hold_angle_rad': self.hold_angle_rad, 'sine_amplitude_rad': self.sine[0],
            'sine_frequency_hz': self.sine[1], 'last_refusal': self.last_refusal,
        }
