"""Runtime passivity of the switching, time-varying impedance law: an energy tank over its
gains, and the blend of the gains at an FSM switch.

Eq 6.25 proves the impedance law passive for constant gains with d_d > 0; the FSM of section 6.3
and runtime gain changes make it time-varying, and a stiffness raised while the actuator is off
its setpoint injects 1/2 (K_new - K_old) e_a^2 of energy that no damping paid for.  After
Hannaford & Ryu (2002, passivity observer) and Franken et al. (2011, energy tanks for
time-varying impedance): the tank collects what the virtual damper dissipates (D e_a'^2 per
second, and the energy a stiffness decrease releases), up to ``max_j``; a stiffness increase is
paid from it, and limited to what the tank holds above ``min_j``.  The stiffness then reaches
its target as the error shrinks or the tank refills.  K and D are the law's (r k_d and r d_d of
:mod:`~csea_ros.model.device_law`, as the actuator sees them).

The blend: at a switch the gains move towards the new state's at most (largest gain) T /
``blend_s`` per period, so a switch gives no torque step (``blend_s`` 0: at once, as the
thesis).  While the brake holds the virtual spring is off (u = 0, Eq 6.34); at the release the
stiffness rises from zero (paid from the tank), the damping applies at once (it only
dissipates).
"""
from __future__ import annotations

from dataclasses import dataclass


@dataclass
class EnergyTank:
    energy_j: float
    max_j: float
    min_j: float
    injected_j: float = 0.0  # energy paid for stiffness increases so far
    limited: int = 0  # periods in which a stiffness increase was cut

    def dissipate(self, damping: float, velocity_error: float, period_s: float) -> None:
        """What the virtual damper dissipated this period flows into the tank."""
        self.energy_j = min(self.max_j, self.energy_j
                            + damping * velocity_error * velocity_error * period_s)

    def change_stiffness(self, old: float, new: float, error: float) -> float:
        """The stiffness the tank allows on the way from ``old`` to ``new`` at error ``error``."""
        cost = 0.5 * (new - old) * error * error
        if cost <= 0.0:  # a decrease releases its energy into the tank
            self.energy_j = min(self.max_j, self.energy_j - cost)
            return new
        budget = self.energy_j - self.min_j
        if cost > budget:
            self.limited += 1
            new = old + (2.0 * max(budget, 0.0) / (error * error))
            cost = max(budget, 0.0)
        self.energy_j -= cost
        self.injected_j += cost
        return new


@dataclass
class GainBlend:
    """The law's stiffness and damping applied now (see the module docstring)."""

    blend_s: float
    period_s: float
    gain_scale: float  # the largest K (or D) of the law's tables: the blend's full step
    damping_scale: float
    tank: EnergyTank
    stiffness: float | None = None  # None: nothing applied yet (the first step takes the target)
    damping: float | None = None

    def hold(self, error: float) -> None:
        """The brake holds: the virtual spring and damper are off (the spring's energy at
        ``error`` returns to the tank)."""
        if self.stiffness:
            self.tank.change_stiffness(self.stiffness, 0.0, error)
        self.stiffness, self.damping = 0.0, 0.0

    def update(self, stiffness: float, damping: float, error: float,
               velocity_error: float) -> tuple[float, float]:
        """Move towards (stiffness, damping) for this period; returns the gains to apply."""
        if self.stiffness is None or self.damping is None:
            self.stiffness, self.damping = stiffness, damping
        else:
            k, d = stiffness, damping
            if self.blend_s > 0.0:
                dk = self.gain_scale * self.period_s / self.blend_s
                k = min(max(k, self.stiffness - dk), self.stiffness + dk)
                if self.damping > 0.0:  # from the brake the damping applies at once
                    dd = self.damping_scale * self.period_s / self.blend_s
                    d = min(max(d, self.damping - dd), self.damping + dd)
            self.stiffness = self.tank.change_stiffness(self.stiffness, k, error)
            self.damping = d
        self.tank.dissipate(self.damping, velocity_error, self.period_s)
        return self.stiffness, self.damping
