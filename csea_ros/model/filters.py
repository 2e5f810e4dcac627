"""The first-order low-pass filters of section 6.5 (motor velocity, spring-torque estimate)."""
from __future__ import annotations

import math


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
