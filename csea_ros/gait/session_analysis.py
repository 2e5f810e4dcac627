"""Figures of a walking session (csea-run of a scenario with a ``session``), from the run's
columns (:data:`csea_ros.model.simulation.LOG_COLUMNS`).  Pure numpy.

* Cycles come from the reference's own progress (a wrap from ~1 to ~0 starts one), not from a
  fixed period: the cadence changes.  Standing samples (the progress does not move) belong to
  no cycle.  A cycle is complete when it runs from below 2 % to above 98 % without standing.
  Every complete cycle is analysed with :func:`csea_ros.model.evaluation.evaluate` (the same
  figures as any run).
* Segments: the time between two events of the session (a walk, a change of cadence, a stop);
  per segment the person's cycle period, the cycles that started in it and their worst knee and
  actuator errors.
* Torque steps: the largest change of the motor torque command from one control period to the
  next, away from the brake's switching (20 ms after the brake command changes: the stance law
  u = 0 of Eq 6.34 and its blend), over the run and within 0.5 s after every event.
* FSM consistency: while walking the brake FSM runs 1 -> 2 -> 3 -> 1 only (section 6.3), and
  while standing it stays in state 1 (brake locked).
"""
from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from ..model.evaluation import evaluate
from ..model.params import SystemParams
from .person import SessionPlan

ALLOWED = {(1, 2), (2, 3), (3, 1)}
BRAKE_SWITCH_S = 0.02


def session_cycles(t: np.ndarray, progress: np.ndarray) -> tuple[np.ndarray, list[int]]:
    """(cycle index per sample, -1 standing; complete cycles)."""
    p = np.asarray(progress, dtype=float)
    # a sample moves when the next one has another progress (the sample that lands on the heel
    # strike of a stop already stands; the first of a walk already moves)
    moving = np.zeros(p.shape, dtype=bool)
    moving[:-1] = p[1:] != p[:-1]
    if p.size > 1:
        moving[-1] = moving[-2]
    wraps = np.zeros(p.shape, dtype=np.int64)
    wraps[1:] = np.cumsum(np.diff(p) < -0.5)
    # a new walk from standing starts a new cycle too
    starts = np.zeros(p.shape, dtype=np.int64)
    starts[1:] = np.cumsum(moving[1:] & ~moving[:-1])
    idx = np.where(moving, wraps + starts, -1)
    complete = []
    for c in np.unique(idx[idx >= 0]):
        sel = idx == c
        if p[sel].min() < 0.02 and p[sel].max() > 0.98:
            complete.append(int(c))
    return idx, complete


def fsm_violations(t: np.ndarray, fsm: np.ndarray, standing: np.ndarray) -> list[dict]:
    """Transitions outside 1 -> 2 -> 3 -> 1, and FSM states other than 1 while standing."""
    out = []
    s = np.asarray(fsm, dtype=int)
    change = np.flatnonzero(s[1:] != s[:-1]) + 1
    for i in change:
        a, b = int(s[i - 1]), int(s[i])
        if a != 0 and (a, b) not in ALLOWED:
            out.append({'t_s': float(t[i]), 'from': a, 'to': b})
    bad = standing & (s != 1)
    if np.any(bad):
        first = int(np.flatnonzero(bad)[0])
        out.append({'t_s': float(t[first]), 'standing_in_state': int(s[first]),
                    'samples': int(np.sum(bad))})
    return out


def torque_steps(t: np.ndarray, torque: np.ndarray, brake: np.ndarray,
                 period_s: float) -> np.ndarray:
    """|change of the torque command| per period, NaN within BRAKE_SWITCH_S after the brake
    command changed."""
    step = np.abs(np.diff(torque, prepend=torque[0]))
    switch = np.flatnonzero(np.diff(brake.astype(int), prepend=int(brake[0])) != 0)
    n = int(round(BRAKE_SWITCH_S / period_s))
    mask = np.zeros(t.shape, dtype=bool)
    for i in switch:
        mask[i:i + n + 1] = True
    return np.where(mask, np.nan, step)


