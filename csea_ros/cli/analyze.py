"""csea-analyze: analyse recorded MCAP runs without ROS (``ros2 run csea_ros csea-analyze``).

    csea-analyze summary RUN.mcap [--json PATH] [--plot PATH] [--cycles reference|gait_phase]
    csea-analyze compare A.mcap B.mcap ... [--json PATH] [--csv PATH]
    csea-analyze compare A/run.mcap B/run.mcap ... --report DIR
    csea-analyze plot RUN.mcap --out DIR
    csea-analyze report RUN.mcap --out DIR
    csea-analyze csv RUN.mcap --topic T [--fields F ...] --out PATH
    csea-analyze identify RUN.mcap [RUN2.mcap ...] --out params.yaml [--experiment E]

``summary`` rebuilds the evaluation columns from the recorded topics (the mapping of csea-run),
segments the run into gait cycles or sine periods (the reference's progress, or the detected
cycles of ``gait_phase`` with ``--cycles gait_phase``) and evaluates it with
:func:`csea_ros.model.evaluation.evaluate`: the JSON has the keys of ``csea-sim`` (first and
last cycle excluded as in section 7.6, per the scenario) plus ``recording`` (file state,
message counts).  ``compare`` prints Table 7.3's columns side by side (max actuator error, max
knee/pendulum error, electrical energy per cycle: mean and standard deviation over the cycles).
Each run is labelled by its directory (csea-run's file is always ``run.mcap``; more parent
directories where two labels would be the same) and its scenario.  ``--report DIR`` writes one
HTML page with the runs side by side.
``plot`` writes figure_6_5.png (the layout of Figure 6.5), cycles.png (error and energy per
cycle), torque_angle.png (spring torque over deflection with the k_s line, knee torque-angle
loop), fsm.png (FSM state, brake, detected gait phase), gait_cycle.png (every analysed cycle over
0-100 %, mean ± SD, reference dashed, FSM states shaded) and torque_angle_cycles.png (the loop
per cycle).  ``report`` writes DIR/report.html, one self-contained page: the summary's keys,
every figure, faults, /diagnostics, the node logs' warnings, scenario and parameters.
``csv`` exports any topic's fields.
``identify`` runs the identification of section 7.3 on identify_pendulum / identify_stiffness /
identify_friction runs (the experiment from the run's scenario name or ``--experiment``) and
writes a parameter file with the schema of config/params/test_bench.yaml.

The scenario of a run comes from its metadata (csea-run stores the merged scenario document);
``--scenario NAME [--set key=value]`` overrides it.  A truncated file (killed recorder) is read
up to its last complete chunk and analysed as far as it goes.

Exit status: 0 done; 1 the run was unstable (as csea-sim); 2 unusable input (no such file, not
MCAP, empty, required topics missing, bad arguments); 3 partial result (truncated or damaged
file, no complete cycle, one of several runs failed); 4 internal error (message, no traceback;
``--debug`` shows it).
"""
from __future__ import annotations

import argparse
import csv
import json
import sys
import traceback
from pathlib import Path
from typing import Any

import numpy as np

from ..analysis import report
from ..analysis.bag import FieldPathError, TopicNotFoundError
from ..analysis.report import (
    EXIT_INPUT,
    EXIT_INTERNAL,
    EXIT_OK,
    EXIT_PARTIAL,
    EXIT_UNSTABLE,
    AnalysisError,
    LoadedRun,
)
from ..model.params import ParameterError
from ..model.scenario import parse_set

PROG = 'csea-analyze'


def _err(msg: str) -> None:
    print(f'{PROG}: {msg}', file=sys.stderr)


def _warn_partial(loaded: LoadedRun) -> None:
    for w in loaded.warnings:
        _err(f'warning: {w}')
    if loaded.run.truncated and not loaded.warnings:
        _err(f'warning: {loaded.path} is truncated; analysed what was readable')


def _scenario(loaded: LoadedRun, args: argparse.Namespace) -> Any:
    try:
        sets = parse_set(args.sets)
    except ParameterError as exc:
        raise AnalysisError(str(exc)) from None
    return report.scenario_of(loaded.run, args.scenario, sets)


