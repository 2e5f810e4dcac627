"""The fault-injection suite, in process (``pytest -m fault`` runs it with the graph-level cases in
test/nodes, test/cli and test/hardware).

Each case names the fault, the reaction (csea_ros.safety.faults.REACTION) and the most control
periods from the onset of the cause to the reaction; the run is the supervised closed loop of
``csea-sim`` (:func:`csea_ros.model.simulation.simulate`) with the cause injected on the
controller's input (:class:`~csea_ros.model.simulation.Injection`) or in the physics (a
disturbance, a weak brake, a lowered limit).  The reaction is checked in what the device does
(passive: the stiffness ramps out and the torque becomes a damper's; no brake: the brake stays
released and impedance holds stance; current limited: the torque stays within the continuous
current's), and nothing logged before the fault is lost.
"""
from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pytest

from csea_ros.model.device_law import DeviceOutput
from csea_ros.model.scenario import Pulse, Scenario, load_scenario
from csea_ros.model.simulation import Injection, RunLog, simulate
from csea_ros.safety.faults import REACTION, Fault, Reaction
from csea_ros.safety.supervised import SupervisedController

pytestmark = pytest.mark.fault
T = 0.001  # the scenarios' control period
DEBOUNCE = 5  # limit_debounce_s / T
STANCE_START_S = 1.30  # thesis_sim: heel strike of the second cycle
SWING_FLEXION_S = 1.95  # ... swing flexion (state 2) from 1.935 s
SWING_EXTENSION_S = 2.35  # ... swing extension (state 3) from 2.285 s


def _with(scenario: Scenario, **values: Any) -> Scenario:
    """``section__field=value`` replaced in the scenario's parameter set."""
    params = scenario.params
    for path, value in values.items():
        parts = path.split('__')
        chain = [params]
        for name in parts[:-1]:
            chain.append(getattr(chain[-1], name))
        new = dataclasses.replace(chain[-1], **{parts[-1]: value})
        for parent, name in zip(reversed(chain[:-1]), reversed(parts[:-1]), strict=True):
            new = dataclasses.replace(parent, **{name: new})
        params = new
    return dataclasses.replace(scenario, params=params)


class OnInput(Injection):
    """Replace the controller's input (actuator angle, velocity, knee angle) from k0 to k1."""

    def __init__(self, k0: int, k1: int,
                 f: Callable[[tuple[float, float, float], int], tuple[float, float, float]]
                 ) -> None:
        self.k0, self.k1, self.f = k0, k1, f

    def measurement(self, k: int, m: tuple[float, float, float]) -> tuple[float, float, float]:
        return self.f(m, k) if self.k0 <= k < self.k1 else m


class StuckBrake(Injection):
    def __init__(self, k0: int) -> None:
        self.k0 = k0

    def applied(self, k: int, a: DeviceOutput) -> DeviceOutput:
        if k >= self.k0:
            a.brake_engage = True
        return a


class Estop(Injection):
    def __init__(self, k0: int) -> None:
        self.k0 = k0

    def before_step(self, k: int, s: SupervisedController) -> None:
        if k == self.k0:
            s.supervisor.latch(Fault.ESTOP, 'estop', k * T)


_rng = np.random.default_rng(7)
K0 = 2000  # injections start at 2.0 s (stance of the second cycle)


@dataclass
class Case:
    name: str
    fault: Fault | None  # None: no fault may latch
    onset_s: float = K0 * T
    max_periods: int = 0  # from the onset to the latch (the reaction applies in that period)
    scenario: str = 'thesis_sim'
    params: dict[str, Any] = field(default_factory=dict)
    inject: Callable[[], Injection] | None = None
    pulse: tuple[float, float] | None = None  # (start s, torque N m), 150 ms long
    duration_s: float = 4.0
    also: tuple[Fault, ...] = ()  # a cause that trips several limits in the same period


def _nan_case(i: int, value: float, what: str) -> Case:
    def f(m: tuple[float, float, float], _k: int) -> tuple[float, float, float]:
        out = list(m)
        out[i] = value
        return (out[0], out[1], out[2])
    return Case(f'{what} {value}', Fault.BAD_INPUT, inject=lambda: OnInput(K0, K0 + 1, f))


