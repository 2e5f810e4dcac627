"""The supervisor's latching and reset, and no false alarm on any shipped scenario."""
from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from csea_ros.model.params import ParameterError, SafetyParams, SystemParams
from csea_ros.model.scenario import load_scenario
from csea_ros.model.simulation import simulate
from csea_ros.safety.faults import Fault, Reaction
from csea_ros.safety.supervisor import Supervisor, SupervisorInput

# every shipped scenario but the identification set-ups (the supervisor off: the spring is
# removed) and the one that injects a stance oscillation on purpose
SCENARIOS = sorted(p.stem for p in (Path(__file__).parents[2] / 'config' / 'scenarios')
                   .glob('*.yaml')
                   if not p.stem.startswith('identify_') and p.stem != 'bench_stance_oscillation')


def _quiet(t: float, **kw: float) -> SupervisorInput:
    base = dict(knee_angle=0.3, actuator_angle=0.3, actuator_velocity=0.0, spring_torque=0.0,
                torque_command=0.0, actuator_error=0.0, brake_holding=False)
    base.update(kw)
    return SupervisorInput(t, **base)  # type: ignore[arg-type]


def test_a_latched_fault_stays_until_a_reset_that_is_refused_while_it_persists() -> None:
    sup = Supervisor(SystemParams().validate())
    for k in range(10):  # the knee outside its range for 10 ms: latched after the debounce
        sup.check(_quiet(k * 1e-3, knee_angle=2.2))
    assert sup.fault_code == Fault.RANGE_OF_MOTION and sup.reaction == Reaction.PASSIVE
    ok, message = sup.reset()
    assert not ok and 'range_of_motion' in message and Fault.RANGE_OF_MOTION in sup.latched
    sup.check(_quiet(0.02))  # the cause is gone: still latched ...
    assert sup.fault_code == Fault.RANGE_OF_MOTION
    ok, message = sup.reset()  # ... until the reset
    assert ok and 'range_of_motion' in message and not sup.latched
    assert sup.reaction == Reaction.NONE


def test_an_external_cause_refuses_the_reset_until_it_clears() -> None:
    sup = Supervisor(SystemParams().validate())
    sup.latch(Fault.ESTOP, 'estop received', 0.0)
    sup.check(_quiet(0.001))
    assert not sup.reset()[0]
    sup.clear_cause(Fault.ESTOP)
    sup.check(_quiet(0.002))
    assert sup.reset()[0]


def test_the_most_severe_reaction_decides() -> None:
    sup = Supervisor(SystemParams().validate())
    sup.latch(Fault.BRAKE_SLIP, 'slip', 0.0, persists=False)
    assert sup.reaction == Reaction.NO_BRAKE
    sup.latch(Fault.ESTOP, 'estop', 0.1)
    assert sup.reaction == Reaction.PASSIVE and sup.fault_code == Fault.ESTOP
    assert list(sup.latched) == [Fault.BRAKE_SLIP, Fault.ESTOP]


def test_a_short_limit_excursion_inside_the_debounce_does_not_latch() -> None:
    sup = Supervisor(SystemParams().validate())
    for k in range(3):  # 3 ms over the spring's allowable torque, then back
        sup.check(_quiet(k * 1e-3, spring_torque=70.0))
    sup.check(_quiet(0.003))
    assert not sup.latched


@pytest.mark.parametrize('field, value', [('spring_allowable_torque_nm', 0.0),
                                          ('motor_continuous_current_a', 20.0),
                                          ('thermal_reset_level', 1.0),
                                          ('oscillation_half_cycles', 2.5),
                                          ('energy_tank_initial_j', 5.0)])
def test_bad_limits_are_refused_with_the_field_named(field: str, value: float) -> None:
    p = dataclasses.replace(SystemParams(), safety=dataclasses.replace(SafetyParams(),
                                                                       **{field: value}))
    with pytest.raises(ParameterError, match=field.split('_')[0]):
        p.validate()


@pytest.mark.parametrize('name', SCENARIOS)
def test_no_shipped_scenario_trips_the_supervisor(name: str) -> None:
    """No false alarm over the whole scenario."""
    sc = load_scenario(name)
    if sc.session is not None:  # a session runs over the graph only (csea-sim refuses it)
        pytest.skip(f'{name}: a session scenario (csea-run only; its graph run: README)')
    assert sc.params.safety.enabled
    log = simulate(sc)
    assert not log.faults, log.faults