def _summarise(path: Path, args: argparse.Namespace) -> tuple[LoadedRun, Any, dict, Any]:
    try:
        sets = parse_set(args.sets)
    except ParameterError as exc:
        raise AnalysisError(str(exc)) from None
    loaded, scenario, summary, log = report.summarise_file(
        path, args.scenario, sets, args.cycles, args.read, args.workers,
        on_part=None if args.quiet else _reading_progress(Path(path)))
    _warn_partial(loaded)
    return loaded, scenario, summary, log


def _reading_progress(path: Path) -> Any:
    """Progress of reading a large file in parts (stderr: a bar on a terminal, a line per part
    otherwise)."""
    from ..analysis.progress import StepProgress
    shown: list[StepProgress] = []

    def on_part(done: int, total: int) -> None:
        if not shown:
            shown.append(StepProgress(total, PROG, f'reading {path.name}'))
        size_mb = path.stat().st_size / 2 ** 20 if path.is_file() else 0.0
        shown[0].done(f'{size_mb:.0f} MB')
        if done == total:
            shown[0].close()
    return on_part


def _write_json(path: Path, data: Any) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=2, default=str) + '\n', encoding='utf-8')


def _status(summary: dict, loaded: LoadedRun) -> int:
    if loaded.partial:
        return EXIT_PARTIAL
    if summary.get('cycles', 0) == 0:
        return EXIT_PARTIAL
    return EXIT_OK if summary.get('stable') else EXIT_UNSTABLE


# -- subcommands ----------------------------------------------------------------------------------
def cmd_summary(args: argparse.Namespace) -> int:
    loaded, _scenario_, summary, log = _summarise(args.run, args)
    print(report.format_summary(summary))
    if summary['cycles'] == 0:
        _err('warning: no complete cycle in the run: the figures are over the whole run and '
             'energy_per_cycle_j is null')
    if args.json is not None:
        _write_json(args.json, summary)
        print(f'  summary: {args.json}')
    if args.plot is not None:
        from ..analysis.plots import plot_log
        print(f'  plot: {plot_log(log, args.plot)}')
    return _status(summary, loaded)


def cmd_compare(args: argparse.Namespace) -> int:
    from ..analysis import html_report
    rows: list[dict[str, Any]] = []
    pages: list[html_report.RunPage] = []
    worst = EXIT_OK
    for path, name in zip(args.runs, report.run_labels(args.runs), strict=True):
        try:
            loaded, sc, summary, log = _summarise(path, args)
            if args.report is not None:
                pages.append(html_report.RunPage(name, loaded, sc, summary, log))
            row = report.compare_row(name, summary)
            row['path'] = str(path)
            row['truncated'] = loaded.run.truncated
            rows.append(row)
            if _status(summary, loaded) == EXIT_PARTIAL:
                worst = max(worst, EXIT_PARTIAL)
        except AnalysisError as exc:
            _err(str(exc))
            rows.append({'run': name, 'path': str(path), 'error': str(exc)})
            worst = max(worst, EXIT_PARTIAL)
    print(report.format_compare(rows))
    if args.json is not None:
        _write_json(args.json, rows)
        print(f'  json: {args.json}')
    if args.csv is not None:
        keys: list[str] = []
        for r in rows:
            keys += [k for k in r if k not in keys]
        args.csv.parent.mkdir(parents=True, exist_ok=True)
        with args.csv.open('w', newline='', encoding='utf-8') as fh:
            w = csv.DictWriter(fh, fieldnames=keys)
            w.writeheader()
            w.writerows(rows)
        print(f'  csv: {args.csv}')
    if args.report is not None and pages:
        print(f'  report: {html_report.write_compare_report(pages, rows, args.report)}')
    if all('error' in r for r in rows):
        return EXIT_INPUT
    return worst


def cmd_plot(args: argparse.Namespace) -> int:
    loaded, scenario, summary, log = _summarise(args.run, args)
    for p in report.plot_all(loaded, scenario, summary, log, args.out):
        print(f'  plot: {p}')
    return EXIT_PARTIAL if loaded.partial else EXIT_OK


def cmd_report(args: argparse.Namespace) -> int:
    from ..analysis import html_report
    loaded, scenario, summary, log = _summarise(args.run, args)
    label = report.run_labels([args.run])[0]
    page = html_report.RunPage(label, loaded, scenario, summary, log)
    print(f'  report: {html_report.write_run_report(page, args.out)}')
    return _status(summary, loaded)


