"""Analysis of recorded runs: loading with clear errors, the run summary (the keys of csea-sim),
the Table 7.3 comparison and the plots of ``csea-analyze``.  No ROS needed: the mapping recorded
topics -> evaluation columns is :func:`csea_ros.analysis.columns.run_columns` (no rclpy import).
"""
from __future__ import annotations

import dataclasses
import json
import math
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..model.electrical import power_series
from ..model.params import ParameterError
from ..model.scenario import Scenario, apply_set, load_scenario, scenario_from_document
from ..model.simulation import RunLog, summarise
from .bag import (
    EmptyRunError,
    FieldPathError,
    McapFormatError,
    Run,
    RunTruncatedWarning,
    TopicNotFoundError,
    read_run,
)

# Exit codes of csea-analyze.
EXIT_OK, EXIT_UNSTABLE, EXIT_INPUT, EXIT_PARTIAL, EXIT_INTERNAL = 0, 1, 2, 3, 4
# Topics the evaluation columns are built from (csea_ros.analysis.columns.run_columns).
COLUMN_TOPICS = ('joint_states', 'actuator_command', 'controller_state', 'reference',
                 'ground_contact')


class AnalysisError(Exception):
    """A run cannot be analysed; ``code`` is the exit status, the message says why."""

    def __init__(self, message: str, code: int = EXIT_INPUT) -> None:
        super().__init__(message)
        self.code = code


@dataclass
class LoadedRun:
    path: Path
    run: Run
    warnings: list[str] = field(default_factory=list)

    @property
    def partial(self) -> bool:
        return self.run.truncated or bool(self.run.problems)


def open_run(path: str | Path, topics: list[str] | None = None) -> LoadedRun:
    """Read an MCAP run; every failure becomes an :class:`AnalysisError` with a clear message.
    A truncated or damaged file is read as far as it goes (``LoadedRun.partial``)."""
    p = Path(path)
    if not p.exists():
        raise AnalysisError(f'{p}: no such file')
    if p.is_dir():
        raise AnalysisError(f'{p} is a directory; give the .mcap file')
    caught: list[str] = []
    try:
        with warnings.catch_warnings(record=True) as w:
            warnings.simplefilter('always', RunTruncatedWarning)
            run = read_run(p, topics=topics)
        caught = [str(x.message) for x in w if issubclass(x.category, RunTruncatedWarning)]
    except McapFormatError as exc:
        raise AnalysisError(f'{p}: {exc}') from None
    except EmptyRunError as exc:
        raise AnalysisError(f'empty run: {exc}') from None
    except TopicNotFoundError as exc:
        raise AnalysisError(str(exc)) from None
    except OSError as exc:
        raise AnalysisError(f'{p}: cannot read: {exc}') from None
    return LoadedRun(p, run, caught)


def scenario_of(run: Run, name: str | None = None,
                sets: list[tuple[str, Any]] | None = None) -> Scenario:
    """The run's scenario: ``name`` (+ ``sets``) if given, else the merged scenario document
    that csea-run stores in the metadata (``document``)."""
    try:
        if name is not None:
            return load_scenario(name, sets)
        doc_text = run.metadata.get('document')
        if not doc_text:
            raise AnalysisError(f'{run.path}: the run has no scenario metadata (not recorded by '
                                'csea-run?); give --scenario NAME')
        doc = json.loads(doc_text)
        if not isinstance(doc, dict):
            raise AnalysisError(f'{run.path}: metadata "document" is not a mapping')
        for key, value in sets or []:
            apply_set(doc, key, value)
        name = str(doc.get('name', run.metadata.get('scenario', 'run')))
        return scenario_from_document(doc, Path(name))
    except (ParameterError, ValueError) as exc:
        raise AnalysisError(f'{run.path}: scenario: {exc}') from None


