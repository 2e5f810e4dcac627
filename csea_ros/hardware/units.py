"""Unit conversion between EPOS drive units and SI units at the gear output.

This module is the ONE place where drive units (quadcounts, motor rpm, milliampere) are turned
into SI quantities at the harmonic-drive output (rad, rad/s, N m) and back.  The real driver
(:mod:`csea_ros.hardware.epos`) and the simulated drive (:mod:`csea_ros.hardware.sim_epos`) both
use it, so a scaling error cannot hide between them.

Sources (see ``docs/hardware.md``):

- position actual 0x6064 is in quadcounts = 4 x encoder lines per motor turn; the MR Type L
  encoder gives "4000 counts per turn in quadrature" = 1000 lines (thesis section 5.4);
- velocity actual 0x606C is in motor rpm;
- current setpoint 0x2030 and current actual 0x6078 are in mA;
- torque constant k_tau = 0.0369 N m/A (thesis Table 4.6);
- gear ratio i_G = 160 on the laboratory specimen, 100 proposed for the orthosis, 74 in the
  thesis simulation (thesis section 5.4, Table 6.2);
- current limits: the thesis (section 5.4) gives 12.8 N m continuous output torque for the EC45
  flat with i_G = 100, i.e. 0.128 N m at the motor = 3.47 A continuous.  The EPOS default output
  current limit (0x6410 sub 2) is twice the continuous limit; both are parameters here.

Gear efficiency: a single factor ``gear_efficiency`` in (0, 1] is applied in both directions
(output torque = eta * k_tau * i_G * I).  This is a simplification: a harmonic drive's efficiency
differs when back-driven.  The default is 1.0 (ideal gear) so that the drive-level conversion is
exactly invertible; the thesis's 0.7 (Table 4.7) belongs to the energy model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

#: Quadrature decoding gives four counts per encoder line.
QUADCOUNTS_PER_LINE: int = 4
#: Seconds per minute, for rpm conversion.
_SECONDS_PER_MINUTE: float = 60.0

#: EPOS encoder pulse number range for 0x2210 sub 1 (EPOS firmware specification).
ENCODER_LINES_MIN: int = 16
ENCODER_LINES_MAX: int = 7500
#: EPOS current objects are INT16 (setpoint / actual) and UNSIGNED16 (limits), in mA.
INT16_MAX: int = 32767


@dataclass(frozen=True)
class DriveScaling:
    """Scaling of one EPOS axis, validated at construction.

    Every field must be positive and finite; a bad value raises :class:`ValueError` naming the
    field.  All conversions refer to the gear OUTPUT (actuator side of the spring).

    Attributes:
        encoder_lines_per_rev: encoder lines per motor turn (0x2210 sub 1), default 1000.
        gear_ratio: harmonic drive ratio i_G (motor turns per output turn), default 160.
        torque_constant_nm_per_a: motor torque constant k_tau, default 0.0369 N m/A.
        gear_efficiency: gear efficiency in (0, 1], default 1.0 (see module docstring).
        continuous_current_limit_ma: 0x6410 sub 1, default 3470 mA (thesis 12.8 N m at i_G=100).
        output_current_limit_ma: 0x6410 sub 2 (peak), default 6940 mA (EPOS default 2 x cont.).
    """

    encoder_lines_per_rev: int = 1000
    gear_ratio: float = 160.0
    torque_constant_nm_per_a: float = 0.0369
    gear_efficiency: float = 1.0
    continuous_current_limit_ma: int = 3470
    output_current_limit_ma: int = 6940

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ValueError(f'DriveScaling.{f.name} must be a number, got {value!r}')
            if not math.isfinite(value) or value <= 0:
                raise ValueError(
                    f'DriveScaling.{f.name} must be positive and finite, got {value!r}'
                )
        if int(self.encoder_lines_per_rev) != self.encoder_lines_per_rev or not (
            ENCODER_LINES_MIN <= self.encoder_lines_per_rev <= ENCODER_LINES_MAX
        ):
            raise ValueError(
                'DriveScaling.encoder_lines_per_rev must be an integer in '
                f'[{ENCODER_LINES_MIN}, {ENCODER_LINES_MAX}] (EPOS 0x2210 sub 1), '
                f'got {self.encoder_lines_per_rev!r}'
            )
        if self.gear_efficiency > 1.0:
            raise ValueError(
                f'DriveScaling.gear_efficiency must be in (0, 1], got {self.gear_efficiency!r}'
            )
        for name in ('continuous_current_limit_ma', 'output_current_limit_ma'):
            value = getattr(self, name)
            if int(value) != value or value > INT16_MAX:
                raise ValueError(
                    f'DriveScaling.{name} must be an integer mA value <= {INT16_MAX}, '
                    f'got {value!r}'
                )
        if self.output_current_limit_ma < self.continuous_current_limit_ma:
            raise ValueError(
                'DriveScaling.output_current_limit_ma must be >= continuous_current_limit_ma, '
                f'got {self.output_current_limit_ma!r} < {self.continuous_current_limit_ma!r}'
            )

    # ---------------------------------------------------------------- position
    @property
    def quadcounts_per_motor_rev(self) -> int:
        """Quadcounts per motor turn (4 x lines)."""
        return QUADCOUNTS_PER_LINE * int(self.encoder_lines_per_rev)

    @property
    def output_rad_per_quadcount(self) -> float:
        """Resolution of the actuator angle at the gear output, rad per quadcount."""
        return 2.0 * math.pi / (self.quadcounts_per_motor_rev * self.gear_ratio)

    def quadcounts_to_output_rad(self, quadcounts: int) -> float:
        """Position actual (0x6064, quadcounts at the motor) -> actuator angle (rad, output)."""
        return float(quadcounts) * self.output_rad_per_quadcount

    def output_rad_to_quadcounts(self, output_rad: float) -> int:
        """Actuator angle (rad, output) -> nearest quadcount at the motor (quantised)."""
        return int(round(output_rad / self.output_rad_per_quadcount))

    # ---------------------------------------------------------------- velocity
    def motor_rpm_to_output_rad_s(self, motor_rpm: float) -> float:
        """Velocity actual (0x606C, motor rpm) -> actuator velocity (rad/s, output)."""
        return float(motor_rpm) * 2.0 * math.pi / _SECONDS_PER_MINUTE / self.gear_ratio

    def output_rad_s_to_motor_rpm(self, output_rad_s: float) -> float:
        """Actuator velocity (rad/s, output) -> motor speed (rpm), not rounded."""
        return output_rad_s * self.gear_ratio * _SECONDS_PER_MINUTE / (2.0 * math.pi)

    # ---------------------------------------------------------------- torque / current
    @property
    def output_torque_nm_per_ma(self) -> float:
        """Gear-output torque per mA of motor current (eta * k_tau * i_G / 1000)."""
        return (
            self.gear_efficiency * self.torque_constant_nm_per_a * self.gear_ratio / 1000.0
        )

    def current_ma_to_output_torque_nm(self, current_ma: float) -> float:
        """Motor current (mA) -> torque at the gear output (N m)."""
        return float(current_ma) * self.output_torque_nm_per_ma

    def output_torque_nm_to_current_ma(self, output_torque_nm: float) -> float:
        """Torque at the gear output (N m) -> motor current (mA), not rounded or limited."""
        return output_torque_nm / self.output_torque_nm_per_ma

    def output_torque_nm_to_setpoint_ma(
        self, output_torque_nm: float, limit_ma: int | None = None
    ) -> int:
        """Torque at the gear output (N m) -> INT16 current setpoint for 0x2030 (mA).

        The value is rounded to the nearest mA and clamped to ``limit_ma`` (default: the output
        (peak) current limit).  NaN or infinite torque raises :class:`ValueError`: a bad command
        must never become a current.
        """
        if not math.isfinite(output_torque_nm):
            raise ValueError(f'output torque must be finite, got {output_torque_nm!r} N m')
        limit = self.output_current_limit_ma if limit_ma is None else int(limit_ma)
        current_ma = int(round(self.output_torque_nm_to_current_ma(output_torque_nm)))
        return max(-limit, min(limit, current_ma))

    @property
    def continuous_torque_limit_nm(self) -> float:
        """Output torque at the continuous current limit (N m)."""
        return self.current_ma_to_output_torque_nm(self.continuous_current_limit_ma)

    @property
    def peak_torque_limit_nm(self) -> float:
        """Output torque at the output (peak) current limit (N m)."""
        return self.current_ma_to_output_torque_nm(self.output_current_limit_ma)
