"""The energy tank over the law's gains (Franken et al. 2011) and the gain blend."""
import pytest

from csea_ros.model.energy_tank import EnergyTank, GainBlend


def test_a_stiffness_increase_is_paid_from_the_tank_and_cut_when_it_is_empty() -> None:
    tank = EnergyTank(0.5, 2.0, 0.01)
    error = 0.2  # rad
    # 1/2 (K_new - K_old) e^2 = 1/2 * 200 * 0.04 = 4 J would be injected: only 0.49 J is there
    k = tank.change_stiffness(0.0, 200.0, error)
    assert k == pytest.approx(2 * 0.49 / error ** 2)
    assert tank.energy_j == pytest.approx(0.01)
    assert tank.injected_j == pytest.approx(0.49)
    assert tank.limited == 1


def test_a_decrease_returns_the_spring_energy() -> None:
    tank = EnergyTank(0.5, 2.0, 0.01)
    k = tank.change_stiffness(200.0, 100.0, 0.1)
    assert k == 100.0
    assert tank.energy_j == pytest.approx(0.5 + 0.5 * 100.0 * 0.01)


def test_the_damper_fills_the_tank_up_to_its_maximum() -> None:
    tank = EnergyTank(0.5, 2.0, 0.01)
    tank.dissipate(10.0, 1.0, 0.001)
    assert tank.energy_j == pytest.approx(0.51)
    for _ in range(1000):
        tank.dissipate(10.0, 1.0, 0.01)
    assert tank.energy_j == 2.0


def test_the_blend_moves_the_gains_at_the_set_rate_and_never_injects_more_than_the_tank() -> None:
    tank = EnergyTank(0.5, 2.0, 0.01)
    blend = GainBlend(0.05, 0.001, 222.0, 19.0, tank)
    blend.update(100.0, 9.0, 0.0, 0.0)  # the first step takes the target
    injected = []
    for _ in range(100):
        k, d = blend.update(222.0, 19.0, 0.05, 0.0)
        injected.append(tank.injected_j)
    # 222 N m/rad per 50 ms: 4.44 per period; the target reached after 28 periods
    assert blend.stiffness == pytest.approx(222.0)
    assert tank.injected_j == pytest.approx(0.5 * 122.0 * 0.05 ** 2)
    assert tank.energy_j >= tank.min_j


def test_a_switch_that_would_inject_more_energy_than_the_tank_holds_is_limited() -> None:
    """A gain switch at a large error (the brake released 10 deg off): with a nearly empty tank
    the stiffness rises only as far as the tank pays, and follows as the damper refills it."""
    tank = EnergyTank(0.02, 2.0, 0.01)
    blend = GainBlend(0.0, 0.001, 222.0, 19.0, tank)
    blend.hold(0.0)  # the brake holds: spring and damper off
    k, _ = blend.update(222.0, 19.0, 0.1745, 0.0)
    assert k == pytest.approx(2 * 0.01 / 0.1745 ** 2)
    assert 0.5 * k * 0.1745 ** 2 <= 0.02 - 0.01 + 1e-12
    # the actuator moving (1 rad/s error rate) refills the tank through the damper
    for _ in range(50):
        k, _ = blend.update(222.0, 19.0, 0.1745, 1.0)
    assert k > 50.0