def columns_of(loaded: LoadedRun, scenario: Scenario) -> dict[str, np.ndarray]:
    """Evaluation columns of the recorded run (:func:`csea_ros.analysis.columns.run_columns`)."""
    run = loaded.run
    missing = []
    for topic in COLUMN_TOPICS:
        try:
            name = run.resolve_topic(topic)
        except TopicNotFoundError:
            missing.append(topic)
            continue
        if run.message_count(name) == 0:
            missing.append(f'{topic} (no messages)')
    if missing:
        have = ', '.join(f'{t} ({n})' for t, n in sorted(run.message_counts.items())) or 'none'
        raise AnalysisError(f'{loaded.path}: cannot rebuild the evaluation columns, missing '
                            f'topic(s): {", ".join(missing)}; recorded: {have}')
    from .columns import run_columns
    try:
        cols = run_columns(run, scenario)
    except (TopicNotFoundError, FieldPathError, KeyError, ValueError, IndexError) as exc:
        raise AnalysisError(f'{loaded.path}: the recorded topics do not fit the evaluation: '
                            f'{exc}') from None
    if cols['t_s'].size < 2:
        raise AnalysisError(f'{loaded.path}: fewer than two complete control steps recorded '
                            '(joint_states and actuator_command of the same stamp)')
    return cols


def gait_phase_cycles(run: Run, t_s: np.ndarray) -> tuple[np.ndarray, float]:
    """Cycle index per column row from the ``gait_phase`` topic (cycle_count of the newest
    estimate at or before each row) and the median detected cycle period."""
    st = run.series('gait_phase', 'header.stamp')[1].astype(np.int64)
    count = np.asarray(run.series('gait_phase', 'cycle_count')[1], dtype=float)
    period = np.asarray(run.series('gait_phase', 'cycle_period_s')[1], dtype=float)
    if st.size == 0:
        raise AnalysisError('gait_phase has no messages: cannot segment by detected cycles')
    order = np.argsort(st, kind='stable')
    rows_ns = np.rint(np.asarray(t_s) * 1e9).astype(np.int64)
    js = run.series('joint_states', 'header.stamp')[1].astype(np.int64)
    if js.size and int(js.min()) >= 10 ** 15:  # real time: rows are relative to the start
        rows_ns = rows_ns + int(js.min())
    j = np.searchsorted(st[order], rows_ns, side='right') - 1
    cycle = np.where(j >= 0, count[order][np.maximum(j, 0)], -1.0)
    known = period[period > 0]
    return cycle, float(np.median(known)) if known.size else math.nan


def summarise_run(loaded: LoadedRun, scenario: Scenario, cycles_from: str = 'reference'
                  ) -> tuple[dict, RunLog]:
    """Summary with the keys of csea-sim (plus ``recording``) and the column log."""
    cols = columns_of(loaded, scenario)
    log = RunLog(cols, scenario.params.controller.period_s, scenario)
    if cycles_from == 'gait_phase':
        from ..model.evaluation import evaluate
        cycle, period = gait_phase_cycles(loaded.run, cols['t_s'])
        cols = dict(cols, cycle_index=cycle)
        log = RunLog(cols, log.period_s, scenario)
        summary = evaluate(cols, scenario.params, cycle_period_s=period,
                           exclude_first_last=scenario.exclude_first_last,
                           stability_limit_rad=scenario.stability_limit_rad,
                           expected_duration_s=scenario.run_duration_s)
        summary = {'scenario': scenario.name, 'seed': scenario.seed,
                   'duration_s': scenario.run_duration_s,
                   'control_rate_hz': scenario.params.controller.rate_hz,
                   'samples': len(log), **summary}
    else:
        summary = summarise(log)
    run = loaded.run
    summary['recording'] = {'path': str(loaded.path), 'complete': run.complete,
                            'truncated': run.truncated, 'problems': list(run.problems),
                            'message_counts': run.message_counts, 'cycles_from': cycles_from}
    return summary, log


STREAM_THRESHOLD_BYTES = 64 * 2 ** 20


