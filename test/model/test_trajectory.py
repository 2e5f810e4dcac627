"""The reference as a trajectory (csea_ros.model.trajectory): sampling, replacement, checks."""
from __future__ import annotations

import math

import numpy as np
import pytest

from csea_ros.model.scenario import load_scenario
from csea_ros.model.trajectory import ReferenceBuffer, ReferenceSegment, segment_from_samples

MS = 1_000_000


def _poly_segment(coeffs: np.ndarray, spacing_ns: int, count: int) -> ReferenceSegment:
    """Every row triple (value, rate, acceleration) from one polynomial."""
    t = np.arange(count) * spacing_ns * 1e-9
    p = np.polynomial.Polynomial(coeffs)
    rows = [p(t), p.deriv(1)(t), p.deriv(2)(t)]
    values = np.array(rows * 3)
    return ReferenceSegment(0, spacing_ns, values, np.zeros(count), np.zeros(count, bool),
                            math.inf)


def test_quintic_hermite_reproduces_a_fifth_degree_polynomial_between_samples() -> None:
    """Value, rate and acceleration at both ends fix a quintic: it must come back exactly
    (to rounding) anywhere between two samples; a cubic interpolant would miss it by
    about h^4 |x''''| / 384 = 5e-7 here."""
    coeffs = np.array([0.1, -2.0, 30.0, 400.0, -5e3, 2e4])
    buf = ReferenceBuffer()
    buf.insert(_poly_segment(coeffs, 10 * MS, 5))
    p = np.polynomial.Polynomial(coeffs)
    for t_ns in (1, 3 * MS + 7, 15 * MS, 27 * MS + 123, 39 * MS):
        rp = buf.sample(t_ns)
        t = t_ns * 1e-9
        assert rp.knee[0] == pytest.approx(p(t), abs=1e-12)
        assert rp.knee[1] == pytest.approx(p.deriv(1)(t), abs=1e-9)
        assert rp.knee[2] == pytest.approx(p.deriv(2)(t), abs=1e-6)


def test_on_a_sample_the_values_come_back_unchanged() -> None:
    """Lockstep relies on it: a knot's values bit for bit, not interpolated."""
    sc = load_scenario('thesis_sim')
    ref = sc.build_reference(None)
    t = np.arange(40) * 1e-3
    r = ref.evaluate(t)
    buf = ReferenceBuffer()
    buf.insert(segment_from_samples(0, MS, r, np.zeros(40, bool)))
    for k in (0, 1, 17, 39):
        rp = buf.sample(k * MS)
        assert rp.actuator == (r.actuator[0][k], r.actuator[1][k], r.actuator[2][k])
        assert rp.knee[0] == r.knee[0][k] and rp.torque[0] == r.torque[0][k]
        assert rp.progress == r.progress[k]


def test_gait_reference_between_10_ms_samples_is_within_a_microradian() -> None:
    """The thesis gait (8th-order Fourier series, harmonics up to 8 / 1.3 s) at the default
    10 ms spacing: the quintic's error h^6 |x^(6)| / 46080 is below 1e-6 rad."""
    sc = load_scenario('thesis_sim')
    ref = sc.build_reference(None)
    t_knots = np.arange(0, 2.61, 0.01)
    buf = ReferenceBuffer()
    buf.insert(segment_from_samples(0, 10 * MS, ref.evaluate(t_knots),
                                    np.zeros(t_knots.size, bool)))
    t = np.arange(0, 2.6, 0.0007)
    exact = ref.evaluate(t)
    worst = max(abs(buf.sample(int(round(x * 1e9))).actuator[0] - exact.actuator[0][i])
                for i, x in enumerate(t))
    assert worst < 1e-6


def test_a_newer_segment_replaces_from_its_start_and_the_older_part_stays() -> None:
    a = _poly_segment(np.array([1.0]), 10 * MS, 11)  # constant 1 over 0..100 ms
    b = _poly_segment(np.array([2.0]), 10 * MS, 11)
    b.start_ns = 50 * MS  # constant 2 over 50..150 ms
    buf = ReferenceBuffer()
    buf.insert(a)
    buf.insert(b)
    assert buf.sample(20 * MS).knee[0] == 1.0
    assert buf.sample(60 * MS).knee[0] == 2.0
    assert buf.sample(150 * MS).knee[0] == 2.0
    assert buf.sample(151 * MS) is None and not buf.covers(151 * MS)
    assert buf.end_ns == 150 * MS


def test_knots_after_are_the_segments_own_samples() -> None:
    seg = _poly_segment(np.array([0.0, 1.0]), 10 * MS, 11)
    buf = ReferenceBuffer()
    buf.insert(seg)
    g = buf.knots_after(23 * MS, 5)
    assert g.first_ns == 30 * MS and g.spacing_ns == 10 * MS
    assert g.actuator_angle == pytest.approx([0.03, 0.04, 0.05, 0.06, 0.07])
    assert len(buf.knots_after(95 * MS, 5).t_s) == 1  # only the sample at 100 ms is left
    assert buf.knots_after(200 * MS, 5).t_s == []


@pytest.mark.parametrize('bad', ['nan', 'shape', 'spacing', 'progress', 'period'])
def test_a_malformed_segment_is_refused(bad: str) -> None:
    values = np.zeros((9, 4))
    progress, contact, spacing, period = np.zeros(4), np.zeros(4, bool), MS, 1.3
    if bad == 'nan':
        values[6, 2] = math.nan
    elif bad == 'shape':
        values = np.zeros((8, 4))
    elif bad == 'spacing':
        spacing = 0
    elif bad == 'progress':
        progress = np.zeros(3)
    else:
        period = -1.0
    with pytest.raises(ValueError):
        ReferenceSegment(0, spacing, values, progress, contact, period)