def session_figure(cols: Mapping[str, np.ndarray], plan: SessionPlan, path) -> None:
    """Knee angle and its reference, the knee error and the FSM state over the session, the
    events marked; the person's cycle period per segment in the titles of the spans."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    t = np.asarray(cols['t_s'])
    fig, ax = plt.subplots(3, 1, figsize=(12, 7), sharex=True)
    ax[0].plot(t, np.degrees(cols['knee_angle']), lw=0.8, label='knee')
    ax[0].plot(t, np.degrees(cols['knee_angle_d']), '--', lw=0.8, label='reference')
    ax[0].set_ylabel('knee angle (deg)')
    ax[0].legend(loc='upper right', fontsize=8)
    ax[1].plot(t, np.degrees(np.asarray(cols['knee_angle']) - cols['knee_angle_d']), lw=0.8)
    ax[1].set_ylabel('knee error (deg)')
    ax[2].plot(t, cols['fsm_state'], lw=0.8, label='FSM state')
    ax[2].plot(t, cols['progress'], lw=0.8, label='reference progress')
    ax[2].set_ylabel('FSM / progress')
    ax[2].legend(loc='upper right', fontsize=8)
    ax[2].set_xlabel('time (s)')
    for e in plan.events:
        for a in ax:
            a.axvline(e.t_s, color='k', lw=0.6, alpha=0.5)
        label = e.action if e.action == 'stop' else f'{e.action} {e.cycle_period_s:g} s'
        ax[0].text(e.t_s, ax[0].get_ylim()[1], label, fontsize=7, va='top')
    for a in ax:
        a.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def session_summary(cols: Mapping[str, np.ndarray], params: SystemParams, plan: SessionPlan,
                    stability_limit_rad: float, expected_duration_s: float) -> dict:
    t = np.asarray(cols['t_s'], dtype=float)
    idx, complete = session_cycles(t, cols['progress'])
    fixed = dict(cols)
    fixed['cycle_index'] = idx.astype(float)
    summary = evaluate(fixed, params, cycle_period_s=float('nan'), exclude_first_last=False,
                       stability_limit_rad=stability_limit_rad,
                       expected_duration_s=expected_duration_s, complete_cycles=complete)
    # segments between events
    bounds = [e.t_s for e in plan.events] + [float(t[-1]) + 1e-9]
    periods, period = [], 0.0
    for e in plan.events:
        period = 0.0 if e.action == 'stop' else e.cycle_period_s
        periods.append(period)
    segments = []
    cycles = summary['per_cycle']
    for i, e in enumerate(plan.events):
        lo, hi = bounds[i], bounds[i + 1]
        mine = [c for c in cycles if lo <= c['start_s'] < hi]

        def worst(key: str, part: str, mine=mine) -> float | None:
            vals = [c[key][part] for c in mine if c[key][part] is not None]
            return max(vals) if vals else None
        segments.append({'start_s': lo, 'end_s': hi, 'event': e.action,
                         'person_cycle_period_s': periods[i] or None, 'cycles': len(mine),
                         'knee_error_max_deg': {p: worst('knee_error_max_deg', p)
                                                for p in ('stance', 'swing', 'all')},
                         'actuator_error_max_deg': {p: worst('actuator_error_max_deg', p)
                                                    for p in ('stance', 'swing', 'all')}})
    period_s = float(np.median(np.diff(t)))
    steps = torque_steps(t, np.asarray(cols['torque_command'], float),
                         np.asarray(cols['brake_engage']) > 0.5, period_s)
    near = np.zeros(t.shape, dtype=bool)
    for e in plan.events:
        near |= (t >= e.t_s) & (t < e.t_s + 0.5)
    standing = idx < 0
    violations = fsm_violations(t, cols['fsm_state'], standing)
    summary['session'] = {
        'cycles_walked': int(len(np.unique(idx[idx >= 0]))),
        'cycles_complete': len(complete),
        'segments': segments,
        'torque_step_max_nm': float(np.nanmax(steps)),
        'torque_step_max_after_events_nm': float(np.nanmax(np.where(near, steps, np.nan))),
        'fsm_consistent': not violations,
        'fsm_violations': violations[:20],
        'standing_s': float(np.sum(standing) * period_s),
    }
    return summary