def summarise_file(path: str | Path, scenario_name: str | None = None,
                   sets: list[tuple[str, Any]] | None = None, cycles_from: str = 'reference',
                   read: str = 'auto', workers: int = 2,
                   on_part: Callable[[int, int], None] | None = None
                   ) -> tuple[LoadedRun, Scenario, dict, RunLog]:
    """Open, segment and evaluate a recording.  ``read``: ``whole`` (read the file into
    memory), ``stream`` (window by window, :mod:`csea_ros.analysis.stream`: several worker
    processes for a complete file, sequential windows for a truncated one), ``auto`` (stream
    files above 64 MB when segmenting by the reference).  ``on_part(done, total)``: progress of
    a streamed complete file, which is then read in four parts per worker."""
    p = Path(path)
    if read == 'auto':
        big = p.is_file() and p.stat().st_size > STREAM_THRESHOLD_BYTES
        read = 'stream' if big and cycles_from == 'reference' else 'whole'
    if read == 'stream' and cycles_from == 'reference' and p.is_file():
        from . import stream
        topics = list(COLUMN_TOPICS) + ['sim/ground_truth']

        def make_scenario(run: Run) -> Scenario:
            return scenario_of(run, scenario_name, sets)
        try:
            got = stream.parallel_columns(p, make_scenario, topics=topics, workers=workers,
                                          parts_per_worker=4 if on_part else 1,
                                          on_part=on_part)
            caught: list[str] = []
            if got is not None:
                cols, counts, scenario, problems = got
                run = Run(path=p, topics={}, metadata={}, metadata_records={}, data={},
                          complete=True, truncated=False, problems=problems)
            else:
                with warnings.catch_warnings(record=True) as w:
                    warnings.simplefilter('always', RunTruncatedWarning)
                    cols, run, scenario = stream.stream_columns(p, make_scenario,
                                                                topics=topics, workers=1)
                caught = [str(x.message) for x in w]
                counts = run.message_counts_total  # type: ignore[attr-defined]
        except stream.NotLockstepError:
            read = 'whole'
        except bag_errors() as exc:
            raise AnalysisError(f'{p}: {exc}') from None
        except ValueError as exc:
            raise AnalysisError(f'{p}: {exc}') from None
        else:
            loaded = LoadedRun(p, run, caught)
            log = RunLog(cols, scenario.params.controller.period_s, scenario)
            summary = summarise(log)
            summary['recording'] = {'path': str(p), 'complete': run.complete,
                                    'truncated': run.truncated, 'problems': list(run.problems),
                                    'message_counts': counts, 'cycles_from': cycles_from,
                                    'read': 'stream'}
            return loaded, scenario, summary, log
    loaded = open_run(p)
    scenario = scenario_of(loaded.run, scenario_name, sets)
    summary, log = summarise_run(loaded, scenario, cycles_from)
    summary['recording']['read'] = 'whole'
    return loaded, scenario, summary, log


def bag_errors() -> tuple[type[Exception], ...]:
    return (McapFormatError, EmptyRunError, TopicNotFoundError, OSError)


# -- Table 7.3 ----------------------------------------------------------------------------------
def run_labels(paths: list[str | Path]) -> list[str]:
    """A short label per run that tells the runs apart: the run's directory (csea-run names its
    file ``run.mcap``, so the directory names the run) or the file's stem, with as many parent
    directories as it takes to make the labels unique."""
    parts = []
    for p in paths:
        q = list(Path(p).with_suffix('').parts)
        if len(q) > 1 and q[-1] == 'run':
            q = q[:-1]
        parts.append(q or [str(p)])
    depth = [1] * len(parts)
    while True:
        labels = ['/'.join(q[-d:]) for q, d in zip(parts, depth, strict=True)]
        seen: dict[str, list[int]] = {}
        for i, lab in enumerate(labels):
            seen.setdefault(lab, []).append(i)
        grown = False
        for same in seen.values():
            if len(same) < 2:
                continue
            for i in same:
                if depth[i] < len(parts[i]):
                    depth[i] += 1
                    grown = True
        if not grown:
            return labels


COMPARE_FIELDS = ('actuator_error_max_deg', 'knee_error_max_deg', 'electrical_energy_j')


