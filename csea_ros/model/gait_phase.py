"""Gait-phase detection from ground contact and the knee's motion (pure, no ROS).

Phases (csea_msgs/GaitPhase): STANCE while the foot is on the ground; after toe-off
SWING_FLEXION while the knee flexes, SWING_EXTENSION once it extends (knee velocity below
``-extension_velocity_rad_per_s``) until the next heel strike.  This is the knee-aware
counterpart of the brake FSM's reference triggers (section 6.3; the thesis warns that triggers on
the reference alone ignore the real knee).

A heel strike is the rising edge of ground contact.  The cycle period is the time between two
heel strikes, accepted only inside [min_cycle_period_s, max_cycle_period_s] (a bounce of the
contact signal does not restart the cycle); the progress is the time since the last heel strike
divided by that period, held just below 1 when a cycle runs long.  Before the first heel strike
the phase is UNKNOWN and the progress 0; a run that starts in contact starts with a heel strike
(as the brake FSM does).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

from .params import ParameterError

_ONE_MINUS = math.nextafter(1.0, 0.0)


class Phase(IntEnum):
    UNKNOWN = 0
    STANCE = 1
    SWING_FLEXION = 2
    SWING_EXTENSION = 3


@dataclass(frozen=True)
class GaitPhaseParams:
    initial_cycle_period_s: float = 1.3  # t_gc of Table 6.2, used until two heel strikes seen
    min_cycle_period_s: float = 0.5
    max_cycle_period_s: float = 10.0
    extension_velocity_rad_per_s: float = 0.05

    def validate(self) -> GaitPhaseParams:
        for name in ('initial_cycle_period_s', 'min_cycle_period_s', 'max_cycle_period_s'):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) \
                    or v <= 0:
                raise ParameterError(f'{name}: must be a finite number > 0, got {v!r}')
        if not self.min_cycle_period_s < self.max_cycle_period_s:
            raise ParameterError('max_cycle_period_s: must exceed min_cycle_period_s')
        if not (self.min_cycle_period_s <= self.initial_cycle_period_s
                <= self.max_cycle_period_s):
            raise ParameterError('initial_cycle_period_s: must lie in [min_cycle_period_s, '
                                 'max_cycle_period_s]')
        v = self.extension_velocity_rad_per_s
        if not (math.isfinite(v) and v >= 0):
            raise ParameterError(f'extension_velocity_rad_per_s: must be >= 0, got {v!r}')
        return self


@dataclass(frozen=True)
class GaitPhaseEstimate:
    phase: Phase
    progress: float  # [0, 1)
    cycle_period_s: float  # 0 until known
    cycle_count: int  # completed cycles (heel strike to heel strike)


class GaitPhaseDetector:
    """Feed one sample per call (time, contact, knee velocity); see the module docstring."""

    def __init__(self, params: GaitPhaseParams) -> None:
        self.params = params.validate()
        self.reset()

    def reset(self) -> None:
        self.phase = Phase.UNKNOWN
        self.cycle_count = 0
        self.cycle_period_s = 0.0
        self._last_contact: bool | None = None
        self._heel_strike_s: float | None = None

    def update(self, t_s: float, contact: bool, knee_velocity: float) -> GaitPhaseEstimate:
        p = self.params
        if not (math.isfinite(t_s) and math.isfinite(knee_velocity)):
            raise ValueError('gait phase detector: non-finite input')
        rising = contact and self._last_contact is not True  # first sample in contact counts
        self._last_contact = contact
        if rising:
            if self._heel_strike_s is None:
                self._heel_strike_s = t_s
            else:
                interval = t_s - self._heel_strike_s
                if interval >= p.min_cycle_period_s:
                    if interval <= p.max_cycle_period_s:
                        self.cycle_period_s = interval
                        self.cycle_count += 1
                    self._heel_strike_s = t_s  # a too-long gap restarts the cycle
        if contact:
            self.phase = Phase.STANCE
        elif self._heel_strike_s is not None or self.phase != Phase.UNKNOWN:
            if self.phase in (Phase.STANCE, Phase.UNKNOWN):
                self.phase = Phase.SWING_FLEXION
            if self.phase == Phase.SWING_FLEXION and \
                    knee_velocity < -p.extension_velocity_rad_per_s:
                self.phase = Phase.SWING_EXTENSION
        progress = 0.0
        if self._heel_strike_s is not None:
            period = self.cycle_period_s or p.initial_cycle_period_s
            progress = min(max(0.0, (t_s - self._heel_strike_s) / period), _ONE_MINUS)
        return GaitPhaseEstimate(self.phase, progress, self.cycle_period_s, self.cycle_count)


def phase_from_progress(progress: float, stance_end_fraction: float,
                        swing_extension_fraction: float) -> Phase:
    """Phase by gait-cycle time (the thesis test bench's 0 / 50 / 75 % triggers, section 7.5)."""
    if not math.isfinite(progress):
        return Phase.UNKNOWN
    if progress < stance_end_fraction:
        return Phase.STANCE
    if progress < swing_extension_fraction:
        return Phase.SWING_FLEXION
    return Phase.SWING_EXTENSION
