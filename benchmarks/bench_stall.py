"""Benchmark: a stall of one process in the real-time loop (the protocol of the stall issue).

    .venv/bin/python benchmarks/bench_stall.py [--baseline REV] [--hog-runs 10] [--quick]

A real-time ``thesis_sim`` (8 gait cycles of 1.3 s, ``csea-run --mode realtime``) in which one
node process is stopped (SIGSTOP of its process group, a timed sleep, SIGCONT) six times, 1.37 s
apart, so the stalls fall at different gait phases.  The pauser here is external (it finds the
node by its command line), so the same protocol runs against this checkout and against a
baseline revision in the same benchmark run: ``--baseline REV`` (default: the commit before the
law went to the device, 4b761b0) is checked out into a git worktree in the temporary
directory (``csea-bench-baseline-REV``) with a venv of its own (built on first use).

Cases: no stall; the reference stopped 20, 50, 100, 200 ms; the controller 20, 50, 100, 200,
500 ms; then ``--hog-runs`` unstalled runs beside a one-core CPU hog (a busy loop in a process
of its own).  Per run: stable (the summary's, and for this checkout also on every plant
sample), the max knee error (summary: analysed cycles; plant time: every ``sim/ground_truth``
sample against the recorded reference trajectory), the largest applied-torque step per period
away from the brake's switching, the actuator error at any brake engagement, the knee's range.
Prints a table and writes benchmarks/results/stall.json.  DDS stays on loopback.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
os.environ.setdefault('ROS_DOMAIN_ID', str(10 + os.getpid() % 90))
DEFAULT_BASELINE = '4b761b0'
CASES = [(None, 0.0)] + [('reference', p) for p in (0.02, 0.05, 0.1, 0.2)] + \
    [('impedance_controller', p) for p in (0.02, 0.05, 0.1, 0.2, 0.5)]


def _machine() -> dict:
    lscpu = subprocess.run(['lscpu'], capture_output=True, text=True).stdout
    model = next((line.split(':', 1)[1].strip() for line in lscpu.splitlines()
                  if line.startswith('Model name')), '')
    return {'nproc': os.cpu_count(), 'cpu': model, 'python': platform.python_version(),
            'load_average_at_start': os.getloadavg()}


def _baseline_python(rev: str) -> Path:
    """A worktree of ``rev`` with its own venv (make venv there: wheels, interfaces)."""
    # outside this checkout: a venv built below it picked up this checkout's message libraries
    where = Path(tempfile.gettempdir()) / f'csea-bench-baseline-{rev}'
    if not where.exists():
        where.parent.mkdir(parents=True, exist_ok=True)
        subprocess.run(['git', '-C', str(ROOT), 'worktree', 'add', '--detach', str(where), rev],
                       check=True)
    py = where / '.venv' / 'bin' / 'python'
    if not (where / '.venv' / '.pkg').exists():
        # a clean environment: nothing of this checkout's venv (library paths) may leak in
        keep = {k: v for k, v in os.environ.items() if k in ('PATH', 'HOME', 'LANG', 'TMPDIR')}
        subprocess.run(['make', '-C', str(where), 'venv'], check=True, env=keep)
    return py


def _node_pid(out_dir: Path, node: str) -> int | None:
    """The process of ``node`` started for this run (its command line names the run's params
    file)."""
    needle = f'csea_ros.nodes.{node}_node'
    params = str(out_dir / 'params.yaml')
    for d in Path('/proc').iterdir():
        if not d.name.isdigit():
            continue
        try:
            cmd = (d / 'cmdline').read_bytes().split(b'\0')
        except OSError:
            continue
        args = [c.decode(errors='replace') for c in cmd]
        if needle in args and params in args:
            return int(d.name)
    return None


def _pauser(out_dir: Path, node: str, pause_s: float, done: list[dict],
            stop: threading.Event) -> None:
    log = out_dir / 'sim_plant.log'
    while not stop.is_set():
        if log.exists() and 'graph ready: starting' in log.read_text(errors='replace'):
            break
        time.sleep(0.02)
    t_start = time.monotonic()
    pid = _node_pid(out_dir, node)
    if pid is None:
        return
    for i in range(6):
        while not stop.is_set() and time.monotonic() < t_start + 1.0 + 1.37 * i:
            time.sleep(0.002)
        if stop.is_set():
            return
        t0_ns = time.time_ns()
        t0 = time.monotonic()
        try:
            os.killpg(pid, signal.SIGSTOP)
            time.sleep(pause_s)
        except ProcessLookupError:
            return
        finally:
            try:
                os.killpg(pid, signal.SIGCONT)
            except ProcessLookupError:
                pass
        done.append({'node': node, 'start_unix_ns': t0_ns, 'pause_s': time.monotonic() - t0})


def _hog() -> subprocess.Popen:
    return subprocess.Popen([sys.executable, '-c', 'while True: pass'])


def one_run(python: Path, cwd: Path, node: str | None, pause_s: float, tmp: Path,
            label: str) -> dict:
    out = tmp / label
    cmd = [str(python), '-m', 'csea_ros.cli.run', '--scenario', 'thesis_sim', '--mode',
           'realtime', '--set', 'cycles=8', '--out', str(out), '--no-plot', '--timeout', '150']
    pauses: list[dict] = []
    stop = threading.Event()
    thread = None
    if node is not None:
        thread = threading.Thread(target=_pauser, args=(out, node, pause_s, pauses, stop),
                                  daemon=True)
        thread.start()
    env = dict(os.environ)
    if cwd != ROOT:
        # this interpreter's venv put its own library paths into the environment (the ROS
        # wheels' start-up hook): the baseline must find its own message libraries
        venv = str(ROOT / '.venv')
        for key in ('AMENT_PREFIX_PATH', 'LD_LIBRARY_PATH', 'CMAKE_PREFIX_PATH'):
            if key in env:
                env[key] = env[key].replace(venv, str(cwd / '.venv'))
        env.pop('PYTHONPATH', None)
    r = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=300, env=env)
    stop.set()
    if thread is not None:
        thread.join(5)
    row: dict = {'node': node, 'pause_s': pause_s, 'exit': r.returncode,
                 'pauses_measured_s': [round(p['pause_s'], 4) for p in pauses]}
    summary_path = out / 'summary.json'
    if not summary_path.exists():
        row['error'] = (r.stdout + r.stderr)[-500:]
        return row
    s = json.loads(summary_path.read_text())
    row['stable'] = s['stable']
    row['knee_error_max_deg'] = s['knee_error_max_deg']['all']
    row['peak_motor_torque_nm'] = s['peak_motor_torque_nm']
    if str(ROOT / 'csea_ros') not in ''.join(sys.path):
        sys.path.insert(0, str(ROOT))
    if (out / 'run.mcap').exists() and cwd == ROOT:
        from csea_ros.analysis.bag import read_run
        from csea_ros.analysis.realtime import plant_time_figures
        try:
            rt = plant_time_figures(read_run(out / 'run.mcap'), pauses, settle_s=1.3)
            row['plant_time'] = {k: v for k, v in rt.items() if k != 'pauses'}
            row['plant_time']['recovery_s_max'] = max(
                (p['recovery_s'] for p in rt['pauses'] if p['recovery_s'] is not None),
                default=None)
            row['stable'] = bool(row['stable'] and rt['knee_error_max_deg'] < 20.0)
        except (ValueError, KeyError) as exc:
            row['plant_time_error'] = str(exc)
    return row


def _fmt(row: dict) -> str:
    what = 'none' if row['node'] is None else f"{row['node']} {row['pause_s'] * 1e3:.0f} ms"
    if 'error' in row:
        return f'{what:32s} run failed: {row["error"][-120:]!r}'
    pt = row.get('plant_time') or {}
    extra = ''
    if pt:
        extra = (f"  every sample {pt['knee_error_max_deg']:7.2f} deg, knee "
                 f"{pt['knee_angle_range_deg'][0]:6.1f}..{pt['knee_angle_range_deg'][1]:6.1f}, "
                 f"step {pt['torque_step_max_outside_brake_switch_nm']:5.2f} N m, brake-on "
                 f"error {pt['brake_engage_actuator_error_max_deg'] or 0.0:4.2f} deg")
    return (f"{what:32s} stable {'yes' if row['stable'] else 'NO ':3s} knee error "
            f"{row['knee_error_max_deg']:8.2f} deg, peak torque {row['peak_motor_torque_nm']:5.1f}"
            f"{extra}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--baseline', default=DEFAULT_BASELINE,
                    help='revision to measure beside this checkout; "" = none')
    ap.add_argument('--hog-runs', type=int, default=10)
    ap.add_argument('--quick', action='store_true', help='no stall, 100 ms and 500 ms only')
    ap.add_argument('--out', type=Path, default=ROOT / 'benchmarks' / 'results' / 'stall.json')
    args = ap.parse_args(argv)
    cases = CASES if not args.quick else [c for c in CASES if c[1] in (0.0, 0.1, 0.5)]
    result: dict = {'machine': _machine(), 'protocol': 'thesis_sim real time, 8 cycles, six '
                    'stalls 1.37 s apart from 1.0 s after the loop starts', 'runs': {}}
    targets = [('this', Path(sys.executable), ROOT)]
    if args.baseline:
        py = _baseline_python(args.baseline)
        targets.append((f'baseline {args.baseline}', py, py.parents[2]))
    with tempfile.TemporaryDirectory(prefix='bench-stall-') as tmp_dir:
        tmp = Path(tmp_dir)
        for node, pause in cases:
            for name, py, cwd in targets:
                label = f'{name.split()[0]}-{node}-{int(pause * 1e3)}'
                row = one_run(py, cwd, node, pause, tmp, label)
                result['runs'].setdefault(name, []).append(row)
                print(f'[{name:17s}] {_fmt(row)}', flush=True)
        hog_rows = []
        for i in range(args.hog_runs):
            hog = _hog()
            try:
                row = one_run(Path(sys.executable), ROOT, None, 0.0, tmp, f'hog-{i}')
            finally:
                hog.kill()
                hog.wait()
            hog_rows.append(row)
            print(f'[hog {i:2d}           ] {_fmt(row)}', flush=True)
        if hog_rows:
            ok = [r for r in hog_rows if 'error' not in r]
            result['cpu_hog'] = {
                'runs': hog_rows, 'all_stable': all(r['stable'] for r in ok) and len(ok) ==
                len(hog_rows),
                'worst_knee_error_max_deg': max(r['knee_error_max_deg'] for r in ok),
                'worst_plant_time_knee_error_max_deg': max(
                    (r['plant_time']['knee_error_max_deg'] for r in ok if 'plant_time' in r),
                    default=None)}
            print(f"cpu hog: {len(hog_rows)} runs, all stable: {result['cpu_hog']['all_stable']}, "
                  f"worst knee error {result['cpu_hog']['worst_knee_error_max_deg']:.2f} deg "
                  f"(every sample: {result['cpu_hog']['worst_plant_time_knee_error_max_deg']})")
    result['machine']['load_average_at_end'] = os.getloadavg()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + '\n')
    print(f'wrote {args.out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