def _mean_std(values: list[float]) -> tuple[float | None, float | None]:
    v = [x for x in values if x is not None and math.isfinite(x)]
    if not v:
        return None, None
    return float(np.mean(v)), float(np.std(v, ddof=1)) if len(v) > 1 else 0.0


def compare_row(name: str, summary: Mapping[str, Any]) -> dict[str, Any]:
    """One Table 7.3 row: per-cycle maxima of the errors and the electrical energy per cycle,
    mean and standard deviation over the analysed cycles (section 7.6)."""
    cyc = summary.get('per_cycle') or []
    row: dict[str, Any] = {'run': name, 'scenario': summary.get('scenario'),
                           'cycles': summary.get('cycles', 0),
                           'stable': summary.get('stable')}
    series = {
        'actuator_error_max_deg': [c['actuator_error_max_deg']['all'] for c in cyc],
        'knee_error_max_deg': [c['knee_error_max_deg']['all'] for c in cyc],
        'electrical_energy_j': [c['energy_j']['electrical'] for c in cyc],
    }
    for key, values in series.items():
        mean, std = _mean_std(values)
        row[f'{key}_mean'] = mean
        row[f'{key}_std'] = std
    row['actuator_error_max_deg_run'] = summary.get('actuator_error_max_deg', {}).get('all')
    row['knee_error_max_deg_run'] = summary.get('knee_error_max_deg', {}).get('all')
    return row


def _fit(text: str, width: int) -> str:
    """``text`` cut to ``width`` from the left: the end of a label is what tells runs apart."""
    return text if len(text) <= width else '…' + text[-(width - 1):]


def format_compare(rows: list[dict[str, Any]]) -> str:
    def cell(mean: float | None, std: float | None, digits: int) -> str:
        return '-' if mean is None else f'{mean:.{digits}f} ({std:.{digits}f})'
    head = (f'{"run":<28} {"scenario":<20} {"cycles":>6}  {"act. error max deg":>20}  '
            f'{"knee error max deg":>20}  {"E_el per cycle J":>20}  stable')
    lines = ['Table 7.3 layout: mean (standard deviation) over the analysed cycles', head,
             '-' * len(head)]
    for r in rows:
        if 'error' in r:
            lines.append(f'{r["run"]:<28} {"-":<20} {"-":>6}  {r["error"]}')
            continue
        lines.append(
            f'{_fit(r["run"], 28):<28} {_fit(str(r.get("scenario") or "-"), 20):<20} '
            f'{r["cycles"]:>6}  '
            f'{cell(r["actuator_error_max_deg_mean"], r["actuator_error_max_deg_std"], 3):>20}  '
            f'{cell(r["knee_error_max_deg_mean"], r["knee_error_max_deg_std"], 3):>20}  '
            f'{cell(r["electrical_energy_j_mean"], r["electrical_energy_j_std"], 2):>20}  '
            f'{"yes" if r["stable"] else "NO"}')
    return '\n'.join(lines)


# -- plots --------------------------------------------------------------------------------------
def _plt() -> Any:
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt


def plot_cycles(summary: Mapping[str, Any], path: Path) -> Path:
    """Tracking error and electrical energy per analysed cycle."""
    plt = _plt()
    fig = cycles_figure(summary)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def cycles_figure(summary: Mapping[str, Any]) -> Any:
    """The figure of :func:`plot_cycles` (open; the caller closes it)."""
    plt = _plt()
    cyc = summary.get('per_cycle') or []
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8, 6), sharex=True, constrained_layout=True)
    n = [c['cycle'] for c in cyc]
    ax1.plot(n, [c['actuator_error_max_deg']['all'] for c in cyc], 'ro-', label='actuator')
    ax1.plot(n, [c['knee_error_max_deg']['all'] for c in cyc], 'bs-', label='knee / pendulum')
    ax1.set_ylabel('max |error| per cycle (deg)')
    ax1.legend(fontsize=8)
    ax2.plot(n, [c['energy_j']['electrical'] for c in cyc], 'ko-', label='electrical')
    ax2.plot(n, [c['energy_j']['electrical_with_recuperation'] for c in cyc], 'g^--',
             label='with recuperation')
    ax2.set_ylabel('energy per cycle (J)')
    ax2.set_xlabel('cycle')
    ax2.legend(fontsize=8)
    from matplotlib.ticker import MaxNLocator
    for ax in (ax1, ax2):
        ax.grid(True, lw=0.3)
    ax2.xaxis.set_major_locator(MaxNLocator(integer=True))  # a cycle count: no 1.25, 1.5
    if not cyc:
        ax1.set_title('no complete cycle in the run')
    return fig


