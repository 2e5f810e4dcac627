"""Protocols shared by the hardware drivers and their simulated counterparts.

Pure typing, no behaviour.  ``Shaft`` is what the simulated EPOS drives (the plant model in
``csea_ros/model`` provides an adapter; the tests use a rigid inertia from
``test/hardware/conftest.py``).  ``DigitalOutputPort`` is what the brake driver needs from a
drive (the EPOS digital outputs 0x2078, ``docs/hardware.md``).
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable


@runtime_checkable
class Shaft(Protocol):
    """Mechanics behind the simulated drive, seen from the gear output."""

    def advance(self, output_torque_nm: float, brake_engaged: bool, dt_s: float) -> None:
        """Integrate the mechanics over ``dt_s`` with the motor torque at the gear output."""
        ...

    @property
    def actuator_angle_rad(self) -> float:
        """Actuator angle at the gear output (rad)."""
        ...

    @property
    def actuator_velocity_rad_s(self) -> float:
        """Actuator velocity at the gear output (rad/s)."""
        ...

    @property
    def knee_angle_rad(self) -> float:
        """Knee (spring output) angle (rad); the simulated IMU may stream it."""
        ...


@runtime_checkable
class DigitalOutputPort(Protocol):
    """Digital outputs of a drive (EPOS 0x2078: state bits 15..12 = outputs A..D)."""

    def set_digital_outputs(self, state_bits: int, mask_bits: int) -> None:
        """Set the bits of ``mask_bits`` to their value in ``state_bits``; others unchanged."""
        ...

    def digital_outputs_readback(self) -> int | None:
        """Output state last reported by the drive, or None when not (yet) known."""
        ...
