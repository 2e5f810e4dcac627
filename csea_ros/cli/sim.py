"""csea-sim: run a scenario of the thesis in process (no ROS) and summarise it.

    csea-sim --scenario thesis_sim [--set key=value ...] [--seed N]
             [--json PATH] [--plot PATH] [--csv PATH] [--out DIR] [--sweep | --no-sweep] [--quiet]

``--set`` addresses the merged scenario document with dotted keys, for example
``reference.cycle_period_s=1.0``, ``reference.subject_mass_kg=90``, ``cycles=5``,
``params.actuator.stiffness_nm_per_rad=300``, ``params.controller.fsm.trigger=cycle_time``,
``disturbance.torque_noise_std_nm=0.5``.  Unknown keys and invalid values are rejected with the
key's name.  ``--out DIR`` writes ``DIR/<scenario>-<time>/{summary.json,plot.png}``.
Scenarios with a ``sweep`` (bench_sine, bench_gait) run every value unless ``--no-sweep``,
showing each value as it finishes on stderr (a bar on a terminal) unless ``--quiet``.
Exit code 0 when the run is stable, 1 when it is not, 2 on bad input.
"""
from __future__ import annotations

import argparse
import csv
import json
import math
import sys
import time
from pathlib import Path

from ..analysis.plots import plot_log
from ..analysis.report import format_summary, format_value
from ..model.scenario import Scenario, load_scenario
from ..model.simulation import LOG_COLUMNS, RunLog, combine_sweep, simulate, summarise
from .scenario_args import add_scenario_arguments, scenario_from_args


def write_csv(log: RunLog, path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open('w', newline='', encoding='utf-8') as fh:
        w = csv.writer(fh)
        w.writerow(LOG_COLUMNS)
        cols = [log.columns[c] for c in LOG_COLUMNS]
        for i in range(len(log)):
            w.writerow([f'{c[i]:.9g}' for c in cols])


def run(scenario: Scenario, sweep: bool, quiet: bool = True) -> tuple[dict, RunLog]:
    """The scenario, or every value of its sweep (progress on stderr unless ``quiet``)."""
    if sweep and scenario.sweep_key and scenario.sweep_values:
        from .progress import StepProgress
        summaries, logs = [], []
        progress = StepProgress(len(scenario.sweep_values), 'csea-sim',
                                f'sweep {scenario.sweep_key}', quiet=quiet)
        try:
            for value in scenario.sweep_values:
                sc = load_scenario(scenario.document.get('name', scenario.name),
                                   sets=[(scenario.sweep_key, value)], seed=scenario.seed)
                sc = _with_document_sets(scenario, sc, value)
                log = simulate(sc)
                summaries.append(summarise(log))
                logs.append(log)
                err = summaries[-1]['actuator_error_max_deg']['all']
                progress.done(f'{value:g}: actuator error {format_value(err)} deg, '
                              f'{"stable" if summaries[-1]["stable"] else "NOT stable"}')
        finally:
            progress.close()
        return combine_sweep(scenario.sweep_key, list(scenario.sweep_values), summaries), logs[-1]
    log = simulate(scenario)
    return summarise(log), log


def _with_document_sets(base: Scenario, fresh: Scenario, value: float) -> Scenario:
    """Re-apply the caller's --set values on top of the sweep value (the base document)."""
    import copy

    from ..model.scenario import apply_set, scenario_from_document
    if base.sweep_key is None:
        raise ValueError(f'scenario {base.name} has no sweep')
    doc = copy.deepcopy(base.document)
    apply_set(doc, base.sweep_key, value)
    return scenario_from_document(doc, Path(base.name))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog='csea-sim', description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    add_scenario_arguments(ap)
    ap.add_argument('--json', type=Path, default=None)
    ap.add_argument('--plot', type=Path, default=None)
    ap.add_argument('--csv', type=Path, default=None)
    ap.add_argument('--out', type=Path, default=None, help='write DIR/<scenario>-<time>/')
    ap.add_argument('--sweep', dest='sweep', action='store_true', default=True)
    ap.add_argument('--no-sweep', dest='sweep', action='store_false')
    ap.add_argument('--quiet', action='store_true', help='no progress of a sweep on stderr')
    args = ap.parse_args(argv)
    scenario = scenario_from_args('csea-sim', args)
    if isinstance(scenario, int):
        return scenario
    if scenario.session is not None:
        print(f'csea-sim: scenario {scenario.name} is a session (a high-level controller drives '
              'the reference over the graph): run it with csea-run', file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    summary, log = run(scenario, args.sweep, quiet=args.quiet)
    wall = time.perf_counter() - t0
    summary['wall_time_s'] = wall
    summary['real_time_factor'] = summary['duration_s'] / wall if wall > 0 else math.inf
    json_path, plot_path = args.json, args.plot
    if args.out is not None:
        run_dir = args.out / f"{scenario.name}-{time.strftime('%Y%m%d-%H%M%S')}"
        json_path = json_path or run_dir / 'summary.json'
        plot_path = plot_path or run_dir / 'plot.png'
    print(format_summary(summary))
    print(f'  wall time {wall:.2f} s, real-time factor {summary["real_time_factor"]:.1f}')
    if json_path is not None:
        json_path.parent.mkdir(parents=True, exist_ok=True)
        json_path.write_text(json.dumps(summary, indent=2) + '\n', encoding='utf-8')
        print(f'  summary: {json_path}')
    if plot_path is not None:
        print(f'  plot: {plot_log(log, plot_path)}')
    if args.csv is not None:
        write_csv(log, args.csv)
        print(f'  csv: {args.csv}')
    return 0 if summary['stable'] else 1


if __name__ == '__main__':
    sys.exit(main())