def plot_torque_angle(cols: Mapping[str, np.ndarray], stiffness_nm_per_rad: float,
                      path: Path) -> Path:
    """Spring torque over spring deflection with the line k_s (Eq 4.5), and the knee torque over
    the knee angle (the loop of a cycle)."""
    plt = _plt()
    a = np.asarray(cols['actuator_angle'], dtype=float)
    k = np.asarray(cols['knee_angle'], dtype=float)
    tau = np.asarray(cols.get('spring_torque', cols['spring_torque_estimate']), dtype=float)
    if not np.any(np.isfinite(tau)):
        tau = np.asarray(cols['spring_torque_estimate'], dtype=float)
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4.5), constrained_layout=True)
    d = np.rad2deg(a - k)
    ax1.plot(d, tau, 'b', lw=0.6, label='spring torque')
    if np.any(np.isfinite(d)):
        span = np.array([np.nanmin(d), np.nanmax(d)])
        ax1.plot(span, stiffness_nm_per_rad * np.deg2rad(span), 'r--',
                 label=f'k_s = {stiffness_nm_per_rad:.1f} N m/rad')
    ax1.set_xlabel('spring deflection theta_a - theta_ext (deg)')
    ax1.set_ylabel('torque (N m)')
    ax1.legend(fontsize=8)
    ax2.plot(np.rad2deg(k), tau, 'k', lw=0.6)
    ax2.set_xlabel('knee angle (deg)')
    ax2.set_ylabel('knee torque (N m)')
    for ax in (ax1, ax2):
        ax.grid(True, lw=0.3)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def plot_fsm(cols: Mapping[str, np.ndarray], path: Path,
             phase: tuple[np.ndarray, np.ndarray] | None = None) -> Path:
    """FSM state, brake command and (if recorded) the detected gait phase over time."""
    plt = _plt()
    t = np.asarray(cols['t_s'])
    rows = 3 if phase is not None else 2
    fig, axes = plt.subplots(rows, 1, figsize=(10, 1.8 * rows + 1), sharex=True,
                             constrained_layout=True)
    axes[0].step(t, cols['fsm_state'], where='post', color='r')
    axes[0].set_yticks([1, 2, 3])
    axes[0].set_ylabel('FSM state')
    axes[1].step(t, cols['brake_engage'], where='post', color='k')
    axes[1].set_yticks([0, 1])
    axes[1].set_ylabel('brake')
    if phase is not None:
        axes[2].step(phase[0], phase[1], where='post', color='b')
        axes[2].set_yticks([0, 1, 2, 3])
        axes[2].set_ylabel('gait phase')
    axes[-1].set_xlabel('time (s)')
    for ax in axes:
        ax.grid(True, lw=0.3)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def plot_all(loaded: LoadedRun, scenario: Scenario, summary: Mapping[str, Any],
             log: RunLog, out_dir: Path) -> list[Path]:
    """Every PNG of ``csea-analyze plot``."""
    from .plots import plot_run
    out_dir.mkdir(parents=True, exist_ok=True)
    c = log.columns
    power = power_series(scenario.params, c['torque_command'], c['actuator_velocity'],
                         c['brake_engage'] > 0.5)
    paths = [plot_run(c, power.total_w, out_dir / 'figure_6_5.png', title=scenario.name),
             plot_cycles(summary, out_dir / 'cycles.png'),
             plot_torque_angle(c, scenario.params.actuator.stiffness_nm_per_rad,
                               out_dir / 'torque_angle.png')]
    phase = None
    try:
        t_ns, ph = loaded.run.series('gait_phase', 'phase')
        if t_ns.size:
            phase = ((t_ns - t_ns[0]) * 1e-9 + float(c['t_s'][0]), ph)
    except TopicNotFoundError:
        pass
    paths.append(plot_fsm(c, out_dir / 'fsm.png', phase))
    from . import gait_cycle as gc
    cycles = gc.analysed_cycles(summary)
    unit = gc.cycle_unit(scenario.reference.trajectory)
    paths.append(gc.plot_gait_cycles(c, scenario.params, cycles, out_dir / 'gait_cycle.png',
                                     title=scenario.name, unit=unit))
    paths.append(gc.plot_torque_angle_cycles(c, scenario.params, cycles,
                                             out_dir / 'torque_angle_cycles.png',
                                             title=scenario.name))
    return paths


