"""Fourier model of the gait data (section 4.1)."""
import numpy as np
import pytest
import yaml

from csea_ros.cli import fit_gait
from csea_ros.model.fourier import BASE_FREQUENCY_RAD_PER_PERCENT, FourierSeries, fit_gait_cycle
from csea_ros.model.gait import load_gait_model, read_mean_csv
from csea_ros.paths import gait_csv_path, gait_model_path


def test_base_frequency_is_the_thesis_value():
    assert BASE_FREQUENCY_RAD_PER_PERCENT == pytest.approx(0.0628, abs=5e-5)  # Appendix A.1


def test_fit_recovers_a_known_series_exactly():
    rng = np.random.default_rng(1)
    truth = FourierSeries(0.3, tuple(rng.normal(0, 0.1, 8)), tuple(rng.normal(0, 0.1, 8)))
    pct = np.arange(0.0, 101.0)
    fit = fit_gait_cycle(pct, truth(pct))
    # The only error is the cubic spline between the 1 % samples: for the 8th harmonic
    # (w h = 0.5 rad per sample) the spline error bound (w h)^4 / 384 is 1.6e-4 of its amplitude.
    tol = 2e-4 * max(np.max(np.abs(truth.a)), np.max(np.abs(truth.b)))
    assert fit.series.a0 == pytest.approx(truth.a0, abs=tol)
    np.testing.assert_allclose(fit.series.a, truth.a, atol=tol)
    np.testing.assert_allclose(fit.series.b, truth.b, atol=tol)
    # ... and a coarse fit must not pass: dropping a harmonic shows up far above tol.
    assert fit_gait_cycle(pct, truth(pct), order=7).rms_error > 10 * tol


@pytest.mark.parametrize('order', [1, 2])
def test_analytic_derivatives_match_finite_differences(order):
    model = load_gait_model(gait_model_path())
    x = np.linspace(1.0, 99.0, 97)
    h = 1e-3
    d = model.angle.derivatives(x, order)
    lower = model.angle.derivatives(x - h, order - 1)[order - 1]
    upper = model.angle.derivatives(x + h, order - 1)[order - 1]
    fd = (upper - lower) / (2 * h)
    # Central-difference error is h^2/6 f''' <= h^2/6 * max|f'''| ~ 1e-10 here.
    np.testing.assert_allclose(d[order], fd, atol=1e-7 * np.max(np.abs(d[order])) + 1e-9)


def test_time_scaling_of_derivatives():
    model = load_gait_model(gait_model_path())
    t = np.linspace(0.0, 1.3, 50)
    d = model.angle_derivatives(t, 1.3, 2)
    raw = model.angle.derivatives(100 * t / 1.3, 2)
    np.testing.assert_allclose(d[1], raw[1] * 100 / 1.3)
    np.testing.assert_allclose(d[2], raw[2] * (100 / 1.3) ** 2)
    tau = model.torque_derivatives(t, 1.3, 75.0, 1)
    np.testing.assert_allclose(tau[0], 75.0 * model.torque_per_kg(100 * t / 1.3))


def test_fit_error_against_the_data():
    """The 8th-order fit stays well inside the spread between subjects (SD column)."""
    samples = read_mean_csv(gait_csv_path())
    model = load_gait_model(gait_model_path())
    err_angle = model.angle(samples.percent) - samples.knee_angle_rad
    err_torque = model.torque_per_kg(samples.percent) - samples.knee_torque_nm_per_kg
    data = np.genfromtxt(gait_csv_path(), delimiter=',', names=True)
    assert np.sqrt(np.mean(err_angle ** 2)) < 0.1 * np.deg2rad(np.mean(data['knee_angle_sd']))
    assert np.sqrt(np.mean(err_torque ** 2)) < 0.2 * np.mean(data['knee_moment_sd'])
    assert model.angle_rms_error_rad == pytest.approx(np.sqrt(np.mean(err_angle ** 2)), rel=1e-6)


def test_sign_convention_flexor_torque_positive():
    """PROVENANCE.md: after the flip the stance peak is ~0.33 and the swing peak ~0.29 N m/kg."""
    model = load_gait_model(gait_model_path())
    x = np.linspace(0, 100, 1001)
    tau = model.torque_per_kg(x)
    assert tau[(x > 40) & (x < 64)].max() == pytest.approx(0.33, abs=0.03)
    assert tau[x > 85].max() == pytest.approx(0.29, abs=0.03)
    assert np.rad2deg(model.angle(x)).max() == pytest.approx(59, abs=2)


def test_command_regenerates_the_committed_file(tmp_path):
    out = tmp_path / 'fit.yaml'
    assert fit_gait.main(['--out', str(out)]) == 0
    fresh = yaml.safe_load(out.read_text())
    committed = yaml.safe_load(gait_model_path().read_text())
    assert fresh == committed


def test_bad_csv_is_reported(tmp_path):
    bad = tmp_path / 'bad.csv'
    bad.write_text('percent,knee_angle_deg\n0,1\n')
    assert fit_gait.main(['--csv', str(bad), '--out', str(tmp_path / 'x.yaml')]) == 2
    assert not (tmp_path / 'x.yaml').exists()
