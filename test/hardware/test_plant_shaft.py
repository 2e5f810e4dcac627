"""PlantShaft: the model's Plant behind the simulated EPOS (no second physics).

The decisive test drives the shaft through real CANopen frames (EposDriver -> virtual bus ->
SimEpos -> PlantShaft) and compares it with the same Plant advanced directly with the same
(current-quantised) torques and load samples: the states must be bit-identical, and each cycle's
feedback must be the direct plant's state one period earlier, quantised to quadcounts.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from hw_helpers import RigidShaft

from csea_ros.hardware.epos import EposConfig, EposDriver
from csea_ros.hardware.interfaces import Shaft
from csea_ros.hardware.plant_shaft import PlantShaft
from csea_ros.hardware.sim_epos import SimEpos
from csea_ros.hardware.units import DriveScaling
from csea_ros.model.scenario import load_scenario
from csea_ros.model.simulation import prepare_run


@pytest.fixture(scope='module')
def setup_sine():
    return prepare_run(load_scenario('bench_sine', [('cycles', 1)]), duration_s=0.5)


@pytest.fixture(scope='module')
def setup_gait():
    return prepare_run(load_scenario('thesis_sim', [('cycles', 1)]), duration_s=0.5)


def test_satisfies_shaft_protocol(setup_sine) -> None:
    shaft = PlantShaft.from_setup(setup_sine)
    assert isinstance(shaft, Shaft)
    assert isinstance(RigidShaft(), Shaft)  # same protocol as the test double
    s = setup_sine.make_plant().state
    assert shaft.actuator_angle_rad == s.actuator_angle
    assert shaft.knee_angle_rad == s.knee_angle
    assert shaft.steps == 0


@pytest.mark.parametrize('which', ['setup_sine', 'setup_gait'])
def test_advance_equals_plant_advance_with_run_loads(which: str, request) -> None:
    """Period-sized advances use load[k], load[k + 1] like sim_plant and simulate()."""
    setup = request.getfixturevalue(which)
    shaft = PlantShaft.from_setup(setup)
    direct = setup.make_plant()
    rng = np.random.default_rng(1)
    for k in range(200):
        torque = float(rng.normal(0.0, 5.0))
        brake = 50 <= k < 80
        shaft.advance(torque, brake, setup.period_s)
        direct.advance(setup.period_s, torque, brake, float(setup.load[k]),
                       float(setup.load[k + 1]))
    assert shaft.plant.state == direct.state
    assert shaft.steps == 200
    assert shaft.time_s == 200 * setup.period_s
    steps, snap = shaft.snapshot()
    assert steps == 200 and snap == direct.state and snap is not shaft.plant.state


def test_load_held_after_the_end_and_interpolated_for_other_dt(setup_gait) -> None:
    shaft = PlantShaft.from_setup(setup_gait)
    n = setup_gait.load.size
    assert shaft.load_at_step(n + 10) == float(setup_gait.load[-1])
    assert shaft.load_at_step(-1) == float(setup_gait.load[0])
    t = 2.5 * setup_gait.period_s
    expected = 0.5 * (setup_gait.load[2] + setup_gait.load[3])
    assert shaft.load_at_time(t) == pytest.approx(expected, rel=1e-12, abs=1e-12)
    shaft.advance(0.0, False, 0.5 * setup_gait.period_s)  # not the period: by time
    assert shaft.time_s == pytest.approx(0.5 * setup_gait.period_s)
    with pytest.raises(ValueError):
        shaft.advance(0.0, False, 0.0)


def test_brake_locks_the_plant(setup_sine) -> None:
    shaft = PlantShaft.from_setup(setup_sine)
    for _ in range(50):
        shaft.advance(0.0, True, setup_sine.period_s)
    a0 = shaft.actuator_angle_rad
    for _ in range(50):  # well below the brake capacity 0.75 N m x 160
        shaft.advance(20.0, True, setup_sine.period_s)
    assert shaft.plant.state.locked and shaft.actuator_angle_rad == a0
    assert shaft.brake_engaged and shaft.applied_torque_nm == 20.0


def test_invalid_arguments(setup_sine) -> None:
    plant = setup_sine.make_plant()
    with pytest.raises(ValueError):
        PlantShaft(plant, setup_sine.load, 0.0)
    with pytest.raises(ValueError):
        PlantShaft(plant, [0.0, math.nan], 0.001)
    assert PlantShaft(plant, [], 0.001).load_at_step(5) == 0.0


def test_through_simulated_epos_reproduces_plant_advance(channel: str, setup_sine) -> None:
    """EposDriver.cycle -> RPDO + SYNC -> SimEpos -> PlantShaft == Plant.advance directly."""
    sc = setup_sine.scenario.params
    scaling = DriveScaling(gear_ratio=sc.actuator.gear_ratio,
                           torque_constant_nm_per_a=sc.motor.torque_constant_nm_per_a)
    shaft = PlantShaft.from_setup(setup_sine)
    direct = setup_sine.make_plant()
    sim = SimEpos(channel, shaft, node_id=1, scaling=scaling,
                  cycle_period_s=setup_sine.period_s)
    sim.start()
    drive = EposDriver(EposConfig(channel=channel, node_id=1, scaling=scaling,
                                  heartbeat_consumer_time_s=0.4, feedback_timeout_s=0.25))
    try:
        drive.bring_up()
        n = 150
        torques = [8.0 * math.sin(0.05 * k) + 0.37 for k in range(n)]
        for k, torque in enumerate(torques):
            before = direct.state.actuator_angle
            fb = drive.cycle(torque)
            assert fb.fresh
            # feedback of cycle k = state before setpoint k acted, quantised by the encoder
            assert fb.position_quadcounts == scaling.output_rad_to_quadcounts(before)
            applied = scaling.current_ma_to_output_torque_nm(
                scaling.output_torque_nm_to_setpoint_ma(torque))
            direct.advance(setup_sine.period_s, applied, False, float(setup_sine.load[k]),
                           float(setup_sine.load[k + 1]))
        deadline = time.monotonic() + 2.0  # the last advance runs after its TPDOs went out
        while shaft.steps < n and time.monotonic() < deadline:
            time.sleep(0.001)
        assert shaft.steps == n
        assert shaft.plant.state == direct.state  # bit-identical: one physics
        assert abs(direct.state.actuator_angle) > 100 * scaling.output_rad_per_quadcount
    finally:
        drive.close()
        sim.stop()


def test_sampled_is_the_state_before_the_latest_advance(setup_sine) -> None:
    shaft = PlantShaft.from_setup(setup_sine)
    direct = setup_sine.make_plant()
    assert shaft.sampled() == (0, direct.state)
    for k in range(3):
        shaft.advance(1.0, False, setup_sine.period_s)
        k_s, state = shaft.sampled()
        assert k_s == k and state == direct.state
        direct.advance(setup_sine.period_s, 1.0, False, float(setup_sine.load[k]),
                       float(setup_sine.load[k + 1]))


def test_realtime_clock_integrates_elapsed_time_in_period_chunks(setup_sine) -> None:
    now = [0.0]
    shaft = PlantShaft.from_setup(setup_sine, clock=lambda: now[0])
    direct = setup_sine.make_plant()
    shaft.advance(1.0, False, setup_sine.period_s)  # first call: the drive's dt
    direct.advance(setup_sine.period_s, 1.0, False, shaft.load_at_time(0.0),
                   shaft.load_at_time(setup_sine.period_s))
    now[0] = 0.0035  # a late SYNC: 3.5 periods elapsed -> 4 chunks of 0.875 ms
    shaft.advance(2.0, False, setup_sine.period_s)
    t = setup_sine.period_s
    for _ in range(4):
        direct.advance(0.000875, 2.0, False, shaft.load_at_time(t),
                       shaft.load_at_time(t + 0.000875))
        t += 0.000875
    assert shaft.plant.state == direct.state
    assert shaft.time_s == pytest.approx(0.0045)
    now[0] = 100.0  # a stall: capped at max_gap_s
    shaft.advance(0.0, False, setup_sine.period_s)
    assert shaft.time_s == pytest.approx(0.0045 + shaft.max_gap_s)
