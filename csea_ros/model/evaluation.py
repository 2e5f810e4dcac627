"""The evaluation figures of a run (Table 7.3 columns, section 6.4 energies), from arrays.

One implementation for the in-process simulation and for the analysis of recorded MCAP runs.
Keys of the summary (documented in the README):

``cycles`` complete cycles analysed (first and last excluded when ``exclude_first_last``,
section 7.6); ``stable``; ``knee_error_max_deg`` / ``actuator_error_max_deg`` with ``stance``
(FSM state 1), ``swing`` (states 2, 3) and ``all``; ``energy_per_cycle_j`` with
``electrical`` (no recuperation, integral of |P|), ``electrical_with_recuperation`` (integral of
P), ``brake``, ``motor`` (motor + drive train, with recuperation) and ``mechanical_positive``;
``peak_motor_torque_nm``; ``peak_electrical_power_w``; ``peak_mechanical_power_w``;
``fsm_time_fraction`` keyed by state number; ``saturation_fraction``; ``per_cycle`` (the same
figures for every analysed cycle).
"""
from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from .electrical import energy, power_series
from .params import SystemParams

REQUIRED_COLUMNS = ('t_s', 'fsm_state', 'knee_angle', 'knee_angle_d', 'actuator_angle',
                    'actuator_angle_d', 'actuator_velocity', 'torque_command', 'brake_engage',
                    'cycle_index')


def _max_abs_deg(err: np.ndarray, mask: np.ndarray) -> float | None:
    sel = err[mask]
    if sel.size == 0:
        return None
    return float(np.rad2deg(np.max(np.abs(sel))))


def _figures(cols: Mapping[str, np.ndarray], idx: np.ndarray, dt: np.ndarray,
             power) -> dict:
    state = cols['fsm_state'][idx]
    knee_err = cols['knee_angle'][idx] - cols['knee_angle_d'][idx]
    act_err = cols['actuator_angle'][idx] - cols['actuator_angle_d'][idx]
    stance = state == 1
    swing = (state == 2) | (state == 3)
    everything = np.ones(idx.shape, dtype=bool)
    d = dt[idx]
    total = power.total_w[idx]
    duration = float(np.sum(d))
    fractions = {}
    for s in (1, 2, 3):
        frac = float(np.sum(d[state == s]) / duration) if duration > 0 else 0.0
        fractions[str(s)] = frac
    return {
        'knee_error_max_deg': {'stance': _max_abs_deg(knee_err, stance),
                               'swing': _max_abs_deg(knee_err, swing),
                               'all': _max_abs_deg(knee_err, everything)},
        'actuator_error_max_deg': {'stance': _max_abs_deg(act_err, stance),
                                   'swing': _max_abs_deg(act_err, swing),
                                   'all': _max_abs_deg(act_err, everything)},
        'energy_j': {
            'electrical': energy(total, d, recuperation=False),
            'electrical_with_recuperation': energy(total, d, recuperation=True),
            'brake': energy(power.brake_w[idx], d, recuperation=True),
            'motor': energy(power.motor_w[idx], d, recuperation=True),
            'mechanical_positive': energy(np.maximum(power.mechanical_w[idx], 0.0), d, True),
        },
        'peak_motor_torque_nm': float(np.max(np.abs(cols['torque_command'][idx]))),
        'peak_electrical_power_w': float(np.max(total)),
        'peak_mechanical_power_w': float(np.max(power.mechanical_w[idx])),
        'fsm_time_fraction': fractions,
        'duration_s': duration,
    }


