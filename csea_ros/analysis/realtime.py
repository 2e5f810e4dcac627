"""Figures of a real-time run on the plant's own time base: every plant sample, the reference at
its stamp from the recorded trajectory segments.

The regular columns (:mod:`csea_ros.analysis.columns`) are built on the controller's answers;
while the controller is stopped there are none, so an excursion of the knee during a controller
stall would not show there.  These figures take every ``sim/ground_truth`` sample instead and
sample the recorded ``reference_trajectory`` at its stamp with the controller's own
:class:`~csea_ros.model.trajectory.ReferenceBuffer`.  No rclpy.
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..model.control import ReferencePoint
from ..model.plant_io import GROUND_TRUTH_FIELDS
from ..model.trajectory import ReferenceBuffer, ReferenceSegment
from .bag import Run

_SEGMENT_ROWS = ('knee_angle', 'knee_velocity', 'knee_acceleration', 'knee_torque',
                 'knee_torque_rate', 'knee_torque_accel', 'actuator_angle', 'actuator_velocity',
                 'actuator_acceleration')
# an actuator closer than this to its setpoint counts as tracking again after a stall (rad)
RECOVERED_ERROR_RAD = math.radians(1.5)


def _truth(run: Run) -> dict[str, np.ndarray]:
    return {f: np.asarray(run.series('sim/ground_truth', f'data[{i}]')[1], dtype=float)
            for i, f in enumerate(GROUND_TRUTH_FIELDS)}


def _segments(run: Run) -> list[ReferenceSegment]:
    """The recorded ``reference_trajectory`` segments in stamp order."""
    out = []
    for _t, m in run.messages('reference_trajectory'):
        period = float(m.cycle_period_s)
        out.append(ReferenceSegment(
            m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec,
            int(round(float(m.sample_period_s) * 1e9)),
            np.array([np.asarray(getattr(m, f), dtype=float) for f in _SEGMENT_ROWS]),
            np.asarray(m.progress, dtype=float), np.asarray(m.ground_contact_expected, dtype=bool),
            period if period > 0 else math.inf))
    return sorted(out, key=lambda seg: seg.start_ns)


def reference_at(run: Run, stamps_ns: np.ndarray) -> list[ReferencePoint | None]:
    """The reference the controller had at each stamp (ascending or not): every segment that
    started at or before the stamp, the newest winning, as the controller's buffer holds it."""
    segs = _segments(run)
    order = np.argsort(stamps_ns, kind='stable')
    out: list[ReferencePoint | None] = [None] * len(stamps_ns)
    buf = ReferenceBuffer()
    j = 0
    for i in order.tolist():
        s = int(stamps_ns[i])
        while j < len(segs) and segs[j].start_ns <= s:
            buf.insert(segs[j])
            j += 1
        out[i] = buf.sample(s)
    return out


