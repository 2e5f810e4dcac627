"""The motor winding's I2t model: a first-order thermal model normalised to the continuous rating.

    dh/dt = ((I / I_c)^2 - h) / tau_w

h is the winding's temperature rise over ambient relative to its rise at the continuous current
I_c (h = 1: the continuous rating, the thermal limit of continuous operation), tau_w the
winding's thermal time constant.  This is the model behind a drive's I2t current limit (the
EPOS limits to the continuous current once it is reached); we compute it ourselves because the
EPOS gives no feedback when it limits (thesis section 7.5).  Exact discretisation for a current
held over each period.
"""
from __future__ import annotations

import math
from dataclasses import dataclass


def motor_current_a(torque_output_nm: float, gear_ratio: float,
                    torque_constant_nm_per_a: float) -> float:
    """I = tau_m / k_tau with tau_m = tau_a / i_G (Eq 4.14 without the viscous term: the
    current the drive must deliver for the commanded output torque)."""
    return torque_output_nm / (gear_ratio * torque_constant_nm_per_a)


@dataclass
class MotorThermal:
    continuous_current_a: float
    time_constant_s: float
    period_s: float
    load: float = 0.0  # h

    def __post_init__(self) -> None:
        self._decay = math.exp(-self.period_s / self.time_constant_s)

    def update(self, current_a: float) -> float:
        """Advance one period with ``current_a`` held; returns h."""
        drive = (current_a / self.continuous_current_a) ** 2
        self.load = drive + (self.load - drive) * self._decay
        return self.load
