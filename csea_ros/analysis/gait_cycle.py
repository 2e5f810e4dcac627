"""A run over the gait cycle in percent, the way gait analysis shows it (the thesis's Figures 4.2,
6.5 and 7.6): every analysed cycle (or sine period on the bench) time-normalised to 0-100 %,
overlaid, with the mean and +/- one standard deviation, the reference dashed and the FSM states
shaded (state 1 stance with the brake, 2 swing flexion, 3 swing extension).

Works on the evaluation columns (:data:`csea_ros.model.simulation.LOG_COLUMNS`) of a csea-sim run
or of a recording (:func:`csea_ros.analysis.report.columns_of`); numpy and matplotlib only.
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..model.electrical import power_series
from ..model.params import SystemParams

POINTS = 101  # 0, 1, ..., 100 %
FSM_NAMES = {1: 'stance (brake)', 2: 'swing flexion', 3: 'swing extension'}
FSM_COLOURS = {1: '#c6dbef', 2: '#fdd0a2', 3: '#c7e9c0'}


@dataclass
class CycleSet:
    """Columns of the analysed cycles on a common percent axis."""

    percent: np.ndarray  # (POINTS,) 0..100
    cycles: list[int]  # cycle index of each row
    values: dict[str, np.ndarray]  # name -> (len(cycles), POINTS)
    fsm_state: np.ndarray  # (len(cycles), POINTS), the state at each percent (nearest sample)

    def mean_std(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        v = self.values[name]
        return v.mean(axis=0), (v.std(axis=0, ddof=1) if len(v) > 1 else np.zeros(v.shape[1]))

    def fsm_mode(self) -> np.ndarray:
        """The most frequent FSM state over the cycles at each percent."""
        states = np.asarray(self.fsm_state, dtype=np.int64)
        if states.size == 0:
            return np.zeros(self.percent.size, dtype=np.int64)
        lo = int(states.min())
        counts = np.stack([(states == s).sum(axis=0) for s in range(lo, int(states.max()) + 1)])
        return counts.argmax(axis=0) + lo


def derived_columns(cols: Mapping[str, np.ndarray], params: SystemParams
                    ) -> dict[str, np.ndarray]:
    """The plotted quantities (angles and errors in degrees, torques N m, power W)."""
    deg = np.rad2deg
    c = {k: np.asarray(v, dtype=float) for k, v in cols.items()}
    power = power_series(params, c['torque_command'], c['actuator_velocity'],
                         c['brake_engage'] > 0.5)
    spring = c.get('spring_torque', c['spring_torque_estimate'])
    if not np.any(np.isfinite(spring)):
        spring = c['spring_torque_estimate']
    return {
        'knee_angle_deg': deg(c['knee_angle']), 'knee_angle_d_deg': deg(c['knee_angle_d']),
        'actuator_angle_deg': deg(c['actuator_angle']),
        'actuator_angle_d_deg': deg(c['actuator_angle_d']),
        'knee_torque_nm': spring, 'knee_torque_d_nm': c['torque_ext_d'],
        'motor_torque_nm': c['torque_command'],
        'electrical_power_w': power.total_w, 'mechanical_power_w': power.mechanical_w,
        'knee_error_deg': deg(c['knee_angle'] - c['knee_angle_d']),
        'actuator_error_deg': deg(c['actuator_angle'] - c['actuator_angle_d']),
    }


def normalise_cycles(cols: Mapping[str, np.ndarray], cycles: Sequence[int],
                     series: Mapping[str, np.ndarray], points: int = POINTS) -> CycleSet:
    """Time-normalise ``series`` (arrays over the rows of ``cols``) per cycle of ``cycles``:
    0 % at the cycle's first sample, 100 % one period after it (the next cycle's start), so a
    cycle's samples map onto 0..(1 - 1/n) and 100 % is the following sample."""
    t = np.asarray(cols['t_s'], dtype=float)
    index = np.asarray(cols['cycle_index'], dtype=np.int64)
    fsm = np.asarray(cols['fsm_state'], dtype=float)
    pct = np.linspace(0.0, 100.0, points)
    values = {k: np.empty((len(cycles), points)) for k in series}
    states = np.empty((len(cycles), points), dtype=np.int64)
    for j, c in enumerate(cycles):
        rows = np.flatnonzero(index == c)
        if rows.size < 2:
            raise ValueError(f'cycle {c} has fewer than two samples')
        # include the next sample (if any) so that 100 % is the next cycle's start
        ext = np.append(rows, rows[-1] + 1) if rows[-1] + 1 < t.size else rows
        dt = float(np.median(np.diff(t[rows])))
        span = (t[rows[-1]] + dt) - t[rows[0]]
        x = 100.0 * (t[ext] - t[rows[0]]) / span
        for k, v in series.items():
            values[k][j] = np.interp(pct, x, np.asarray(v, dtype=float)[ext])
        nearest = np.clip(np.searchsorted(x, pct, side='right') - 1, 0, ext.size - 1)
        states[j] = np.rint(fsm[ext][nearest]).astype(np.int64)
    return CycleSet(pct, list(cycles), values, states)


def analysed_cycles(summary: Mapping[str, Any]) -> list[int]:
    """The cycles a summary analysed (section 7.6: first and last excluded)."""
    return [int(c['cycle']) for c in summary.get('per_cycle') or []]


def _plt() -> Any:
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt


def shade_fsm(ax: Any, percent: np.ndarray, mode: np.ndarray) -> list[int]:
    """Shade runs of the FSM state along the percent axis; the states shaded."""
    if np.unique(mode).size < 2:
        return []  # one state over the whole cycle (the bench's sine): nothing to tell apart
    edges = np.flatnonzero(np.diff(mode)) + 1
    starts = np.concatenate([[0], edges])
    stops = np.concatenate([edges, [mode.size - 1]])
    for a, b in zip(starts, stops, strict=True):
        s = int(mode[a])
        ax.axvspan(percent[a], percent[b], color=FSM_COLOURS.get(s, '0.9'), lw=0, zorder=0)
    return sorted({int(s) for s in mode})