def plant_time_figures(run: Run, pauses: list[dict[str, Any]] | None = None,
                       settle_s: float = 0.2) -> dict[str, Any]:
    """Whole-run figures of a real-time ``sim_plant`` run (degrees for people, else SI):

    ``knee_error_max_deg`` / ``actuator_error_max_deg`` over every plant sample from
    ``settle_s`` after the first reference on; ``knee_angle_range_deg`` [min, max];
    ``torque_step_max_nm``: the largest change of the applied torque from one plant period to
    the next, and ``torque_step_max_outside_brake_switch_nm`` away from the brake's switching
    (+-10 ms; per pause only the latter), both only between samples one period apart;
    ``brake_engage_actuator_error_max_deg``: the largest
    |theta_a - theta_a,d| at an
    engagement of the brake (activation rising through 0.5); ``brake_locked_error_max_deg``:
    while the brake holds; ``pauses``: per injected pause (``start_unix_ns``, ``pause_s``) the
    largest knee error from its start to the next pause and ``recovery_s``, the time from its
    end until the actuator error stays below 1.5 deg (None: not before the next pause).
    """
    truth = _truth(run)
    stamps = (truth['stamp_sec'].astype(np.int64) * 1_000_000_000
              + truth['stamp_nanosec'].astype(np.int64))
    order = np.argsort(stamps, kind='stable')
    stamps = stamps[order]
    truth = {k: v[order] for k, v in truth.items()}
    n = stamps.size
    knee_d = np.full(n, np.nan)
    act_d = np.full(n, np.nan)
    for i, rp in enumerate(reference_at(run, stamps)):
        if rp is not None:
            knee_d[i], act_d[i] = rp.knee[0], rp.actuator[0]
    have = np.isfinite(knee_d)
    if not np.any(have):
        raise ValueError('no plant sample lies within the recorded reference')
    first = stamps[np.argmax(have)] + int(settle_s * 1e9)
    use = have & (stamps >= first)
    knee_err = np.abs(truth['knee_angle'] - knee_d)
    act_err = np.abs(truth['actuator_angle'] - act_d)
    applied = truth['applied_torque']
    act = truth['brake_activation']
    engage = np.flatnonzero((act[1:] > 0.5) & (act[:-1] <= 0.5)) + 1
    engage = engage[use[engage]]
    locked = use & (truth['brake_locked'] > 0.5)
    # torque steps away from the brake's switching (+-10 ms): at a release the motor takes the
    # spring's load over in one period by design (the FSM of section 6.3), which is not a stall
    switching = np.zeros(n, dtype=bool)
    # (while the activation moves at all: a brake that engages in the run's last periods never
    # reaches 0.5 in the data)
    changes = np.flatnonzero(np.abs(np.diff(act)) > 1e-6)
    near = int(round(0.01 / max(float(np.median(np.diff(stamps))) * 1e-9, 1e-6)))
    for c in changes.tolist():
        switching[max(0, c - near):c + near + 2] = True
    steps = np.abs(np.diff(applied))
    # only between samples one period apart: a sample the recorder lost (or a late plant tick)
    # would make two periods' change look like one
    gap_ns = np.diff(stamps)
    one_period = gap_ns <= 1.5 * float(np.median(gap_ns))
    step_ok = use[1:] & use[:-1] & ~switching[1:] & ~switching[:-1] & one_period

    def deg(x: np.ndarray) -> float | None:
        return float(np.degrees(np.max(x))) if x.size else None

    out: dict[str, Any] = {
        'samples': int(np.sum(use)),
        'knee_error_max_deg': deg(knee_err[use]),
        'actuator_error_max_deg': deg(act_err[use]),
        'knee_angle_range_deg': [float(np.degrees(np.min(truth['knee_angle'][use]))),
                                 float(np.degrees(np.max(truth['knee_angle'][use])))],
        'torque_step_max_nm': float(np.max(np.abs(np.diff(applied[use])))) if np.sum(use) > 1
        else 0.0,
        'torque_step_max_outside_brake_switch_nm': float(np.max(steps[step_ok]))
        if np.any(step_ok) else 0.0,
        'brake_engagements': int(engage.size),
        'brake_engage_actuator_error_max_deg': deg(act_err[engage]),
        'brake_locked_error_max_deg': deg(act_err[locked]),
    }
    per_pause = []
    starts = sorted(int(p['start_unix_ns']) for p in pauses or [])
    for k, p in enumerate(sorted(pauses or [], key=lambda p: int(p['start_unix_ns']))):
        t0 = int(p['start_unix_ns'])
        t_end = t0 + int(float(p['pause_s']) * 1e9)
        t_next = starts[k + 1] if k + 1 < len(starts) else int(stamps[-1]) + 1
        window = use & (stamps >= t0) & (stamps < t_next)
        after = use & (stamps >= t_end) & (stamps < t_next)
        bad = np.flatnonzero(after & (act_err > RECOVERED_ERROR_RAD))
        if not np.any(after):
            recovery = None
        elif bad.size == 0:
            recovery = 0.0
        elif bad[-1] + 1 < n and after[bad[-1] + 1]:
            recovery = float((stamps[bad[-1] + 1] - t_end) * 1e-9)
        else:
            recovery = None
        per_pause.append({'start_unix_ns': t0, 'pause_s': float(p['pause_s']),
                          'knee_error_max_deg': deg(knee_err[window]),
                          'torque_step_max_nm': float(np.max(steps[w]))
                          if np.any(w := step_ok & window[1:]) else 0.0,
                          'recovery_s': recovery})
    out['pauses'] = per_pause
    return out