def evaluate(cols: Mapping[str, np.ndarray], params: SystemParams, *,
             cycle_period_s: float, exclude_first_last: bool = True,
             stability_limit_rad: float = 0.35, expected_duration_s: float | None = None,
             complete_cycles: list[int] | None = None) -> dict:
    """Summary figures of a run; ``cols`` holds at least :data:`REQUIRED_COLUMNS`.

    ``complete_cycles``: the cycles to analyse, when the caller knows them (a session whose
    cadence changes: csea_ros.gait.session_analysis); else cycles of ``cycle_period_s``."""
    missing = [c for c in REQUIRED_COLUMNS if c not in cols]
    if missing:
        raise KeyError(f'evaluation needs column(s) {", ".join(missing)}')
    t = np.asarray(cols['t_s'], dtype=float)
    n = t.size
    if n < 2:
        raise ValueError('evaluation: the run has fewer than two samples')
    dt = np.diff(t, append=t[-1] + (t[-1] - t[-2]))
    power = power_series(params, cols['torque_command'], cols['actuator_velocity'],
                         cols['brake_engage'] > 0.5)
    finite = all(np.all(np.isfinite(np.asarray(cols[c], dtype=float)))
                 for c in REQUIRED_COLUMNS)
    cycle = np.asarray(cols['cycle_index'], dtype=np.int64)
    analysed: list[int] = []
    if complete_cycles is not None:
        analysed = [int(c) for c in complete_cycles]
    elif math.isfinite(cycle_period_s) and cycle_period_s > 0:
        ids, counts = np.unique(cycle, return_counts=True)
        expected = cycle_period_s / float(np.median(dt))
        complete = [int(i) for i, c in zip(ids, counts, strict=True) if c >= 0.99 * expected]
        if exclude_first_last and len(complete) > 2:
            complete = complete[1:-1]
        analysed = complete
    if analysed:
        mask = np.isin(cycle, analysed)
    else:
        mask = np.ones(n, dtype=bool)
    idx = np.flatnonzero(mask)
    overall = _figures(cols, idx, dt, power)
    per_cycle = []
    for c in analysed:
        ci = np.flatnonzero(cycle == c)
        fig = _figures(cols, ci, dt, power)
        fig = {'cycle': c, 'start_s': float(t[ci[0]]), **fig}
        per_cycle.append(fig)
    if per_cycle:
        energy_per_cycle: dict[str, float | None] = {
            k: float(np.mean([p['energy_j'][k] for p in per_cycle])) for k in overall['energy_j']}
    else:
        energy_per_cycle = {k: None for k in overall['energy_j']}
    knee_all = overall['knee_error_max_deg']['all']
    act_all = overall['actuator_error_max_deg']['all']
    limit_deg = math.degrees(stability_limit_rad)
    completed = expected_duration_s is None or (t[-1] + dt[-1] >= expected_duration_s - 1e-9)
    stable = bool(finite and completed and knee_all is not None and knee_all < limit_deg
                  and act_all < limit_deg)
    saturated = cols.get('saturated')
    return {
        'cycles': len(analysed),
        'stable': stable,
        'knee_error_max_deg': overall['knee_error_max_deg'],
        'actuator_error_max_deg': overall['actuator_error_max_deg'],
        'energy_per_cycle_j': energy_per_cycle,
        'energy_run_j': overall['energy_j'],
        'peak_motor_torque_nm': overall['peak_motor_torque_nm'],
        'peak_electrical_power_w': overall['peak_electrical_power_w'],
        'peak_mechanical_power_w': overall['peak_mechanical_power_w'],
        'fsm_time_fraction': overall['fsm_time_fraction'],
        'saturation_fraction': (float(np.mean(np.asarray(saturated)[idx] > 0.5))
                                if saturated is not None else None),
        'analysed_duration_s': overall['duration_s'],
        'cycle_period_s': cycle_period_s if math.isfinite(cycle_period_s) else None,
        'per_cycle': per_cycle,
    }


def switch_figures(cols: Mapping[str, np.ndarray], period_s: float,
                   window_s: float = 0.02) -> dict:
    """Torque steps at FSM switches and the actuator error at brake release.

    ``torque_step_max_nm`` by transition ("1-2" release, "2-3", "3-1"/"2-1" engage): the largest
    change of the applied torque from one period to the next within ``window_s`` from the
    switch (a blend spreads a step over several periods; the gait's own change per period is
    a small fraction of a newton metre at 1 kHz).  ``release_error_deg``: the largest actuator
    error within 50 ms of a release (a setpoint that jumped at the release shows here)."""
    state = np.asarray(cols['fsm_state'])
    torque = np.asarray(cols['torque_command'])
    err = np.asarray(cols['actuator_angle']) - np.asarray(cols['actuator_angle_d'])
    n_win = max(1, int(round(window_s / period_s)))
    n_rel = max(1, int(round(0.05 / period_s)))
    steps: dict[str, float] = {}
    release = 0.0
    for k in np.flatnonzero(state[1:] != state[:-1]) + 1:
        key = f'{int(state[k - 1])}-{int(state[k])}'
        seg = torque[k - 1:k + n_win + 1]
        step = float(np.max(np.abs(np.diff(seg)))) if seg.size > 1 else 0.0
        steps[key] = max(steps.get(key, 0.0), step)
        if state[k - 1] == 1:
            release = max(release, float(np.max(np.abs(err[k:k + n_rel]))))
    return {'torque_step_max_nm': steps, 'release_error_deg': math.degrees(release)}