CASES = [
    *[_nan_case(i, v, w) for i, w in enumerate(('actuator angle', 'actuator velocity',
                                                 'knee angle'))
      for v in (math.nan, math.inf)],
    Case('encoder jump 0.5 rad', Fault.SPRING_OVERLOAD, max_periods=DEBOUNCE,
         inject=lambda: OnInput(K0, 10 ** 9, lambda m, k: (m[0] + 0.5, m[1], m[2]))),
    Case('IMU garbage', Fault.SPRING_OVERLOAD, max_periods=3 * DEBOUNCE,
         also=(Fault.KNEE_VELOCITY, Fault.RANGE_OF_MOTION),
         inject=lambda: OnInput(K0, K0 + 50, lambda m, k: (m[0], m[1], _rng.uniform(-3, 3)))),
    Case('IMU frozen at a knee outside the range', Fault.RANGE_OF_MOTION, max_periods=DEBOUNCE,
         inject=lambda: OnInput(K0, 10 ** 9, lambda m, k: (m[0], m[1], 2.2))),
    Case('knee beyond its range', Fault.RANGE_OF_MOTION, max_periods=DEBOUNCE,
         inject=lambda: OnInput(K0, K0 + 20, lambda m, k: (m[0] + 2.2, m[1], m[2] + 2.2))),
    # 20 rad/s: the 50 ms window's estimate passes 12 rad/s after 30 ms, plus the debounce
    Case('knee velocity 20 rad/s', Fault.KNEE_VELOCITY, max_periods=30 + DEBOUNCE + 2,
         inject=lambda: OnInput(K0, K0 + 100, lambda m, k: (m[0] + (k - K0) * 0.02, m[1],
                                                            m[2] + (k - K0) * 0.02))),
    Case('actuator velocity 20 rad/s', Fault.ACTUATOR_VELOCITY, max_periods=DEBOUNCE,
         inject=lambda: OnInput(K0, K0 + 20, lambda m, k: (m[0], 20.0, m[2]))),
    # physics: the peak torque of swing needs more than 5 A at i_G 74
    Case('motor current above a 5 A peak', Fault.MOTOR_CURRENT, onset_s=0.0,
         max_periods=1000, params={'safety__motor_peak_current_a': 5.0}),
    Case('I2t with a 1.5 A continuous rating', Fault.MOTOR_THERMAL, onset_s=0.0,
         max_periods=1000, params={'safety__motor_continuous_current_a': 1.5,
                                   'safety__thermal_time_constant_s': 1.0}),
    Case('tracking error over a 0.3 deg limit', Fault.TRACKING_ERROR, onset_s=0.0,
         max_periods=1000, params={'safety__max_tracking_error_rad': math.radians(0.3),
                                   'safety__tracking_error_time_s': 0.02}),
    # 0.15 N m x 74 = 11 N m of brake against the stance's 20 N m of spring torque: it slips
    # in the first stance; the lock position is taken 50 ms after engaging
    Case('brake slips (0.15 N m)', Fault.BRAKE_SLIP, onset_s=0.0, max_periods=100,
         params={'actuator__brake__torque_motor_side_nm': 0.15}),
    # stuck from the second stance on: at the next heel strike the actuator is far off
    Case('brake stuck', Fault.BRAKE_REFUSED, onset_s=STANCE_START_S, max_periods=1400,
         inject=lambda: StuckBrake(1300)),
    Case('lock commanded 0.1 rad off', Fault.BRAKE_REFUSED, onset_s=1.29, max_periods=10,
         inject=lambda: OnInput(1290, 1300, lambda m, k: (m[0] + 0.1, m[1], m[2]))),
    Case('estop', Fault.ESTOP, inject=lambda: Estop(K0)),
    Case('stance oscillation on the bench', Fault.OSCILLATION_IN_STANCE, onset_s=3.68,
         max_periods=700, scenario='bench_stance_oscillation', duration_s=5.0),
    *[Case(f'{tq:+g} N m in {where}', None, pulse=(t0, tq))
      for where, t0 in (('stance', 1.40), ('swing flexion', SWING_FLEXION_S),
                        ('swing extension', SWING_EXTENSION_S)) for tq in (10.0, 30.0, -30.0)],
    # the stance's peak gait torque (24.7 N m at 1.86 s) plus 40 N m passes tau_s,a = 58.2 N m
    Case('+40 N m at the stance peak: spring overload', Fault.SPRING_OVERLOAD, onset_s=1.80,
         max_periods=150, pulse=(1.80, 40.0)),
    *[Case(f'robustness x{f}', None, scenario='thesis_robustness', duration_s=8.0,
           params={'controller__parameter_error_factor': f}) for f in (0.8, 1.2)],
]


