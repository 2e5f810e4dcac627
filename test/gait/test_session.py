"""The high-level interface's state machine (csea_ros.gait.session): commands, refusals, a
reference that follows the simulated person and stays continuous."""
from __future__ import annotations

import math

import numpy as np
import pytest

from csea_ros.gait.person import SessionEvent, SessionPlan, SimulatedPerson
from csea_ros.gait.reference import GaitShape
from csea_ros.gait.session import Mode, Refused, Session, SessionParams, WalkState
from csea_ros.model.gait import load_gait_model
from csea_ros.paths import config_dir

GAIT = load_gait_model(config_dir() / 'gait' / 'fukuchi2018_fourier.yaml')
TICK, T = 0.01, 0.001


def _session(**kw) -> Session:
    return Session(SessionParams(**kw), GaitShape(GAIT, 75.0, 296.0, 0.5))


def _drive(s: Session, end: float, person: SimulatedPerson | None = None,
           commands=(), latency: float = 0.02):
    """The reference node's loop in lockstep: per 10 ms tick, due commands, heel strikes
    known ``latency`` later, then the samples of the tick."""
    t_all = np.arange(0.0, end, T)
    hs = person.heel_strikes(t_all) if person is not None else np.array([])
    to = []
    if person is not None:  # toe offs: the falling edges of the person's contact
        c = person.contact(t_all)
        to = list(t_all[1:][c[:-1] & ~c[1:]])
    todo = sorted(commands, key=lambda c: c[0])
    out, i = [], 0
    for j in range(int(round(end / TICK))):
        t0 = j * TICK
        while todo and todo[0][0] <= t0:
            _, name, args, at = todo.pop(0)
            s.request(t0, name, *args, apply_at=at)
        s.advance(t0)
        while i < len(hs) and hs[i] + latency <= t0:
            s.heel_strike(float(hs[i]), t0)
            i += 1
        while to and to[0] + latency <= t0 and (i == len(hs) or to[0] < hs[i]):
            s.toe_off(float(to.pop(0)), t0)
        out.append(s.evaluate(t0 + np.arange(10) * T))
    cat = np.concatenate
    return (t_all, cat([o.knee for o in out], axis=1), cat([o.actuator for o in out], axis=1),
            cat([o.torque for o in out], axis=1))


def test_invalid_commands_are_refused_with_a_reason_and_change_nothing() -> None:
    s = _session()
    before = s.evaluate(np.array([0.5])).actuator.copy()
    cases = [('stop', (), 'not walking'), ('walk', (0, 0.5, True), 'outside'),
             ('mass', (500.0,), 'outside'), ('impedance', ('rubber',), 'unknown'),
             ('mode', (9, 0, 0, 0, 0), 'unknown'), ('mode', (Mode.HOLD, 3.0, 0, 0, 0), 'hold'),
             ('mode', (Mode.SINE, 0, 0.2, 9.0, 0), 'sine')]
    for name, args, reason in cases:
        with pytest.raises(Refused, match=reason):
            s.request(0.0, name, *args)
        assert reason in s.last_refusal
    np.testing.assert_array_equal(s.evaluate(np.array([0.5])).actuator, before)
    s.request(0.0, 'walk', 0, 1.3, False)
    for name, args, reason in [('walk', (0, 1.3, False), 'already walking'),
                               ('mass', (80.0,), 'not while walking'),
                               ('mode', (Mode.HOLD, 0.1, 0, 0, 0), 'not while walking')]:
        with pytest.raises(Refused, match=reason):
            s.request(0.1, name, *args)


def test_walk_n_steps_from_standing_ends_standing_at_a_heel_strike() -> None:
    s = _session()
    _drive(s, 12.0, commands=[(0.0, 'walk', (5, 1.3, False), 1.0)])
    assert s.walk_state(11.9) == WalkState.STANDING
    assert s.phase(11.9) == 5.0  # five cycles, on a heel strike
    assert s.profile.state(11.9)[1] == 0.0
    assert s.evaluate(np.array([11.9])).contact[0]  # the stance: brake locks


def test_reference_follows_a_person_who_changes_speed_and_stops() -> None:
    """The person walks 1.3 s, slows to 1.8 s, speeds up to 1.1 s over two cycles each, stops;
    the reference (heel strikes known 20 ms late) is back within 2 % of a cycle of the person
    three cycles after each change has ended, and stands on the same heel strike as the person.
    (During a change the error reaches about a quarter cycle: one heel strike per cycle.)  Without
    following, the same session drifts by more than a quarter cycle."""
    events = (SessionEvent(1.0, 'walk', 1.3), SessionEvent(6.0, 'cadence', 1.8),
              SessionEvent(16.0, 'cadence', 1.1), SessionEvent(24.0, 'stop'))
    plan = SessionPlan(events, 75.0, transition_cycles=2.0).validate()
    person = SimulatedPerson(GAIT, 75.0, plan.profile())
    cmds = [(0.0, 'walk', (0, 1.3, True), 1.0), (23.0, 'stop', (), 24.0)]
    s = _session()
    t, *_ = _drive(s, 32.0, person, cmds)
    err = s.profile.evaluate(t)[0] - person.phase(t)
    for start, end in ((6.0 + 5 * 1.8, 16.0), (16.0 + 2 * 1.4 + 3 * 1.1, 24.0), (29.0, 32.0)):
        m = (t >= start) & (t < end)
        assert np.max(np.abs(err[m])) < 0.02, (start, end, np.max(np.abs(err[m])))
    assert s.walk_state(31.0) == WalkState.STANDING
    fixed = _session(follow_person=False)
    _drive(fixed, 20.0, person, [(0.0, 'walk', (0, 1.3, False), 1.0)])
    tf = np.arange(0.0, 20.0, T)
    assert np.max(np.abs(fixed.profile.evaluate(tf)[0] - person.phase(tf))) > 0.25


def test_mode_changes_blend_continuously() -> None:
    """Standing -> hold 20 deg -> sine -> gait standing: no step in angle, velocity, torque."""
    s = _session()
    cmds = [(0.5, 'mode', (Mode.HOLD, math.radians(20), 0, 0, 0.8), 0.0),
            (2.0, 'mode', (Mode.SINE, 0, 0.15, 0.5, 1.0), 0.0),
            (6.0, 'mode', (Mode.GAIT, 0, 0, 0, 1.0), 0.0)]
    _, knee, act, tau = _drive(s, 8.0, commands=cmds)
    # bounds: a 0.15 rad 0.5 Hz sine moves 0.5 mrad per ms; the blends add the same order
    assert np.max(np.abs(np.diff(act[0]))) < 2e-3
    assert np.max(np.abs(np.diff(act[1]))) < 5e-3
    assert np.max(np.abs(np.diff(tau[0]))) < 0.1
    assert s.mode == Mode.GAIT
    assert act[0][-1] == pytest.approx(_session().evaluate(np.array([0.0])).actuator[0][0],
                                      abs=1e-12)


def test_commands_at_a_later_time_wait_for_it() -> None:
    s = _session()
    s.request(0.0, 'walk', 0, 1.3, False, apply_at=2.0)
    s.advance(1.99)
    assert not s.walking
    s.advance(2.0)
    assert s.walking and s.profile.ramps[-1].t0_s == 2.0
