"""Reference age compensation (csea_ros.model.latency) and the plant's sensor conversions."""
from __future__ import annotations

import math

import numpy as np
import pytest

from csea_ros.model.control import ReferencePoint
from csea_ros.model.latency import (
    advance_reference,
    is_stale,
    reference_is_finite,
    sample_age_s,
)
from csea_ros.model.plant_io import axis_angle_quaternion, measured_efforts, quaternion_angle
from csea_ros.model.scenario import load_scenario
from csea_ros.model.simulation import reference_point


def _point(ref, k: int) -> ReferencePoint:
    return reference_point(ref, k)


def test_zero_age_is_identity() -> None:
    rp = ReferencePoint((0.1, 0.2, 0.3), (1.0, 2.0, 3.0), (0.4, 0.5, 0.6), 0.25, 1.3)
    assert advance_reference(rp, 0.0) is rp


def test_age_compensation_on_the_thesis_gait() -> None:
    """Compensating 1..5 ms of age by the derivatives leaves only the third-order remainder,
    orders of magnitude below the uncompensated error."""
    sc = load_scenario('thesis_sim')
    reference = sc.build_reference(None)
    t = np.arange(0, 1300) * 1e-3
    for age in (1e-3, 2e-3, 5e-3):
        old = reference.evaluate(t)
        new = reference.evaluate(t + age)
        worst_comp = worst_raw = 0.0
        for k in range(0, t.size, 7):
            comp = advance_reference(_point(old, k), age)
            worst_comp = max(worst_comp, abs(comp.actuator[0] - new.actuator[0, k]),
                             abs(comp.knee[0] - new.knee[0, k]))
            worst_raw = max(worst_raw, abs(old.actuator[0, k] - new.actuator[0, k]))
        assert worst_comp < 2e-3 * worst_raw
        assert worst_comp < 1e-5 * (age / 1e-3) ** 3 + 1e-9


def test_progress_wraps_and_non_periodic_holds() -> None:
    rp = ReferencePoint((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.999, 1.0)
    assert advance_reference(rp, 0.002).progress == pytest.approx(0.001)
    hold = ReferencePoint((0.1, 0.0, 0.0), (0.0, 0.0, 0.0), (0.1, 0.0, 0.0), 0.0, math.inf)
    moved = advance_reference(hold, 0.01)
    assert moved.progress == 0.0 and moved.actuator == (0.1, 0.0, 0.0)
    with pytest.raises(ValueError):
        advance_reference(rp, math.nan)


def test_age_and_staleness() -> None:
    assert sample_age_s(2_000_000, 1_000_000) == pytest.approx(1e-3)
    assert sample_age_s(1_000_000, 2_000_000) == 0.0
    assert not is_stale(0.005, 0.005)
    assert is_stale(0.0051, 0.005)
    assert is_stale(math.nan, 1.0)
    bad = ReferencePoint((math.nan, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0, 1.0)
    assert not reference_is_finite(bad)
    ok = ReferencePoint((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0, math.inf)
    assert reference_is_finite(ok)


def test_plant_io() -> None:
    assert measured_efforts(296.0, 0.2, 0.1, 3.0) == (pytest.approx(29.6), 3.0)
    for angle in (-1.0, 0.0, 0.3, 1.2):
        q = axis_angle_quaternion(angle)
        assert math.isclose(sum(c * c for c in q), 1.0)
        assert q[0] == 0.0 and q[2] == 0.0
        assert quaternion_angle(q) == pytest.approx(angle)
    with pytest.raises(ValueError):
        axis_angle_quaternion(0.1, (0.0, 0.0, 0.0))
