"""Gait event detectors and the cadence estimator on a simulated person, with sensor noise."""
from __future__ import annotations

import math

import numpy as np
import pytest

from csea_ros.gait.detectors import DetectorParams, EventKind, GaitSample, make_detector
from csea_ros.gait.estimator import CadenceEstimator, EstimatorParams
from csea_ros.gait.person import SessionEvent, SessionPlan, SimulatedPerson
from csea_ros.model.gait import load_gait_model
from csea_ros.model.params import ParameterError
from csea_ros.paths import config_dir

GAIT = load_gait_model(config_dir() / 'gait' / 'fukuchi2018_fourier.yaml')
T = 0.001


def _person(period: float, mass: float = 75.0, cycles: int = 8) -> tuple[SimulatedPerson, float]:
    plan = SessionPlan((SessionEvent(0.5, 'walk', period),), mass).validate()
    return SimulatedPerson(GAIT, mass, plan.profile()), 0.5 + cycles * period


def _run(detector: DetectorParams, person: SimulatedPerson, end: float, rng=None,
         force_noise_n: float = 0.0, angle_noise_rad: float = 0.0, rate_noise: float = 0.0):
    t = np.arange(0.0, end, T)
    force = person.vertical_force_n(t)
    knee, rate = person.knee(t)
    if rng is not None:
        force = force + rng.normal(0, force_noise_n, t.shape)
        knee = knee + rng.normal(0, angle_noise_rad, t.shape)
        rate = rate + rng.normal(0, rate_noise, t.shape)
    det = make_detector(detector, T)
    events = []
    for i, ti in enumerate(t):
        events += det.update(GaitSample(float(ti), float(force[i]), float(knee[i]),
                                        float(rate[i])))
    return t, events


def _heel_strike_errors(events, truth: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(timing error of the stamp, detection latency) per true heel strike after the first."""
    hs = [e for e in events if e.kind == EventKind.HEEL_STRIKE]
    err, lat = [], []
    for tt in truth:
        near = [e for e in hs if abs(e.t_s - tt) < 0.2]
        assert len(near) == 1, f'heel strike at {tt:.3f} s: {len(near)} detections'
        err.append(near[0].t_s - tt)
        lat.append(near[0].detected_s - tt)
    return np.asarray(err), np.asarray(lat)


@pytest.mark.parametrize('period', [1.0, 2.0, 3.0])
@pytest.mark.parametrize('mass', [60.0, 90.0])
def test_contact_detector_with_hysteresis_and_debounce_under_force_noise(period, mass) -> None:
    """A 20 N rms load cell noise would chatter a single threshold around the GRF's rise; with
    40/20 N hysteresis and 10 ms debounce every heel strike is found once, stamped within the
    time the GRF takes to rise through the band (a few % of the cycle) and recognised one
    debounce later."""
    person, end = _person(period, mass)
    truth = person.heel_strikes(np.arange(0.0, end, T))[:-1]
    _, events = _run(DetectorParams('contact'), person, end, np.random.default_rng(1), 20.0)
    err, lat = _heel_strike_errors(events, truth)
    assert np.all(np.abs(err) < 0.03 * period + 0.01)
    assert np.all(lat - err >= 0.01 - 1e-9)  # the debounce: recognised 10 ms after its stamp
    # toe offs too, one per cycle (the last cycle's as well)
    assert sum(e.kind == EventKind.TOE_OFF for e in events) == len(truth) + 1


def test_single_threshold_without_debounce_chatters() -> None:
    """The control case: the same noise with no hysteresis band and no debounce gives extra
    heel strikes (the test above would fail without them)."""
    person, end = _person(1.3)
    _, events = _run(DetectorParams('contact', on_threshold_n=30.0, off_threshold_n=29.999,
                                    debounce_s=0.0), person, end, np.random.default_rng(1), 20.0)
    hs = [e for e in events if e.kind == EventKind.HEEL_STRIKE]
    assert len(hs) > 8


@pytest.mark.parametrize('period', [1.0, 2.0, 3.0])
def test_kinematic_detector_finds_heel_strike_from_the_knee_alone(period) -> None:
    """No foot sensor: heel strike where the extending knee stops extending near full
    extension (the data's knee reaches 0 deg at 98-99 %, before the GRF's heel strike at 0 %),
    with IMU noise on the angle (0.5 deg) and the rate (0.05 rad/s) filtered."""
    person, end = _person(period)
    truth = person.heel_strikes(np.arange(0.0, end, T))[:-1]
    _, events = _run(DetectorParams('kinematic'), person, end, np.random.default_rng(2),
                     angle_noise_rad=math.radians(0.5), rate_noise=0.05)
    err, _ = _heel_strike_errors(events, truth)
    assert np.all(np.abs(err) < 0.05 * period)


def test_time_detector_is_the_clock_and_misses_a_person_who_slows_down() -> None:
    person, end = _person(1.6)
    truth = person.heel_strikes(np.arange(0.0, end, T))[:-1]
    _, events = _run(DetectorParams('time', period_s=1.3), person, end)
    hs = np.array([e.t_s for e in events if e.kind == EventKind.HEEL_STRIKE])
    assert abs(hs[3] - truth[3]) > 0.5  # drifts by 0.3 s per cycle


def test_detector_parameters_are_validated() -> None:
    with pytest.raises(ParameterError, match='hysteresis'):
        DetectorParams('contact', on_threshold_n=10, off_threshold_n=20).validate()
    with pytest.raises(ParameterError, match='kind'):
        DetectorParams('psychic').validate()


def test_estimator_follows_a_speed_change_within_two_cycles_and_ignores_bounces() -> None:
    est = CadenceEstimator(EstimatorParams(), 1.3)
    t = 0.0
    for _ in range(4):
        est.heel_strike(t)
        t += 1.3
    assert est.heel_strike(t - 1.3 + 0.1) is None  # a bounce 0.1 s after the last one
    for _ in range(2):
        est.heel_strike(t)
        t += 1.0
    est.heel_strike(t)
    assert est.period_s == pytest.approx(1.0, abs=0.02)
    # a pause restarts: no interval from it
    upd = est.heel_strike(t + 6.0)
    assert upd is not None and upd.interval_s is None


@pytest.mark.parametrize('kind', ['contact', 'kinematic'])
def test_event_contact_is_the_stance_the_detector_sees(kind) -> None:
    """The contact state made from a detector's events (what the gait_phase node feeds its phase
    estimate with) agrees with the person's true stance except for one latency after each edge:
    more than 97 % of the samples (the kinematic heel strike comes ~1 % early, its toe off at
    26 deg ~1 % late)."""
    from csea_ros.gait.detectors import EventContact
    person, end = _person(1.3)
    t = np.arange(0.0, end, T)
    truth = person.contact(t)
    force = person.vertical_force_n(t)
    knee, rate = person.knee(t)
    ec = EventContact(DetectorParams(kind), T, initial=True)
    got = np.array([ec.update(GaitSample(float(t[i]), float(force[i]), float(knee[i]),
                                         float(rate[i]))) for i in range(t.size)])
    assert np.mean(got == truth) > 0.97