# (title, y label, measured, reference or None)
PANELS: tuple[tuple[str, str, str, str | None], ...] = (
    ('knee angle', 'deg', 'knee_angle_deg', 'knee_angle_d_deg'),
    ('actuator angle', 'deg', 'actuator_angle_deg', 'actuator_angle_d_deg'),
    ('knee (spring) torque', 'N m', 'knee_torque_nm', 'knee_torque_d_nm'),
    ('actuator torque command', 'N m', 'motor_torque_nm', None),
    ('electrical power incl. brake', 'W', 'electrical_power_w', None),
    ('mechanical power at the actuator', 'W', 'mechanical_power_w', None),
    ('knee error', 'deg', 'knee_error_deg', None),
    ('actuator error', 'deg', 'actuator_error_deg', None),
)


def plot_gait_cycles(cols: Mapping[str, np.ndarray], params: SystemParams,
                     cycles: Sequence[int], path: str | Path, *, title: str = '',
                     unit: str = 'gait cycle') -> Path:
    """Every panel of :data:`PANELS` over 0-100 % of the cycle: each analysed cycle thin, the
    mean bold with +/- one standard deviation, the reference dashed, FSM states shaded."""
    plt = _plt()
    from matplotlib.patches import Patch
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig, axes = plt.subplots(4, 2, figsize=(12, 11), sharex=True, constrained_layout=True)
    if not cycles:
        fig.suptitle(f'{title}: no complete cycle analysed' if title else 'no complete cycle')
        fig.savefig(out, dpi=100)
        plt.close(fig)
        return out
    cs = normalise_cycles(cols, cycles, derived_columns(cols, params))
    mode = cs.fsm_mode()
    shaded: list[int] = []
    for ax, (name, ylabel, key, ref) in zip(axes.flat, PANELS, strict=True):
        shaded = shade_fsm(ax, cs.percent, mode) or shaded
        for row in cs.values[key]:
            ax.plot(cs.percent, row, color='tab:blue', lw=0.5, alpha=0.35)
        mean, std = cs.mean_std(key)
        ax.fill_between(cs.percent, mean - std, mean + std, color='tab:blue', alpha=0.25, lw=0,
                        label='mean ± SD')
        ax.plot(cs.percent, mean, color='tab:blue', lw=1.8, label='mean')
        if ref is not None:
            ax.plot(cs.percent, cs.mean_std(ref)[0], 'k--', lw=1.2, label='reference')
        ax.set_title(name, fontsize=10)
        ax.set_ylabel(ylabel)
        ax.set_xlim(0, 100)
        ax.grid(True, lw=0.3)
    for ax in axes[-1]:
        ax.set_xlabel(f'% of {unit}')
    handles, labels = axes[0, 0].get_legend_handles_labels()
    handles += [Patch(color=FSM_COLOURS[s], label=f'FSM {s}: {FSM_NAMES[s]}')
                for s in shaded if s in FSM_COLOURS]
    fig.legend(handles=handles, loc='outside lower center', ncol=len(handles), fontsize=8)
    n = len(cycles)
    fig.suptitle(f'{title + ": " if title else ""}{n} {unit}{"s" if n != 1 else ""} '
                 f'overlaid (cycles {cycles[0]}-{cycles[-1]})')
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return out


def plot_torque_angle_cycles(cols: Mapping[str, np.ndarray], params: SystemParams,
                             cycles: Sequence[int], path: str | Path, *, title: str = ''
                             ) -> Path:
    """Torque over angle per analysed cycle (the loop of the knee and of the actuator),
    coloured by cycle number."""
    plt = _plt()
    from matplotlib import colors
    from matplotlib.ticker import MaxNLocator
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4.8), constrained_layout=True)
    if cycles:
        d = derived_columns(cols, params)
        index = np.asarray(cols['cycle_index'], dtype=np.int64)
        cmap = plt.get_cmap('viridis')
        norm = colors.Normalize(vmin=cycles[0], vmax=max(cycles[-1], cycles[0] + 1))
        for c in cycles:
            rows = index == c
            ax1.plot(d['knee_angle_deg'][rows], d['knee_torque_nm'][rows], lw=0.8,
                     color=cmap(norm(c)))
            ax2.plot(d['actuator_angle_deg'][rows], d['motor_torque_nm'][rows], lw=0.8,
                     color=cmap(norm(c)))
        bar = fig.colorbar(plt.cm.ScalarMappable(norm=norm, cmap=cmap), ax=[ax1, ax2])
        bar.set_label('cycle')
        bar.locator = MaxNLocator(integer=True)
        bar.update_ticks()
    ax1.set_xlabel('knee angle (deg)')
    ax1.set_ylabel('knee (spring) torque (N m)')
    ax2.set_xlabel('actuator angle (deg)')
    ax2.set_ylabel('actuator torque command (N m)')
    for ax in (ax1, ax2):
        ax.grid(True, lw=0.3)
    fig.suptitle(f'{title + ": " if title else ""}torque-angle loop per cycle' if cycles
                 else 'no complete cycle analysed')
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return out


def cycle_unit(reference_kind: str) -> str:
    """'gait cycle' or 'sine period' for the axis labels."""
    return 'sine period' if reference_kind == 'sine' else 'gait cycle'


__all__ = ['CycleSet', 'analysed_cycles', 'cycle_unit', 'derived_columns', 'normalise_cycles',
           'plot_gait_cycles', 'plot_torque_angle_cycles']
