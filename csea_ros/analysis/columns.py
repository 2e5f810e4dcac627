"""Evaluation columns from a recorded run: the mapping recorded topics -> the columns of
:data:`csea_ros.model.simulation.LOG_COLUMNS` that :func:`csea_ros.model.evaluation.evaluate`
takes.  Used by ``csea-run`` and ``csea-analyze``; no rclpy import (analysis works without ROS).
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..model.plant_io import GROUND_TRUTH_FIELDS
from ..model.scenario import Scenario
from ..model.simulation import LOG_COLUMNS
from ..recording.topics import RUN_TOPICS, TOPIC_TYPES

END_HOLD_PERIODS, END_HOLD_S = 10, 0.25  # real-time analysis, see hold_on_grid
# The topics csea-run records (and their types): what the evaluation is built from.
RECORD_TOPICS = {name: TOPIC_TYPES[name] for name in RUN_TOPICS}


def _set_reference_row(cols: dict[str, np.ndarray], row_cycle_period: np.ndarray, i: int,
                       rp: Any) -> None:
    row_cycle_period[i] = rp.cycle_period_s
    cols['knee_angle_d'][i], cols['knee_velocity_d'][i] = rp.knee[0], rp.knee[1]
    (cols['actuator_angle_d'][i], cols['actuator_velocity_d'][i],
     cols['actuator_acceleration_d'][i]) = rp.actuator
    cols['torque_ext_d'][i] = rp.torque[0]
    cols['progress'][i] = rp.progress
    cols['cycle_index'][i] = (np.floor(cols['t_s'][i] / rp.cycle_period_s)
                              if math.isfinite(rp.cycle_period_s) else 0.0)


def run_columns(run: Any, scenario: Scenario) -> dict[str, np.ndarray]:
    """Columns of :data:`LOG_COLUMNS` from a recorded run, one row per control step.

    The rows are the ``actuator_command`` samples (one per step, stamped with the sample k T they
    answer); the state, reference, contact and controller figures of the same stamp are joined
    to them (lockstep: exact stamps; real time: the reference sample in use, carried forward by
    its age like the controller does).  Duplicates (a start-up resend) are dropped.
    """
    from ..model.latency import advance_reference

    def stamps(topic: str) -> np.ndarray:
        return run.series(topic, 'header.stamp')[1].astype(np.int64)

    def unique_index(st: np.ndarray) -> dict[int, int]:
        out: dict[int, int] = {}
        for i, s in enumerate(st.tolist()):
            out.setdefault(s, i)
        return out

    period = scenario.params.controller.period_s
    period_ns = int(round(1e9 / scenario.params.controller.rate_hz))
    cmd_st = stamps('actuator_command')
    steps = int(round(scenario.run_duration_s / period))
    idx_cmd = unique_index(cmd_st)
    js_st = stamps('joint_states')
    idx_js = unique_index(js_st)
    rows = sorted(s for s in idx_cmd if s in idx_js)
    realtime = bool(run.series('joint_states', 'header.stamp')[1].size and rows
                    and rows[0] >= 1e15)
    if realtime:  # relative to the plant's first sample
        t_rows = np.array(rows, dtype=np.int64) - min(rows[0], int(js_st.min()))
    else:
        t_rows = np.array(rows, dtype=np.int64)
    k = np.rint(t_rows / period_ns).astype(np.int64)
    keep = k < steps
    rows = [r for r, kp in zip(rows, keep, strict=True) if kp]
    k = k[keep]
    n = len(rows)
    cols: dict[str, np.ndarray] = {c: np.full(n, np.nan) for c in LOG_COLUMNS}
    cols['t_s'] = k * period
    cols['cycle_index'] = np.full(n, -1.0)  # rows before the first reference: no cycle
    row_cycle_period = np.full(n, math.inf)
    ic = np.array([idx_cmd[r] for r in rows], dtype=np.int64)
    ij = np.array([idx_js[r] for r in rows], dtype=np.int64)

    def take(topic: str, fieldname: str, index: np.ndarray) -> np.ndarray:
        return np.asarray(run.series(topic, fieldname)[1], dtype=float)[index]

    cols['actuator_angle_measured'] = np.asarray(run.joint('actuator', 'position')[1])[ij]
    cols['actuator_velocity_measured'] = np.asarray(run.joint('actuator', 'velocity')[1])[ij]
    cols['knee_angle_measured'] = np.asarray(run.joint('knee', 'position')[1])[ij]
    cols['brake_engage'] = take('actuator_command', 'brake_engage', ic)
    cols['torque_command'] = take('actuator_command', 'motor_torque', ic)
    cs_idx = unique_index(stamps('controller_state'))
    isx = np.array([cs_idx.get(r, -1) for r in rows], dtype=np.int64)
    for col, fld in (('fsm_state', 'fsm_state'), ('control_input', 'control_input'),
                     ('torque_impedance', 'torque_impedance'),
                     ('torque_inertia_shaping', 'torque_inertia_shaping'),
                     ('torque_friction', 'torque_friction_compensation'),
                     ('spring_torque_estimate', 'spring_torque_estimate'),
                     ('storage_function', 'storage_function')):
        vals = np.asarray(run.series('controller_state', fld)[1], dtype=float)
        cols[col] = np.where(isx >= 0, vals[np.maximum(isx, 0)], np.nan)
    total = cols['torque_impedance'] + cols['torque_inertia_shaping'] + cols['torque_friction']
    cols['saturated'] = (np.abs(total) > scenario.params.actuator.torque_limit_nm).astype(float)
    gc_idx = unique_index(stamps('ground_contact'))
    contact = np.asarray(run.series('ground_contact', 'contact')[1], dtype=float)
    if realtime and contact.size:
        # real time: contact comes on change plus a heartbeat: the newest at or before the row
        gc_st = stamps('ground_contact')
        order_gc = np.argsort(gc_st, kind='stable')
        jc = np.searchsorted(gc_st[order_gc], np.array(rows, dtype=np.int64), side='right') - 1
        cols['ground_contact'] = np.where(jc >= 0, contact[order_gc[np.maximum(jc, 0)]], np.nan)
    else:
        cols['ground_contact'] = np.array([contact[gc_idx[r]] if r in gc_idx else np.nan
                                           for r in rows])
    # reference: same stamp, else the newest one before, carried forward by its age
    ref_st = stamps('reference')
    ref_fields = ('knee_angle', 'knee_velocity', 'knee_acceleration', 'knee_torque',
                  'knee_torque_rate', 'knee_torque_accel', 'actuator_angle',
                  'actuator_velocity', 'actuator_acceleration', 'progress', 'cycle_period_s')
    ref = {f: np.asarray(run.series('reference', f)[1], dtype=float) for f in ref_fields}
    order = np.argsort(ref_st, kind='stable')
    sorted_st = ref_st[order]
    from ..model.control import ReferencePoint
    # real time with the trajectory recorded: the reference the controller held at each row
    # (exact, also for rows it answered with a fault and so without a reference sample)
    held = None
    if realtime and 'reference_trajectory' in {t.lstrip('/') for t in run.topics}:
        from .realtime import reference_at
        held = reference_at(run, np.array(rows, dtype=np.int64))
    for i, r in enumerate(rows):
        j = int(np.searchsorted(sorted_st, r, side='right')) - 1
        if held is not None:
            rp = held[i]
            if rp is None:
                continue
            _set_reference_row(cols, row_cycle_period, i, rp)
            continue
        if j < 0:
            continue
        m = int(order[j])
        per = ref['cycle_period_s'][m]
        rp = ReferencePoint((ref['knee_angle'][m], ref['knee_velocity'][m],
                             ref['knee_acceleration'][m]),
                            (ref['knee_torque'][m], ref['knee_torque_rate'][m],
                             ref['knee_torque_accel'][m]),
                            (ref['actuator_angle'][m], ref['actuator_velocity'][m],
                             ref['actuator_acceleration'][m]),
                            ref['progress'][m], per if per > 0 else math.inf)
        rp = advance_reference(rp, (r - int(sorted_st[j])) * 1e-9)
        _set_reference_row(cols, row_cycle_period, i, rp)
    # ground truth (the plant's true state)
    if 'sim/ground_truth' in [t.lstrip('/') for t in run.topics] or \
            '/sim/ground_truth' in run.topics:
        data = [np.asarray(run.series('sim/ground_truth', f'data[{i}]')[1], dtype=float)
                for i in range(len(GROUND_TRUTH_FIELDS))]
        truth = dict(zip(GROUND_TRUTH_FIELDS, data, strict=True))
        if realtime and 'stamp_sec' in truth:
            # real time: the plant's step count is not the row's period index (late ticks,
            # the bridge's SYNC timing); the truth carries the stamp of its joint state
            t_st = (truth['stamp_sec'].astype(np.int64) * 1_000_000_000
                    + truth['stamp_nanosec'].astype(np.int64))
            st_idx = unique_index(t_st)
            ig = np.array([st_idx.get(r, -1) for r in rows], dtype=np.int64)
        else:
            step_idx: dict[int, int] = {}
            for i, s in enumerate(truth['step'].astype(np.int64).tolist()):
                step_idx.setdefault(s, i)
            ig = np.array([step_idx.get(int(kk), -1) for kk in k], dtype=np.int64)
        ok = ig >= 0
        for col, fld in (('actuator_angle', 'actuator_angle'),
                         ('actuator_velocity', 'actuator_velocity'),
                         ('knee_angle', 'knee_angle'), ('knee_velocity', 'knee_velocity'),
                         ('brake_locked', 'brake_locked'),
                         ('brake_activation', 'brake_activation'),
                         ('spring_torque', 'spring_torque'), ('load_torque', 'load_torque'),
                         ('disturbance_torque', 'disturbance_torque')):
            cols[col] = np.where(ok, truth[fld][np.maximum(ig, 0)], np.nan)
    else:  # no ground truth: the measured state stands in
        cols['actuator_angle'] = cols['actuator_angle_measured']
        cols['actuator_velocity'] = cols['actuator_velocity_measured']
        cols['knee_angle'] = cols['knee_angle_measured']
    if realtime:
        return hold_on_grid(cols, k, steps, period, row_cycle_period)
    return cols


def hold_on_grid(cols: dict[str, np.ndarray], k: np.ndarray, steps: int, period_s: float,
                 cycle_period_s: np.ndarray) -> dict[str, np.ndarray]:
    """Real time: the rows on the control-period grid k T (k = 0 .. steps - 1 from the plant's
    first sample), each grid point the newest complete row at or before it (zero-order hold, as
    the plant holds a command until the next one).  A real-time controller answers fewer samples
    than the plant takes (best-effort newest-only input, stalls), so the raw rows have gaps; the
    evaluation expects one row per period.  Complete = every column the evaluation needs is
    finite (rows before the first reference are left out); grid points before the first
    complete row are dropped, none is held past the last row by more than one period (except
    into the last END_HOLD_PERIODS periods or END_HOLD_S of the run, which the plant ends
    without waiting for answers, maybe after a stall).  Every held row keeps its own error
    (truth and reference at its stamp), so holding adds no error; missed periods are in
    ``graph.plant_timing``."""
    from ..model.evaluation import REQUIRED_COLUMNS
    need = [c for c in REQUIRED_COLUMNS if c in cols and c != 'cycle_index']
    ok = np.ones(k.size, dtype=bool)
    for c in need:
        ok &= np.isfinite(np.asarray(cols[c], dtype=float))
    src = np.flatnonzero(ok)
    if src.size == 0:
        return cols
    ks = k[src]
    grid = np.arange(steps, dtype=np.int64)
    j = np.searchsorted(ks, grid, side='right') - 1
    # the plant stops within a period of the end, its last samples unanswered: the last row is
    # held to the end of the run when it is that close (a gap inside the run is not filled)
    end_hold = max(END_HOLD_PERIODS, int(math.ceil(END_HOLD_S / period_s)))
    tail = steps - 1 if ks[-1] >= steps - 1 - end_hold else ks[-1] + 1
    keep = (j >= 0) & (grid <= tail)
    sel = src[j[keep]]
    out = {c: np.asarray(v)[sel] for c, v in cols.items()}
    out['t_s'] = grid[keep] * period_s
    per = np.asarray(cycle_period_s, dtype=float)[sel]
    periodic = np.isfinite(per) & (per > 0)
    out['cycle_index'] = np.where(periodic, np.floor(out['t_s'] / np.where(periodic, per, 1.0)),
                                  0.0)
    return out


