"""Eq 4.4-4.7 (Table 4.3): closed-form optima, invariants, and the global-optimum claim."""
import math

import numpy as np
import pytest

from csea_ros.design.gait_input import sample_cycle, shipped_gait
from csea_ros.design.no_inertia import THETA0_BOUND_RAD, optimise_no_inertia, power_no_inertia
from csea_ros.design.objectives import objectives

from .helpers import sine_gait, spring_gait

A, B, PHI = 0.5, 0.3, math.radians(150.0)


def test_sine_gait_optimum_in_closed_form():
    """theta = A sin, tau = B sin(. + phi): theta_a' = w (A + u B e^{i phi}) in phasors, so the
    oscillating part of P vanishes relative to its mean when u = -A cos(phi) / B; there P keeps
    its sign and E_gc reaches its lower bound |E_rec| = pi A B |sin phi| (E_gc >= |E_rec|)."""
    c = sample_cycle(sine_gait(A, B, PHI).model, 1.3, 1.0, 400)
    res = optimise_no_inertia(c, parallel=False)
    k_star = B / (A * abs(math.cos(PHI)))
    e_star = math.pi * A * B * abs(math.sin(PHI))
    # E_gc is flat to third order in u - u* there (the two kinks' first-order terms cancel:
    # B w |delta| from the oscillation, -B w |delta| from the mean's arcsine), so the location is
    # resolved less sharply than the value: 1e-3 on k_s, 1e-7 on E_gc.
    assert res['E_gc'].stiffness_nm_per_kg_rad == pytest.approx(k_star, rel=1e-3)
    assert res['E_gc'].value == pytest.approx(e_star, rel=1e-7)
    assert abs(res['E_gc_rec'].value) == pytest.approx(e_star, rel=1e-9)
    # P_max = mean + amplitude = (w B / 2) (A sin phi + |A + u B e^{i phi}|), least at the same u
    # a quadratic minimum (|A + u B e^{i phi}| is smooth there): k_s only to ~sqrt of the
    # value's resolution (400 samples per cycle for the max)
    assert res['P_max'].stiffness_nm_per_kg_rad == pytest.approx(k_star, rel=1e-2)
    w = 2 * math.pi / 1.3
    assert res['P_max'].value == pytest.approx(w * A * B * math.sin(PHI), rel=1e-4)


def test_spring_that_carries_the_whole_torque():
    k = 4.0
    c = sample_cycle(spring_gait(k).model, 1.3, 1.0, 400)
    res = optimise_no_inertia(c, parallel=False)
    assert res['E_gc'].stiffness_nm_per_kg_rad == pytest.approx(k, rel=1e-4)
    # theta_a is constant at k_s = K: the actuator does no work at all
    assert res['E_gc'].value < 1e-6 * objectives(c.torque[0] * c.knee[1], c.dt_s)['E_gc']


def test_recuperated_energy_independent_of_every_parameter():
    c = sample_cycle(shipped_gait().model, 1.3, 1.0, 500)
    knee = float(np.sum(c.torque[0] * c.knee[1]) * c.dt_s)
    rng = np.random.default_rng(1)
    ks = rng.uniform(0.1, 100, 50)
    kp = rng.uniform(0, 100, 50)
    off = rng.uniform(-THETA0_BOUND_RAD, THETA0_BOUND_RAD, 50)
    e = objectives(power_no_inertia(c, ks, kp, off), c.dt_s)
    assert np.allclose(e['E_gc_rec'], knee, rtol=0, atol=1e-9 * np.max(e['E_gc']))
    assert np.allclose(e['E_gc'], e['E_gc_pos'] - e['E_gc_neg'])


def test_no_random_feasible_point_beats_the_optimum():
    """The LP per k_s is exact; a random search over the box never does better."""
    c = sample_cycle(shipped_gait().model, 1.3, 1.0, 400)
    res = optimise_no_inertia(c, parallel=True)
    rng = np.random.default_rng(7)
    n = 3000
    ks = np.exp(rng.uniform(math.log(0.05), math.log(50), n))
    kp = np.exp(rng.uniform(math.log(1e-3), math.log(20), n))
    off = rng.uniform(-THETA0_BOUND_RAD, THETA0_BOUND_RAD, n)
    e = objectives(power_no_inertia(c, ks, kp, off), c.dt_s)
    for name in ('E_gc', 'E_gc_pos', 'P_max'):
        assert np.min(e[name]) >= res[name].value * (1 - 1e-9), name
    # and the optimum's own parameters reproduce its value
    d = res['E_gc']
    p = power_no_inertia(c, d.stiffness_nm_per_kg_rad, d.parallel_nm_per_kg_rad, d.offset_rad)
    assert objectives(p, c.dt_s)['E_gc'] == pytest.approx(d.value, rel=1e-6)
    # the SPEA can only improve on the SEA (k_p = 0 is feasible)
    assert d.value <= optimise_no_inertia(c, parallel=False)['E_gc'].value + 1e-12
    assert res['E_gc_neg'].on_edge  # unbounded below: reported on the box's edge
