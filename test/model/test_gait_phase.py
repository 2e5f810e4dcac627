"""Gait-phase detection from contact and knee velocity (csea_ros.model.gait_phase)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from csea_ros.model.gait_phase import (
    GaitPhaseDetector,
    GaitPhaseParams,
    Phase,
    phase_from_progress,
)
from csea_ros.model.params import ParameterError
from csea_ros.model.scenario import load_scenario
from csea_ros.model.simulation import prepare_run


def test_synthetic_cycles() -> None:
    det = GaitPhaseDetector(GaitPhaseParams())
    dt, period = 1e-3, 1.2
    phases, estimates = [], []
    for k in range(int(3.5 * period / dt)):
        t = k * dt
        x = (t % period) / period
        contact = x < 0.6
        vel = math.sin(2 * math.pi * (x - 0.6) / 0.4) if not contact else 0.0
        e = det.update(t, contact, vel)
        phases.append(e.phase)
        estimates.append(e)
    assert phases[0] == Phase.STANCE  # starts in contact: first heel strike at t = 0
    last = estimates[-1]
    assert last.cycle_count == 3
    assert last.cycle_period_s == pytest.approx(period, abs=1.5e-3)
    assert 0.0 <= min(e.progress for e in estimates) and max(e.progress for e in estimates) < 1
    seq = [p for i, p in enumerate(phases) if i == 0 or p != phases[i - 1]]
    assert seq[:4] == [Phase.STANCE, Phase.SWING_FLEXION, Phase.SWING_EXTENSION, Phase.STANCE]


def test_contact_bounce_does_not_restart_the_cycle() -> None:
    det = GaitPhaseDetector(GaitPhaseParams(min_cycle_period_s=0.5))
    det.update(0.0, True, 0.0)
    det.update(0.3, False, 0.5)
    det.update(0.31, True, 0.0)  # too early: a bounce, not a heel strike
    e = det.update(0.32, True, 0.0)
    assert e.cycle_count == 0 and e.progress == pytest.approx(0.32 / 1.3)


def test_unknown_before_first_heel_strike() -> None:
    det = GaitPhaseDetector(GaitPhaseParams())
    e = det.update(0.0, False, 0.3)
    assert e.phase == Phase.UNKNOWN and e.progress == 0.0 and e.cycle_period_s == 0.0
    with pytest.raises(ValueError):
        det.update(0.1, False, math.inf)


def test_on_the_thesis_run_matches_contact_signal() -> None:
    setup = prepare_run(load_scenario('thesis_sim', [('cycles', 3)]))
    det = GaitPhaseDetector(GaitPhaseParams())
    knee_v = setup.ref.knee[1]
    out = [det.update(float(t), bool(c), float(v))
           for t, c, v in zip(setup.t, setup.contact, knee_v, strict=True)]
    stance = np.array([e.phase == Phase.STANCE for e in out])
    assert np.array_equal(stance, setup.contact)
    assert out[-1].cycle_period_s == pytest.approx(1.3, abs=2e-3)


@pytest.mark.parametrize('kwargs', [dict(min_cycle_period_s=-1.0),
                                    dict(min_cycle_period_s=3.0, max_cycle_period_s=2.0),
                                    dict(initial_cycle_period_s=math.nan),
                                    dict(extension_velocity_rad_per_s=-0.1)])
def test_invalid_parameters(kwargs: dict) -> None:
    with pytest.raises(ParameterError):
        GaitPhaseParams(**kwargs).validate()


def test_phase_from_progress() -> None:
    assert phase_from_progress(0.1, 0.5, 0.75) == Phase.STANCE
    assert phase_from_progress(0.6, 0.5, 0.75) == Phase.SWING_FLEXION
    assert phase_from_progress(0.8, 0.5, 0.75) == Phase.SWING_EXTENSION
    assert phase_from_progress(math.nan, 0.5, 0.75) == Phase.UNKNOWN
