"""The I2t model against its closed-form solution (first-order winding model)."""
import math

import pytest

from csea_ros.safety.thermal import MotorThermal, motor_current_a


def test_the_continuous_current_settles_at_the_rating() -> None:
    m = MotorThermal(3.47, 43.1, 0.001)
    for _ in range(int(10 * 43.1 / 0.001)):  # ten time constants
        m.update(3.47)
    assert m.load == pytest.approx(1.0, abs=1e-4)


def test_twice_the_current_reaches_the_rating_at_the_closed_form_time() -> None:
    """h(t) = 4 (1 - exp(-t / tau)) reaches 1 at t = tau ln(4/3)."""
    tau, dt = 43.1, 0.001
    m = MotorThermal(3.47, tau, dt)
    k = 0
    while m.update(2 * 3.47) < 1.0:
        k += 1
    assert (k + 1) * dt == pytest.approx(tau * math.log(4 / 3), abs=2 * dt)


def test_it_cools_with_the_time_constant() -> None:
    m = MotorThermal(1.0, 2.0, 0.01, load=1.0)
    for _ in range(200):  # 2 s
        m.update(0.0)
    assert m.load == pytest.approx(math.exp(-1.0), rel=1e-9)


def test_current_from_the_output_torque() -> None:
    """12.8 N m at i_G = 100 is the thesis's continuous rating: 3.47 A (section 5.4)."""
    assert motor_current_a(12.8, 100.0, 0.0369) == pytest.approx(3.469, abs=1e-3)