def cmd_csv(args: argparse.Namespace) -> int:
    loaded = report.open_run(args.run)
    _warn_partial(loaded)
    run = loaded.run
    try:
        topic = run.resolve_topic(args.topic)
        fields = args.fields or report.leaf_fields(run, topic)
        if not fields:
            raise AnalysisError(f'{topic} has no messages: nothing to export')
        t_ns = run.times(topic)
        columns = [run.series(topic, f)[1] for f in fields]
    except TopicNotFoundError as exc:
        raise AnalysisError(str(exc)) from None
    except FieldPathError as exc:
        raise AnalysisError(f'{args.topic}: {exc}; fields: '
                            f'{", ".join(report.leaf_fields(run, args.topic))}') from None
    args.out.parent.mkdir(parents=True, exist_ok=True)
    with args.out.open('w', newline='', encoding='utf-8') as fh:
        w = csv.writer(fh)
        w.writerow(['log_time_ns', *fields])
        for i in range(t_ns.size):
            w.writerow([int(t_ns[i]), *[_cell(c[i]) for c in columns]])
    print(f'  csv: {args.out} ({t_ns.size} rows, {len(fields)} fields of {topic})')
    return EXIT_PARTIAL if loaded.partial else EXIT_OK


def _cell(v: Any) -> Any:
    if isinstance(v, (float, np.floating)):
        return f'{float(v):.12g}'
    if isinstance(v, np.integer):
        return int(v)
    return v


def _experiment(loaded: LoadedRun, scenario: Any, forced: str | None) -> str:
    from ..analysis.identification import EXPERIMENTS
    if forced:
        return forced
    name = scenario.name
    for e in EXPERIMENTS:
        if name.startswith(f'identify_{e}'):
            return e
    raise AnalysisError(f'{loaded.path}: scenario {name!r} is not an identification run '
                        '(identify_pendulum, identify_stiffness, identify_friction); give '
                        '--experiment')


def cmd_identify(args: argparse.Namespace) -> int:
    from ..analysis import identification as idn
    if args.experiment and len(args.runs) > 1:
        raise AnalysisError('--experiment applies to one run; give one run per call')
    jobs = []
    partial = False
    for path in args.runs:
        loaded = report.open_run(path)
        _warn_partial(loaded)
        partial |= loaded.partial
        scenario = _scenario(loaded, args)
        jobs.append((_experiment(loaded, scenario, args.experiment), loaded, scenario))
    order = {e: i for i, e in enumerate(idn.EXPERIMENTS)}
    jobs.sort(key=lambda j: order[j[0]])  # the pendulum first: Eq 7.6 needs m_p l_p,cg
    keys: dict[str, float] = {}
    results = []
    for exp, loaded, scenario in jobs:
        cols = report.columns_of(loaded, scenario)
        p = scenario.params
        g = p.load.gravity_m_per_s2
        try:
            if exp == 'pendulum':
                res = idn.identify_pendulum(cols, gravity_m_per_s2=g)
            elif exp == 'stiffness':
                ml = keys.get('load.mass_moment_kg_m', args.mass_moment or
                              p.load.mass_moment_kg_m)
                res = idn.identify_stiffness(cols, ml, gravity_m_per_s2=g)
            else:
                res = idn.identify_friction(cols, args.inertia or p.actuator.inertia_kg_m2)
        except idn.IdentificationError as exc:
            raise AnalysisError(f'{loaded.path}: {exp}: {exc}', EXIT_PARTIAL) from None
        keys.update(res['keys'])
        res['run'] = str(loaded.path)
        results.append(res)
        print(f'{loaded.path.name}: {exp}')
        for k, v in res['keys'].items():
            print(f'  {k} = {v:.6g}')
    out = idn.write_params_file(args.out, keys, base=args.base,
                                sources=[str(j[1].path) for j in jobs])
    print(f'  parameter file: {out}')
    if args.json is not None:
        _write_json(args.json, [idn.result_to_json(r) for r in results])
        print(f'  details: {args.json}')
    return EXIT_PARTIAL if partial else EXIT_OK


