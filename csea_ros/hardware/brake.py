"""Brake driver: the KEB COMBINORM 02.02.120 switched by an EPOS digital output.

Facts (``docs/hardware.md``, "The brake: energised = locked"; thesis section 5.4):

- KEB documents COMBINORM as open-circuit operated: torque builds up when the coil is ENERGISED
  and drops when it is switched off.  Output ON = MOSFET on = coil energised = brake ENGAGED
  (actuator locked).  Losing 24 V or the drive output RELEASES the brake: it is NOT fail-safe
  (a spring-applied brake such as KEB COMBISTOP would be).
- 0.75 N m at the motor shaft (x i_G at the output), 6 W, coil about 96 ohm, RFP50N06 MOSFET.
- Torque rise modelled as a first-order delay (thesis Eq 5.1); the datasheet t_12 of the
  02.02.120 is not public, so ``engage_delay_s`` is a parameter.
- EPOS 0x2078 sub 1: bits 15..12 = general-purpose outputs A..D; sub 2 mask.

Safe-state policy (``safe_state_policy``):

- ``'release'`` (default): the safe state is the state the hardware falls into anyway when power
  or the drive fails, so software and hardware failures end in the same, tested state, and no
  coil power is needed.  Cost: with zero motor current the knee is free; a subject loading the
  leg in stance gets no support from the actuator (only the spring against a free motor).
- ``'engage'``: the actuator is locked, the spring carries the load as in stance (section 6.3),
  useful on a wearable in stance.  Cost: it only holds while 24 V and the output stay up (it
  releases on power loss anyway), it burns 6 W, and a locked brake cannot damp oscillations
  brought in from outside (the thesis's own warning), e.g. the test-bench pendulum keeps
  swinging on the spring.

Commanded vs confirmed: ``commanded_engaged`` is what we asked for; ``output_confirmed`` is True
when the drive's reported output word (TPDO2 read-back or SDO) shows the output in the commanded
state, None when no read-back is available.  ``holding`` additionally waits ``engage_delay_s``
after confirmation.  None of this senses the brake torque itself.
"""

from __future__ import annotations

import enum
import time
from collections.abc import Callable

from csea_ros.hardware.interfaces import DigitalOutputPort

#: Output letter -> bit in 0x2078 sub 1 (docs/hardware.md: bits 15..12 = outputs A..D).
OUTPUT_BITS: dict[str, int] = {'A': 15, 'B': 14, 'C': 13, 'D': 12}


class SafeStatePolicy(enum.Enum):
    """What the brake does in the safe state."""

    RELEASE = 'release'
    ENGAGE = 'engage'


class BrakeDriver:
    """Commands the brake through a :class:`~.interfaces.DigitalOutputPort` (the EPOS driver).

    Args:
        port: the drive's digital outputs (an :class:`~.epos.EposDriver`).
        output: EPOS output letter the brake MOSFET is wired to ('A'..'D').
        safe_state_policy: 'release' (default) or 'engage', see the module docstring.
        engage_delay_s: time after a confirmed engage before ``holding`` is True.
        register_safe_state_hook: if the port has ``add_safe_state_hook`` (EposDriver), register
            :meth:`apply_safe_state` so the driver's safe state applies the brake policy.
        clock: monotonic clock, injectable for tests.
    """

    def __init__(
        self,
        port: DigitalOutputPort,
        output: str = 'A',
        safe_state_policy: str | SafeStatePolicy = SafeStatePolicy.RELEASE,
        engage_delay_s: float = 0.02,
        register_safe_state_hook: bool = True,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        if output not in OUTPUT_BITS:
            raise ValueError(f'output must be one of {sorted(OUTPUT_BITS)}, got {output!r}')
        try:
            self.policy = SafeStatePolicy(safe_state_policy)
        except ValueError:
            raise ValueError(
                f"safe_state_policy must be 'release' or 'engage', got {safe_state_policy!r}"
            ) from None
        if not engage_delay_s >= 0:
            raise ValueError(f'engage_delay_s must be >= 0, got {engage_delay_s!r}')
        self.port = port
        self.output = output
        self.mask = 1 << OUTPUT_BITS[output]
        self.engage_delay_s = float(engage_delay_s)
        self._clock = clock
        self._commanded: bool | None = None
        self._commanded_at_s: float | None = None
        self._confirmed_at_s: float | None = None
        if register_safe_state_hook and hasattr(port, 'add_safe_state_hook'):
            port.add_safe_state_hook(self.apply_safe_state)

    # ------------------------------------------------------------------ commands
    def command(self, engaged: bool) -> None:
        """Engage (energise, lock) or release (de-energise) the brake."""
        if self._commanded is not engaged:
            self._commanded_at_s = self._clock()
            self._confirmed_at_s = None
        self._commanded = bool(engaged)
        self.port.set_digital_outputs(self.mask if engaged else 0, self.mask)

    def engage(self) -> None:
        self.command(True)

    def release(self) -> None:
        self.command(False)

    def apply_safe_state(self) -> None:
        """Apply the configured safe-state policy (called from the drive's safe state)."""
        self.command(self.policy is SafeStatePolicy.ENGAGE)

    # ------------------------------------------------------------------ state
    @property
    def commanded_engaged(self) -> bool | None:
        """Last command (None before the first)."""
        return self._commanded

    @property
    def output_confirmed(self) -> bool | None:
        """True when the drive reports the output in the commanded state, False when it reports
        the opposite, None without read-back or command."""
        readback = self.port.digital_outputs_readback()
        if readback is None or self._commanded is None:
            return None
        ok = bool(readback & self.mask) is self._commanded
        if ok and self._confirmed_at_s is None:
            self._confirmed_at_s = self._clock()
        return ok

    @property
    def reported_engaged(self) -> bool | None:
        """Output state as the drive reports it (energised = engaged), None if unknown."""
        readback = self.port.digital_outputs_readback()
        return None if readback is None else bool(readback & self.mask)

    @property
    def holding(self) -> bool:
        """Engaged, confirmed, and ``engage_delay_s`` elapsed since the confirmation."""
        if not self._commanded or not self.output_confirmed:
            return False
        assert self._confirmed_at_s is not None
        return self._clock() - self._confirmed_at_s >= self.engage_delay_s
