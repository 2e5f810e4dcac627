"""Detect an oscillation brought in from outside while the brake holds (thesis section 7.5).

A locked actuator cannot damp the leg: an oscillation of the knee on the spring (the bench's
pendulum rings at sqrt(k_s / I_p) / 2 pi, about 3.6 Hz) keeps going.  The spring torque is
smoothed (two first-order low-passes at ``filter_hz``: the IMU's noise, 13 N m rms on the raw
estimate of the thesis's robustness case, would count otherwise) and compared with its slow mean
(a first-order low-pass at ``mean_cutoff_hz``); a swing beyond +-amplitude on alternate sides
counts a half cycle (hysteresis: noise inside the band counts nothing); enough half cycles
within the window while the brake holds is an oscillation.  A stance of the gait loads the
spring once (one hump, at most two half cycles), so it never counts as one.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field


@dataclass
class StanceOscillationDetector:
    amplitude_nm: float
    half_cycles: int
    window_s: float
    mean_cutoff_hz: float
    period_s: float
    filter_hz: float = 8.0
    _mean: float | None = None
    _smooth: list[float] | None = None
    _side: int = 0
    _flips: deque = field(default_factory=deque)

    def __post_init__(self) -> None:
        self._alpha = 1.0 - math.exp(-2.0 * math.pi * self.mean_cutoff_hz * self.period_s)
        self._beta = 1.0 - math.exp(-2.0 * math.pi * self.filter_hz * self.period_s)

    def reset(self) -> None:
        self._mean, self._side, self._smooth = None, 0, None
        self._flips.clear()

    def update(self, t_s: float, spring_torque_nm: float, brake_holding: bool) -> bool:
        """One period; True while an oscillation is seen (the brake holding)."""
        if not brake_holding:
            self.reset()
            return False
        sm = self._smooth
        if sm is None or self._mean is None:
            sm = self._smooth = [spring_torque_nm, spring_torque_nm]
            self._mean = spring_torque_nm
        sm[0] += self._beta * (spring_torque_nm - sm[0])
        sm[1] += self._beta * (sm[0] - sm[1])
        self._mean += self._alpha * (sm[1] - self._mean)
        dev = sm[1] - self._mean
        side = 1 if dev > self.amplitude_nm else (-1 if dev < -self.amplitude_nm else 0)
        if side and side != self._side:
            if self._side:
                self._flips.append(t_s)
            self._side = side
        while self._flips and self._flips[0] < t_s - self.window_s:
            self._flips.popleft()
        return len(self._flips) >= self.half_cycles