# -- command line -------------------------------------------------------------------------------
def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog=PROG, description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--debug', action='store_true', help='show tracebacks of internal errors')
    sub = ap.add_subparsers(dest='command', required=True)

    def common(p: argparse.ArgumentParser) -> None:
        p.add_argument('--scenario', default=None,
                       help="scenario (name or YAML path) instead of the run's metadata")
        p.add_argument('--set', dest='sets', action='append', default=[], metavar='KEY=VALUE',
                       help='override a key of the scenario')
        p.add_argument('--cycles', choices=('reference', 'gait_phase'), default='reference',
                       help='segment by the reference period or by detected gait cycles')
        p.add_argument('--read', choices=('auto', 'whole', 'stream'), default='auto',
                       help='read the file whole, or stream it in windows (auto: > 64 MB)')
        p.add_argument('--workers', type=int, default=2,
                       help='worker processes when streaming a complete file')
        p.add_argument('--quiet', action='store_true',
                       help='no progress on stderr while a large file is read')

    p = sub.add_parser('summary', help='figures per cycle and over the run (csea-sim keys)')
    p.add_argument('run', type=Path)
    p.add_argument('--json', type=Path)
    p.add_argument('--plot', type=Path)
    common(p)
    p.set_defaults(func=cmd_summary)
    p = sub.add_parser('compare', help='Table 7.3 side by side')
    p.add_argument('runs', type=Path, nargs='+')
    p.add_argument('--json', type=Path)
    p.add_argument('--csv', type=Path)
    p.add_argument('--report', type=Path, metavar='DIR',
                   help='also write DIR/report.html with the runs side by side')
    common(p)
    p.set_defaults(func=cmd_compare)
    p = sub.add_parser('report', help='one self-contained HTML page of a run')
    p.add_argument('run', type=Path)
    p.add_argument('--out', type=Path, required=True, metavar='DIR',
                   help='writes DIR/report.html (and the figures as PNG in DIR/figures)')
    common(p)
    p.set_defaults(func=cmd_report)
    p = sub.add_parser('plot', help='PNG figures of a run')
    p.add_argument('run', type=Path)
    p.add_argument('--out', type=Path, required=True)
    common(p)
    p.set_defaults(func=cmd_plot)
    p = sub.add_parser('csv', help='CSV export of one topic')
    p.add_argument('run', type=Path)
    p.add_argument('--topic', required=True)
    p.add_argument('--fields', nargs='+', default=None)
    p.add_argument('--out', type=Path, required=True)
    p.set_defaults(func=cmd_csv)
    p = sub.add_parser('identify', help='section 7.3 identification -> parameter file')
    p.add_argument('runs', type=Path, nargs='+')
    p.add_argument('--out', type=Path, required=True)
    p.add_argument('--json', type=Path, help='details of every fit')
    p.add_argument('--experiment', choices=('pendulum', 'stiffness', 'friction'))
    p.add_argument('--base', type=Path, help='parameter file to start from (test_bench)')
    p.add_argument('--mass-moment', type=float, default=None,
                   help='m_p l_p,cg for Eq 7.6 if no pendulum run is given (kg m)')
    p.add_argument('--inertia', type=float, default=None,
                   help='I_a for the inverse dynamics (default: the scenario value)')
    common(p)
    p.set_defaults(func=cmd_identify)
    return ap


def main(argv: list[str] | None = None) -> int:
    ap = _parser()
    try:
        args = ap.parse_args(argv)
    except SystemExit as exc:  # argparse: --help (0) or a usage error (2)
        return int(exc.code or 0) if isinstance(exc.code, int) else EXIT_INPUT
    try:
        return int(args.func(args))
    except AnalysisError as exc:
        _err(str(exc))
        return exc.code
    except ParameterError as exc:
        _err(str(exc))
        return EXIT_INPUT
    except KeyboardInterrupt:
        _err('interrupted')
        return 130
    except Exception as exc:  # never a traceback for the user; --debug shows it
        if args.debug:
            traceback.print_exc()
        _err(f'internal error: {type(exc).__name__}: {exc} (run with --debug for details)')
        return EXIT_INTERNAL


if __name__ == '__main__':
    sys.exit(main())


__all__ = ['main']
