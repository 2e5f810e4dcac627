"""Gait event detectors (heel strike, toe off), selectable by name, pure numpy.

Each detector is fed one sample per call and returns the events it recognised in it.  An event
carries the time the detector attributes it to (``t_s``, e.g. the start of a debounced contact)
and the time it was recognised (``detected_s``); the difference is the detector's latency, which
the estimator does not have to wait out again.

* ``contact``: vertical ground reaction force with hysteresis (on above ``on_threshold_n``,
  off below ``off_threshold_n``) and debounce (a change must persist ``debounce_s``); a foot
  switch is a force of 0 or 1 with thresholds in between.
* ``kinematic``: no foot sensor: the knee angle (IMU) and its rate (the IMU's shank rate, low-
  passed).  Toe off = the knee flexing through ``toe_off_angle_rad`` after stance; heel strike =
  after a swing flexion of at least ``min_swing_flexion_rad``, the knee extending below
  ``heel_strike_angle_rad`` and its extension velocity falling to zero.
* ``reference``: the thesis's reference triggers (section 6.3): the reference's own expected
  contact.  It follows the clock, not the person: the baseline.
* ``time``: heel strikes every ``period_s`` from the first contact: the clock alone.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

from ..model.filters import LowPass
from ..model.params import ParameterError


class EventKind(Enum):
    HEEL_STRIKE = 'heel_strike'
    TOE_OFF = 'toe_off'


@dataclass(frozen=True)
class GaitEvent:
    kind: EventKind
    t_s: float  # the time attributed to the event
    detected_s: float  # the time it was recognised


@dataclass(frozen=True)
class GaitSample:
    """What a detector may use; a field a detector does not need may be NaN."""

    t_s: float
    vertical_force_n: float = math.nan
    knee_angle_rad: float = math.nan
    knee_velocity_rad_per_s: float = math.nan
    reference_contact: bool = False


DETECTORS = ('contact', 'kinematic', 'reference', 'time')


@dataclass(frozen=True)
class DetectorParams:
    kind: str = 'contact'
    on_threshold_n: float = 40.0  # contact: heel strike above (N)
    off_threshold_n: float = 20.0  # contact: toe off below (N)
    debounce_s: float = 0.01
    toe_off_angle_rad: float = 0.45  # kinematic: 26 deg, the knee flexes through it at ~62 %
    min_swing_flexion_rad: float = 0.7  # kinematic: a swing peaks above 40 deg (data: 60 deg)
    heel_strike_angle_rad: float = 0.25  # kinematic: 14 deg
    velocity_filter_rad_per_s: float = 60.0  # kinematic: low-pass of the knee rate
    period_s: float = 1.3  # time: the clock's cycle period

    def validate(self) -> DetectorParams:
        if self.kind not in DETECTORS:
            raise ParameterError(f'detector.kind: one of {", ".join(DETECTORS)}, got '
                                 f'{self.kind!r}')
        for name in ('on_threshold_n', 'off_threshold_n', 'toe_off_angle_rad',
                     'min_swing_flexion_rad', 'heel_strike_angle_rad',
                     'velocity_filter_rad_per_s', 'period_s'):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) \
                    or v <= 0:
                raise ParameterError(f'detector.{name}: must be a finite number > 0, got {v!r}')
        if not (math.isfinite(self.debounce_s) and 0.0 <= self.debounce_s <= 0.2):
            raise ParameterError('detector.debounce_s: must lie in [0, 0.2] s')
        if not self.off_threshold_n < self.on_threshold_n:
            raise ParameterError('detector.off_threshold_n: must be below on_threshold_n '
                                 '(hysteresis)')
        if not self.heel_strike_angle_rad < self.toe_off_angle_rad < self.min_swing_flexion_rad:
            raise ParameterError('detector: need heel_strike_angle_rad < toe_off_angle_rad < '
                                 'min_swing_flexion_rad')
        return self


class ContactDetector:
    """Hysteresis and debounce on the vertical force."""

    def __init__(self, p: DetectorParams) -> None:
        self.p = p
        self.contact: bool | None = None
        self._since: float | None = None  # start of a candidate change

    def update(self, s: GaitSample) -> list[GaitEvent]:
        f = s.vertical_force_n
        if not math.isfinite(f):
            raise ValueError('contact detector: the vertical force must be finite')
        if self.contact is None:  # the first sample sets the state, no event
            self.contact = f > self.p.on_threshold_n
            return []
        wants = (f > self.p.on_threshold_n) if not self.contact else \
            not (f < self.p.off_threshold_n)
        if wants == self.contact:
            self._since = None
            return []
        if self._since is None:
            self._since = s.t_s
        if s.t_s - self._since + 1e-12 < self.p.debounce_s:
            return []
        self.contact = wants
        t0, self._since = self._since, None
        return [GaitEvent(EventKind.HEEL_STRIKE if wants else EventKind.TOE_OFF, t0, s.t_s)]


class KinematicDetector:
    """Knee angle and filtered rate (see the module docstring)."""

    def __init__(self, p: DetectorParams, period_s: float = 0.001) -> None:
        self.p = p
        self.filter = LowPass(p.velocity_filter_rad_per_s, period_s)
        self.state = 'stance'  # stance -> swing (flexing) -> extending -> stance
        self.peak = 0.0
        self._last_t: float | None = None

    def update(self, s: GaitSample) -> list[GaitEvent]:
        th, w = s.knee_angle_rad, s.knee_velocity_rad_per_s
        if not (math.isfinite(th) and math.isfinite(w)):
            raise ValueError('kinematic detector: knee angle and rate must be finite')
        w = self.filter(w)
        p = self.p
        if self.state == 'stance' and th > p.toe_off_angle_rad and w > 0.0:
            self.state, self.peak = 'swing', th
            return [GaitEvent(EventKind.TOE_OFF, s.t_s, s.t_s)]
        if self.state == 'swing':
            self.peak = max(self.peak, th)
            if self.peak > p.min_swing_flexion_rad and w < 0.0:
                self.state = 'extending'
        elif self.state == 'extending' and th < p.heel_strike_angle_rad and w >= 0.0:
            self.state = 'stance'
            return [GaitEvent(EventKind.HEEL_STRIKE, s.t_s, s.t_s)]
        return []


class ReferenceDetector:
    """The reference's own expected contact (the thesis's reference triggers)."""

    def __init__(self, p: DetectorParams) -> None:
        self.last: bool | None = None

    def update(self, s: GaitSample) -> list[GaitEvent]:
        c = bool(s.reference_contact)
        out: list[GaitEvent] = []
        if self.last is not None and c != self.last:
            out.append(GaitEvent(EventKind.HEEL_STRIKE if c else EventKind.TOE_OFF, s.t_s,
                                 s.t_s))
        self.last = c
        return out


class TimeDetector:
    """A heel strike every ``period_s`` from the first sample in contact."""

    def __init__(self, p: DetectorParams) -> None:
        self.p = p
        self.next_s: float | None = None

    def update(self, s: GaitSample) -> list[GaitEvent]:
        if self.next_s is None:
            if (math.isfinite(s.vertical_force_n) and s.vertical_force_n > self.p.on_threshold_n) \
                    or s.reference_contact:
                self.next_s = s.t_s + self.p.period_s
                return [GaitEvent(EventKind.HEEL_STRIKE, s.t_s, s.t_s)]
            return []
        if s.t_s >= self.next_s:
            t0 = self.next_s
            self.next_s += self.p.period_s
            return [GaitEvent(EventKind.HEEL_STRIKE, t0, s.t_s)]
        return []


def make_detector(p: DetectorParams, period_s: float = 0.001):
    """The detector ``p.kind`` names (``period_s``: the sample period, for the rate filter)."""
    p.validate()
    if p.kind == 'contact':
        return ContactDetector(p)
    if p.kind == 'kinematic':
        return KinematicDetector(p, period_s)
    if p.kind == 'reference':
        return ReferenceDetector(p)
    return TimeDetector(p)


class EventContact:
    """The contact state a detector's events imply (True from a heel strike to the next toe
    off): what a consumer of a foot-switch-like signal (the gait_phase node, the brake FSM's
    heel-strike trigger) can use, whichever detector made it."""

    def __init__(self, p: DetectorParams, period_s: float = 0.001,
                 initial: bool = False) -> None:
        self.detector = make_detector(p, period_s)
        self.contact = initial

    def update(self, s: GaitSample) -> bool:
        for e in self.detector.update(s):
            self.contact = e.kind == EventKind.HEEL_STRIKE
        return self.contact
