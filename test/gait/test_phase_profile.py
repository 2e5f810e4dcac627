"""The cadence profile (csea_ros.gait.phase_profile) and the phase-driven gait reference."""
from __future__ import annotations

import math

import numpy as np
import pytest

from csea_ros.gait.phase_profile import CadenceProfile
from csea_ros.gait.reference import GaitShape, PhaseGaitReference
from csea_ros.model.gait import load_gait_model
from csea_ros.model.reference import GaitTorque, GaitTrajectory, Reference
from csea_ros.paths import config_dir

GAIT = load_gait_model(config_dir() / 'gait' / 'fukuchi2018_fourier.yaml')
K_S = 296.0


def _numeric_derivative_matches(t: np.ndarray, x: np.ndarray, dx: np.ndarray, tol: float) -> None:
    h = t[1] - t[0]
    central = (x[2:] - x[:-2]) / (2 * h)
    assert np.max(np.abs(central - dx[1:-1])) < tol


def test_ramps_are_c2_even_when_one_starts_inside_another() -> None:
    """phi, phi' and phi'' continuous; the derivatives are the derivatives of phi (central
    differences at 0.1 ms agree to O(h^2 phi''') ~ 1e-6)."""
    prof = CadenceProfile()
    prof.start(0.5, 1 / 1.3)
    prof.change(1.2, 1 / 1.0, 1.0)  # inside the start ramp
    prof.change(1.7, 1 / 2.0, 1.5, end_phase=None)  # inside that one
    prof.stop(3.0)
    t = np.arange(0.0, 8.0, 1e-4)
    phi, dphi, ddphi = prof.evaluate(t)
    _numeric_derivative_matches(t, phi, dphi, 1e-6)
    _numeric_derivative_matches(t, dphi, ddphi, 1e-3)
    assert np.max(np.abs(np.diff(ddphi))) < 1e-2  # no step in phi'' (Hz/s) per 0.1 ms
    assert np.all(dphi >= -1e-9)  # never backwards
    # it stands on an integer (a heel strike) at the end
    assert phi[-1] == pytest.approx(round(phi[-1]), abs=1e-9)
    assert dphi[-1] == 0.0


def test_stop_lands_on_the_next_integer_at_least_half_a_cycle_ahead() -> None:
    prof = CadenceProfile()
    prof.start(0.0, 1.0)
    for t_stop in (3.1, 3.45, 3.55, 3.9):
        p = CadenceProfile()
        p.start(0.0, 1.0)
        phi0 = p.state(t_stop)[0]
        ramp = p.stop(t_stop)
        assert ramp.end_phase == math.ceil(phi0 + 0.5)
        assert p.state(ramp.end_s + 1.0) == (ramp.end_phase, 0.0, 0.0)


def test_a_requested_shift_that_would_walk_backwards_is_reduced() -> None:
    prof = CadenceProfile()
    prof.start(0.0, 1.0)
    ramp = prof.change(2.0, 1.0, 0.5, end_phase=prof.state(2.0)[0] - 0.4,
                       min_cadence_fraction=0.3)
    assert ramp.min_cadence() >= 0.3 - 1e-9
    assert ramp.shift < 0  # still corrects in the asked direction


def test_phase_reference_at_a_constant_cadence_is_the_clock_driven_reference() -> None:
    """phi = t / t_gc gives back Eq 6.24 on the Fourier model of section 4.1."""
    shape = GaitShape(GAIT, 75.0, K_S, None)
    ref = PhaseGaitReference(shape, CadenceProfile(0.0, 1 / 1.3))
    clock = Reference(GaitTrajectory(GAIT, 1.3), GaitTorque(GAIT, 1.3, 75.0), K_S)
    t = np.linspace(0.0, 2.6, 521)
    a, b = ref.evaluate(t), clock.evaluate(t)
    for name in ('knee', 'torque', 'actuator'):
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(a.progress, b.progress, atol=1e-9)


def test_phase_reference_stays_continuous_through_cadence_changes() -> None:
    """Angle, velocity, acceleration and torque of the locked-stance reference: the largest
    change per 1 ms through 1.3 -> 1.0 -> 2.0 s and a stop is what the reference at its fastest
    does anyway (swing at 1.0 s), not a step."""
    shape = GaitShape(GAIT, 75.0, K_S, 0.5)
    prof = CadenceProfile()
    prof.start(0.2, 1 / 1.3)
    prof.change(3.0, 1 / 1.0, 1.0)
    prof.change(6.0, 1 / 2.0, 2.0)
    prof.stop(10.0)
    t = np.arange(0.0, 15.0, 1e-3)
    r = PhaseGaitReference(shape, prof).evaluate(t)
    fast = PhaseGaitReference(shape, CadenceProfile(0.0, 1.0)).evaluate(np.arange(0, 2, 1e-3))
    for name in ('knee', 'actuator', 'torque'):
        got, bound = getattr(r, name), getattr(fast, name)
        for row in range(3 if name != 'torque' else 2):
            step = np.max(np.abs(np.diff(got[row])))
            assert step <= 1.3 * np.max(np.abs(np.diff(bound[row]))) + 1e-9, (name, row)
