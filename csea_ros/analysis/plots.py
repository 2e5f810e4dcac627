"""Plots of a run in the layout of the thesis's Figure 6.5 (positions, torques, power, errors, with
the brake state shaded).  Works on the same column mapping as :mod:`csea_ros.model.evaluation`.
"""
from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from ..model.electrical import power_series
from ..model.simulation import RunLog


def _shade_brake(ax, t: np.ndarray, brake: np.ndarray) -> None:
    on = brake > 0.5
    if not np.any(on):
        return
    edges = np.flatnonzero(np.diff(np.concatenate([[0], on.astype(int), [0]])))
    for start, stop in zip(edges[::2], edges[1::2], strict=True):
        ax.axvspan(t[start], t[min(stop, len(t) - 1)], color='0.85', lw=0, zorder=0)


def plot_run(cols: Mapping[str, np.ndarray], power_w: np.ndarray, path: str | Path,
             title: str = '') -> Path:
    """Write the Figure 6.5 layout as PNG; returns the path."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    t = np.asarray(cols['t_s'])
    brake = np.asarray(cols['brake_engage'])
    deg = np.rad2deg
    fig, axes = plt.subplots(2, 2, figsize=(12, 7), sharex=True, constrained_layout=True)
    (ax_pos, ax_tau), (ax_pow, ax_err) = axes
    for ax in axes.flat:
        _shade_brake(ax, t, brake)
        ax.grid(True, lw=0.3)
    ax_pos.plot(t, deg(cols['knee_angle_d']), 'b--', lw=1, label='knee desired')
    ax_pos.plot(t, deg(cols['knee_angle']), 'b', lw=1, label='knee')
    ax_pos.plot(t, deg(cols['actuator_angle_d']), 'r--', lw=1, label='actuator desired')
    ax_pos.plot(t, deg(cols['actuator_angle']), 'r', lw=1, label='actuator')
    ax_pos.set_ylabel('position (deg)')
    ax_pos.legend(fontsize=7, loc='upper right')
    if 'spring_torque' in cols:
        ax_tau.plot(t, cols['spring_torque'], 'b', lw=1, label='knee (spring) torque')
    ax_tau.plot(t, cols['torque_command'], 'r', lw=1, label='actuator torque command')
    if 'disturbance_torque' in cols and np.any(np.asarray(cols['disturbance_torque']) != 0):
        ax_tau.plot(t, cols['disturbance_torque'], 'k', lw=0.8, label='external deviation')
    ax_tau.set_ylabel('torque (N m)')
    ax_tau.legend(fontsize=7, loc='upper right')
    ax_pow.plot(t, power_w, 'r', lw=1, label='electrical power incl. brake')
    ax_pow.set_ylabel('power (W)')
    ax_pow.set_xlabel('time (s)')
    ax_pow.legend(fontsize=7, loc='upper right')
    ax_err.plot(t, deg(np.asarray(cols['knee_angle']) - cols['knee_angle_d']), 'b', lw=1,
                label='knee error')
    ax_err.plot(t, deg(np.asarray(cols['actuator_angle']) - cols['actuator_angle_d']), 'r',
                lw=1, label='actuator error')
    ax_err.set_ylabel('error (deg)')
    ax_err.set_xlabel('time (s)')
    ax_err.legend(fontsize=7, loc='upper right')
    fig.suptitle(f'{title}  (grey: brake engaged)' if title else 'grey: brake engaged')
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def plot_log(log: RunLog, path: str | Path) -> Path:
    """The Figure 6.5 layout of a run log (in-process or recorded), electrical power from the
    model (Eq 4.13-4.19); returns the path."""
    c = log.columns
    power = power_series(log.scenario.params, c['torque_command'], c['actuator_velocity'],
                         c['brake_engage'] > 0.5)
    return plot_run(c, power.total_w, path, title=log.scenario.name)
