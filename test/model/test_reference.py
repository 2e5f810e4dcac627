"""Reference generation: Eq 6.24, analytic derivatives, scaling, test trajectories (section 7.1)."""
import math

import numpy as np
import pytest

from csea_ros.model.gait import load_gait_model
from csea_ros.model.reference import (
    GaitTorque,
    GaitTrajectory,
    HoldTrajectory,
    LockedStanceReference,
    PendulumTorque,
    Reference,
    SineTrajectory,
)
from csea_ros.paths import gait_model_path

GAIT = load_gait_model(gait_model_path())


def _fd(fun, t, h=1e-5):
    return (fun(t + h) - fun(t - h)) / (2 * h)


def _check_derivatives(ref, t):
    s = ref.evaluate(t)
    for name in ('knee', 'torque', 'actuator'):
        arr = getattr(s, name)
        for k in (1, 2):
            fd = _fd(lambda x, n=name, k=k: getattr(ref.evaluate(x), n)[k - 1], t)
            scale = np.max(np.abs(arr[k])) + 1e-12
            np.testing.assert_allclose(arr[k], fd, atol=1e-5 * scale, err_msg=f'{name}[{k}]')


def test_eq_6_24_and_derivatives_for_the_orthosis():
    ref = Reference(GaitTrajectory(GAIT, 1.3), GaitTorque(GAIT, 1.3, 75.0), 296.0)
    t = np.linspace(0.01, 2.5, 300)
    s = ref.evaluate(t)
    np.testing.assert_allclose(s.actuator, s.knee + s.torque / 296.0)
    _check_derivatives(ref, t)


def test_body_mass_and_cycle_time_scaling():
    a = Reference(GaitTrajectory(GAIT, 1.0), GaitTorque(GAIT, 1.0, 60.0), 296.0).evaluate(0.3)
    b = Reference(GaitTrajectory(GAIT, 2.0), GaitTorque(GAIT, 2.0, 90.0), 296.0).evaluate(0.6)
    assert b.knee[0] == pytest.approx(a.knee[0])
    assert b.knee[1] == pytest.approx(a.knee[1] / 2.0)
    assert b.knee[2] == pytest.approx(a.knee[2] / 4.0)
    assert b.torque[0] == pytest.approx(a.torque[0] * 1.5)
    assert b.progress == pytest.approx(0.3) and a.progress == pytest.approx(0.3)


def test_pendulum_torque_section_7_5_and_its_derivatives():
    traj = GaitTrajectory(GAIT, 3.33, max_angle_rad=math.radians(30))
    ref = Reference(traj, PendulumTorque(0.4943, 1.2806 * 9.81), 269.95)
    t = np.linspace(0.05, 6.0, 400)
    s = ref.evaluate(t)
    assert np.rad2deg(s.knee[0]).max() == pytest.approx(30.0, abs=0.05)
    expected = 0.4943 * s.knee[2] + 1.2806 * 9.81 * np.sin(s.knee[0])
    np.testing.assert_allclose(s.torque[0], expected)
    _check_derivatives(ref, t)


def test_sine_trajectory_is_analytic():
    traj = SineTrajectory(math.radians(10), 0.5)
    t = np.linspace(0, 4, 101)
    d = traj.derivatives(t, 4)
    w = math.pi
    np.testing.assert_allclose(d[0], math.radians(10) * np.sin(w * t), atol=1e-12)
    np.testing.assert_allclose(d[2], -w ** 2 * d[0], atol=1e-12)
    np.testing.assert_allclose(d[4], w ** 4 * d[0], atol=1e-10)


def test_hold_has_zero_derivatives_and_gravity_torque():
    ref = Reference(HoldTrajectory(0.2), PendulumTorque(0.5, 12.0), 270.0)
    s = ref.evaluate(np.array([0.0, 1.0]))
    np.testing.assert_allclose(s.knee[1:], 0.0)
    np.testing.assert_allclose(s.torque[0], 12.0 * math.sin(0.2))
    np.testing.assert_allclose(s.actuator[0], 0.2 + 12.0 * math.sin(0.2) / 270.0)


def test_locked_stance_reference_holds_during_stance_and_keeps_eq_6_24():
    ref = LockedStanceReference(GAIT, 1.3, 75.0, 296.0, 0.5)
    t = np.linspace(0.0, 1.3, 1301)
    s = ref.evaluate(t)
    np.testing.assert_allclose(s.actuator, s.knee + s.torque / 296.0, atol=1e-12)
    stance = (s.progress > 0.08) & (s.progress < 0.45)
    # Held: what remains is the 8th-order fit's ripple (section 4.3 mentions it), < 1 deg.
    assert np.ptp(s.actuator[0][stance]) < math.radians(1.0)
    assert np.mean(s.actuator[0][stance]) == pytest.approx(ref.lock_angle_rad,
                                                           abs=math.radians(0.3))
    _check_derivatives(ref, np.linspace(0.01, 2.0, 200))


@pytest.mark.parametrize('bad', [dict(cycle_period_s=0.0), dict(cycle_period_s=float('nan'))])
def test_bad_reference_parameters(bad):
    with pytest.raises(ValueError):
        GaitTrajectory(GAIT, **bad)
    with pytest.raises(ValueError):
        SineTrajectory(0.1, 0.0)