def _run(case: Case) -> RunLog:
    sc = load_scenario(case.scenario)
    if case.params:
        sc = _with(sc, **case.params)
    if case.pulse is not None:
        t0, tq = case.pulse
        sc = dataclasses.replace(sc, disturbance=dataclasses.replace(
            sc.disturbance, pulses=(Pulse(t0, t0 + 0.15, tq),)))
    return simulate(sc, duration_s=case.duration_s,
                    inject=case.inject() if case.inject else None)


@pytest.mark.parametrize('case', CASES, ids=[c.name for c in CASES])
def test_fault_case(case: Case) -> None:
    log = _run(case)
    faults = {f['name']: f for f in log.faults}
    assert len(log) == int(round(case.duration_s / T)), 'a row was lost'
    if case.fault is None:
        assert not faults, faults
        knee = log['knee_angle']
        lo, hi = log.scenario.params.load.knee_min_rad, log.scenario.params.load.knee_max_rad
        assert lo < knee.min() and knee.max() < hi
        return
    first = log.faults[0]
    assert first['name'] in {f.name.lower() for f in (case.fault, *case.also)}, log.faults
    periods = int(round((first['t_s'] - case.onset_s) / T))
    print(f'{case.name}: {first["name"]} after {periods} periods ({first["reason"]})')
    assert 0 <= periods <= case.max_periods, (periods, first)
    k = int(round(first['t_s'] / T))
    after = slice(k + 1, None)
    reaction = REACTION[Fault[first['name'].upper()]]
    if reaction == Reaction.PASSIVE:
        # the law ramps out over fallback_ramp_s (0.1 s): afterwards only the damper acts
        ramp = int(round(log.scenario.params.controller.fallback_ramp_s / T)) + 2
        tail = slice(k + ramp, None)
        d = log.scenario.params.controller
        from csea_ros.model.control import resolve_gains
        g = resolve_gains(d.swing_flexion, log.scenario.params.actuator.inertia_kg_m2)
        damper = g.damping_d_nm_s_per_rad * 1.2 * 2.0 / 0.9  # the largest D of the tables
        torque = log['torque_command'][tail]
        velocity = log['actuator_velocity_measured'][tail]
        assert np.all(np.abs(torque) <= damper * np.abs(velocity) + 1e-9)
    elif reaction == Reaction.NO_BRAKE:
        if not isinstance(case.inject, type(None)) and 'stuck' in case.name:
            return  # the injected brake is stuck: the command is what counts, not the plant
        tail = slice(k + 50, None)  # the hand-over: the brake lets go within 50 ms
        assert not np.any(log['brake_engage'][tail]), 'the brake was used after NO_BRAKE'
    elif case.fault == Fault.BRAKE_REFUSED and 'stuck' not in case.name:
        # that stance is held by impedance (no brake), the next heel strike locks again
        state = log['fsm_state']
        end = k + int(np.argmax(state[k:] != 1))  # the end of the refused stance
        assert end > k + 100 and not np.any(log['brake_engage'][k:end])
        nxt = end + int(np.argmax(state[end:] == 1))
        assert nxt > end and np.any(log['brake_engage'][nxt:nxt + 300]), 'never locked again'
    elif reaction == Reaction.CURRENT_LIMITED:
        sp = log.scenario.params
        limit = (sp.safety.motor_continuous_current_a * sp.actuator.gear_ratio
                 * sp.motor.torque_constant_nm_per_a)
        assert np.all(np.abs(log['torque_command'][after]) <= limit + 1e-9)

