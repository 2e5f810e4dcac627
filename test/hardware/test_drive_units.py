"""DriveScaling: validation and conversions (numbers from the thesis and docs/hardware.md)."""

from __future__ import annotations

import math

import pytest

from csea_ros.hardware.units import DriveScaling


def test_defaults_are_the_specimen() -> None:
    s = DriveScaling()
    assert s.quadcounts_per_motor_rev == 4000  # MR Type L: 1000 lines, x4 quadrature
    assert s.gear_ratio == 160
    assert s.output_rad_per_quadcount == pytest.approx(2 * math.pi / 640000)


def test_position_quantised_and_round_trip() -> None:
    s = DriveScaling()
    assert s.quadcounts_to_output_rad(640000) == pytest.approx(2 * math.pi)
    assert s.output_rad_to_quadcounts(2 * math.pi) == 640000
    res = s.output_rad_per_quadcount
    assert s.output_rad_to_quadcounts(0.49 * res) == 0
    assert s.output_rad_to_quadcounts(0.51 * res) == 1
    assert s.output_rad_to_quadcounts(-1.0) == -round(1.0 / res)


def test_velocity() -> None:
    s = DriveScaling()
    # 160 motor rpm = 1 output rpm = 2 pi / 60 rad/s
    assert s.motor_rpm_to_output_rad_s(160) == pytest.approx(2 * math.pi / 60)
    assert s.output_rad_s_to_motor_rpm(2 * math.pi / 60) == pytest.approx(160)


def test_torque_current() -> None:
    s = DriveScaling()
    # 1 A -> 0.0369 N m at the motor -> x160 at the output
    assert s.current_ma_to_output_torque_nm(1000) == pytest.approx(5.904)
    assert s.output_torque_nm_to_current_ma(5.904) == pytest.approx(1000)
    assert s.output_torque_nm_to_setpoint_ma(2.0) == 339
    assert s.output_torque_nm_to_setpoint_ma(-1000.0) == -6940
    assert s.output_torque_nm_to_setpoint_ma(1000.0, limit_ma=3470) == 3470
    eta = DriveScaling(gear_efficiency=0.7)
    assert eta.current_ma_to_output_torque_nm(1000) == pytest.approx(5.904 * 0.7)
    with pytest.raises(ValueError, match='finite'):
        s.output_torque_nm_to_setpoint_ma(float('nan'))


def test_limits_from_motor_data() -> None:
    s = DriveScaling()
    # thesis 5.4: 12.8 N m continuous with i_G = 100 -> 3.47 A
    assert DriveScaling(gear_ratio=100).continuous_torque_limit_nm == pytest.approx(12.8, abs=0.01)
    assert s.peak_torque_limit_nm == pytest.approx(6.940 * 5.904)


@pytest.mark.parametrize('field, value', [
    ('gear_ratio', 0.0),
    ('gear_ratio', float('inf')),
    ('torque_constant_nm_per_a', -0.0369),
    ('gear_efficiency', float('nan')),
    ('gear_efficiency', 1.5),
    ('encoder_lines_per_rev', 10),
    ('encoder_lines_per_rev', 1000.5),
    ('continuous_current_limit_ma', 40000),
    ('output_current_limit_ma', 100),
])
def test_validation_names_the_field(field: str, value: float) -> None:
    with pytest.raises(ValueError, match=field):
        DriveScaling(**{field: value})


def test_frozen() -> None:
    s = DriveScaling()
    with pytest.raises(AttributeError):
        s.gear_ratio = 100  # type: ignore[misc]