# -- CSV export ---------------------------------------------------------------------------------
def leaf_fields(run: Run, topic: str) -> list[str]:
    """Field paths of every leaf of the first message of ``topic`` (arrays by index)."""
    first = next(iter(run.messages(topic)), None)
    if first is None:
        return []
    out: list[str] = []

    def walk(obj: Any, prefix: str) -> None:
        if dataclasses.is_dataclass(obj):
            for f in dataclasses.fields(obj):  # constants are ClassVars: not listed
                if f.name.startswith('__') or f.name.isupper():
                    continue
                walk(getattr(obj, f.name), f'{prefix}.{f.name}' if prefix else f.name)
            return
        if isinstance(obj, (list, tuple, np.ndarray)):
            for i, item in enumerate(obj):
                walk(item, f'{prefix}[{i}]')
            return
        out.append(prefix)
    walk(first[1], '')
    return out


def format_value(v: float | None, digits: int = 3) -> str:
    """A figure with ``digits`` decimals, ``-`` where it is missing (None)."""
    return '-' if v is None else f'{v:.{digits}f}'


def format_summary(s: dict) -> str:
    """The run summary (the csea-sim JSON keys) as the few lines the commands print."""
    fv = format_value
    e = s['energy_per_cycle_j']
    k = s['knee_error_max_deg']
    a = s['actuator_error_max_deg']
    f = s['fsm_time_fraction']
    lines = [
        f"scenario {s['scenario']}  seed {s['seed']}  {s['duration_s']:.2f} s simulated  "
        f"{s['cycles']} cycles analysed  stable: {'yes' if s['stable'] else 'NO'}",
        '                       stance    swing      all',
        f"  knee error max deg   {fv(k['stance']):>7}  {fv(k['swing']):>7}  "
        f"{fv(k['all']):>7}",
        f"  actuator error deg   {fv(a['stance']):>7}  {fv(a['swing']):>7}  "
        f"{fv(a['all']):>7}",
        f"  energy per cycle J: electrical {fv(e['electrical'], 2)}, with recuperation "
        f"{fv(e['electrical_with_recuperation'], 2)}, brake {fv(e['brake'], 2)}, "
        f"motor {fv(e['motor'], 2)}",
        f"  peak motor torque {s['peak_motor_torque_nm']:.2f} N m, peak electrical power "
        f"{s['peak_electrical_power_w']:.1f} W",
        '  time in FSM state: ' + ', '.join(f'{n}: {100 * v:.1f} %' for n, v in f.items()),
    ]
    for run in s.get('sweep', {}).get('runs', []):
        lines.append(f"    {s['sweep']['key']} = {run['value']:g}: actuator error "
                     f"{fv(run['actuator_error_max_deg']['all'])} deg, knee error "
                     f"{fv(run['knee_error_max_deg']['all'])} deg, energy per cycle "
                     f"{fv(run['energy_per_cycle_j']['electrical'], 2)} J")
    return '\n'.join(lines)
