"""Benchmark: analysis of a 10-minute 1 kHz recording with every topic of a csea-run.

The recording is generated without DDS: an in-process simulation (``bench_gait_fsm``, the FSM and
brake switching every cycle) is encoded to CDR (csea_ros.analysis.synthetic) and written with
:class:`~csea_ros.recording.mcap_recorder.McapRecorder` (9 topics, about 5.4 million messages).
Measured, in a fresh process each (so the peak memory is the analysis's own):

* ``read``: :func:`csea_ros.analysis.bag.read_run` of the whole file (every topic);
* ``summary``: ``csea-analyze summary`` end to end in process, streamed as it is for a file
  this size (:mod:`csea_ros.analysis.stream`: two worker processes, each reading its half of
  the chunks in 30 s windows and rebuilding the evaluation columns; then
  :func:`~csea_ros.model.evaluation.evaluate`): the target applies to this one;
* ``summary_whole``: the same with the whole file read into memory first (for comparison).

Reported: wall time, messages per second (messages in the file / wall time), peak resident memory
(``resource.getrusage`` ru_maxrss of the process and of its largest worker) and, with
``--tracemalloc``, the peak of Python allocations (``tracemalloc``, numpy included; slow, as
every allocation is traced).
Targets: < 30 s and < 1 GB.  JSON to ``benchmarks/results/analysis.json``.

    python benchmarks/bench_analysis.py [--minutes 10] [--keep PATH]
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULT = ROOT / 'benchmarks' / 'results' / 'analysis.json'
TARGET_S, TARGET_MB = 30.0, 1024.0

_MEASURE = r'''
import json, resource, sys, time, tracemalloc, warnings
mode, path = sys.argv[1], sys.argv[2]
trace = len(sys.argv) > 3 and sys.argv[3] == 'trace'
if trace:
    tracemalloc.start()
t0 = time.perf_counter()
if mode == 'read':
    from csea_ros.analysis.bag import read_run
    run = read_run(path)
    messages = run.message_count()
    extra = {}
else:
    from csea_ros.analysis import report
    read = 'whole' if mode == 'summary_whole' else 'stream'
    loaded, scenario, summary, log = report.summarise_file(path, read=read, workers=2)
    messages = sum(summary['recording']['message_counts'].values())
    extra = {'cycles': summary['cycles'], 'samples': summary['samples'],
             'stable': summary['stable'], 'read': summary['recording']['read'],
             'actuator_error_max_deg': summary['actuator_error_max_deg']['all']}
wall = time.perf_counter() - t0
peak_trace = tracemalloc.get_traced_memory()[1] if trace else None
rss_kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
child_kb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
print(json.dumps({'wall_s': wall, 'messages': messages, 'peak_rss_mb': rss_kb / 1024.0,
                  'peak_rss_worker_mb': child_kb / 1024.0,
                  'peak_tracemalloc_mb': None if peak_trace is None else peak_trace / 2**20,
                  **extra}))
'''


def _child(mode: str, path: Path, trace: bool) -> dict:
    env = dict(os.environ)
    env['PYTHONPATH'] = os.pathsep.join([str(ROOT)] + [p for p in env.get('PYTHONPATH', '')
                                                        .split(os.pathsep) if p])
    env.setdefault('MPLBACKEND', 'Agg')
    args = [sys.executable, '-c', _MEASURE, mode, str(path)] + (['trace'] if trace else [])
    out = subprocess.run(args, env=env, capture_output=True, text=True, timeout=1800, cwd=ROOT)
    if out.returncode != 0:
        raise RuntimeError(f'{mode} failed:\n{out.stderr}')
    return json.loads(out.stdout.strip().splitlines()[-1])


def generate(path: Path, minutes: float) -> dict:
    sys.path.insert(0, str(ROOT))
    from csea_ros.analysis.synthetic import write_run_mcap
    from csea_ros.model.scenario import load_scenario
    from csea_ros.model.simulation import simulate
    t0 = time.perf_counter()
    sc = load_scenario('bench_gait_fsm', [('duration_s', 60.0 * minutes), ('cycles', None)])
    log = simulate(sc)
    t_sim = time.perf_counter() - t0
    write_run_mcap(log, path)
    t_write = time.perf_counter() - t0 - t_sim
    return {'scenario': sc.name, 'simulated_s': sc.run_duration_s, 'rows': len(log),
            'simulate_s': t_sim, 'write_s': t_write,
            'file_mb': path.stat().st_size / 2**20}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--minutes', type=float, default=10.0)
    ap.add_argument('--keep', type=Path, default=None, help='write/reuse the recording here')
    ap.add_argument('--out', type=Path, default=RESULT)
    ap.add_argument('--tracemalloc', action='store_true',
                    help='also measure the tracemalloc peak (several times slower)')
    args = ap.parse_args(argv)
    tmp = None
    if args.keep is not None:
        path = args.keep
    else:
        tmp = tempfile.TemporaryDirectory(prefix='bench_analysis_')
        path = Path(tmp.name) / 'run.mcap'
    try:
        gen = {'reused': True, 'file_mb': path.stat().st_size / 2**20} if path.is_file() \
            else generate(path, args.minutes)
        print(f'recording: {path} ({gen["file_mb"]:.0f} MB) {gen}', flush=True)
        results = {}
        for mode in ('read', 'summary', 'summary_whole'):
            # the streamed summary three times (median wall time, largest RSS): the machine's
            # two cores are shared, single runs vary by tens of percent
            runs = [_child(mode, path, trace=False) for _ in range(3 if mode == 'summary' else 1)]
            r = dict(sorted(runs, key=lambda x: x['wall_s'])[len(runs) // 2])
            r['wall_s_all'] = [x['wall_s'] for x in runs]
            r['peak_rss_mb'] = max(x['peak_rss_mb'] for x in runs)
            r['peak_rss_worker_mb'] = max(x['peak_rss_worker_mb'] for x in runs)
            results[mode] = r
            print(f'  {mode}: {results[mode]}', flush=True)
            if args.tracemalloc:  # slow: every Python allocation of 5 million messages traced
                traced = _child(mode, path, trace=True)
                results[mode]['peak_tracemalloc_mb'] = traced['peak_tracemalloc_mb']
        messages = results['read']['messages']
        for r in results.values():
            r['messages_per_s'] = messages / r['wall_s']
        main_result = results['summary']
        doc = {
            'benchmark': 'analysis of a recorded run (bag.read_run, csea-analyze summary)',
            'machine': {'cpu': platform.processor() or platform.machine(),
                        'cores': os.cpu_count(), 'python': platform.python_version()},
            'recording': {**gen, 'minutes': args.minutes, 'messages': messages,
                          'topics': 9, 'rate_hz': 1000.0},
            'results': results,
            'targets': {'wall_s': TARGET_S, 'peak_rss_mb': TARGET_MB},
            # the streamed summary is what csea-analyze does for a file this size
            'within_targets': bool(main_result['wall_s'] < TARGET_S
                                   and max(main_result['peak_rss_mb'],
                                           main_result['peak_rss_worker_mb']) < TARGET_MB),
        }
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(doc, indent=2) + '\n', encoding='utf-8')
        for mode, r in results.items():
            traced = r.get('peak_tracemalloc_mb')
            print(f'{mode:8s}: {r["wall_s"]:6.1f} s, {r["messages_per_s"] / 1e3:8.0f} k msg/s, '
                  f'peak RSS {r["peak_rss_mb"]:6.0f} MB'
                  + ('' if traced is None else f', peak tracemalloc {traced:6.0f} MB'))
        print(f'within targets (< {TARGET_S:.0f} s, < {TARGET_MB:.0f} MB): '
              f'{doc["within_targets"]}; {args.out}')
        return 0 if doc['within_targets'] else 1
    finally:
        if tmp is not None:
            tmp.cleanup()


if __name__ == '__main__':
    sys.exit(main())
