"""Separate processes against composed nodes (``csea-run --compose``), side by side in one run.

    .venv/bin/python benchmarks/bench_compose.py            # full (the figures of the README)
    .venv/bin/python benchmarks/bench_compose.py --short    # a few minutes, while developing

For each arrangement (``none``: every node its own process; ``rt``: plant or bridge and
controller in one ``knee_container``; lockstep also ``all``: every node and the recorder in
one), one after the other, alternating, so that both see the same machine:

* **real time at 1 kHz with sim_plant** (``thesis_sim``): periods on time, missed periods,
  period jitter, sensor-to-command latency p50/p99 (command arrival at the plant minus the stamp
  of the joint state it answers), max knee error on every plant sample, CPU per process; beside
  it the machine's floor, the bare 1 kHz loop of ``platform_floor.py`` (SCHED_FIFO 50) for as
  long as the plant's loop, right before each run;
* **the closed loop through the hardware bridge at 1 kHz** (``bench_sine_bridge`` with
  ``params.controller.rate_hz=1000``; the simulated EPOS and IMU in their own ``sim_devices``
  process on the loopback CAN bus): SYNC/s, missed periods, max knee error against the
  in-process loop's, latched faults, CPU per process (the devices' process listed apart);
  beside it the floor as above;
* **lockstep thesis_sim with recording**, every sample kept: the loop's real-time factor and
  the wall time of ``csea-run`` from start to its printed summary (``make sim`` without make);
* **the SYNC round trip** that paces the bridge's loop (no ROS): ``EposDriver.cycle()`` (RPDO +
  SYNC out, the two TPDOs back) against a SimEpos in this process on the virtual bus and in
  another process on ``csea_udp``, back to back, p50/p99/max.

Each figure carries ``/proc/loadavg`` at its start and end (other jobs share this 2-core
machine).  Prints a table and writes ``benchmarks/results/compose.json`` (``--out``).
DDS stays on loopback.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
os.environ.setdefault('ROS_DOMAIN_ID', str(10 + os.getpid() % 90))

from csea_ros.cli.run import DEFAULT_RT_PRIORITY, analyse, run_graph  # noqa: E402
from csea_ros.model.scenario import load_scenario  # noqa: E402


def loadavg() -> list[float]:
    return [round(x, 2) for x in os.getloadavg()]


def floor(duration_s: float) -> dict:
    """The bare 1 kHz loop of platform_floor.py at the plant's priority."""
    r = subprocess.run([sys.executable, str(ROOT / 'benchmarks' / 'platform_floor.py'),
                        '--duration', f'{duration_s:.2f}', '--priority',
                        str(DEFAULT_RT_PRIORITY)], capture_output=True, text=True, check=True)
    out = json.loads(r.stdout)
    return {k: out.get(k) for k in ('ticks', 'missed_periods', 'on_time_fraction', 'jitter_us',
                                    'stalls_over_5ms', 'priority_error') if k in out}


def cpu(result: dict) -> dict:
    return {n: round(v['cpu_percent'], 1) for n, v in result['cpu'].items()
            if v['cpu_percent'] is not None}


def realtime_sim_plant(compose: str, cycles: float) -> dict:
    sc = load_scenario('thesis_sim', [('cycles', cycles)])
    row: dict[str, Any] = {'compose': compose, 'duration_s': sc.run_duration_s,
                           'load_average': loadavg()}
    row['floor'] = floor(sc.run_duration_s)
    with tempfile.TemporaryDirectory(prefix='bench_compose_') as tmp:
        res = run_graph(sc, Path(tmp) / 'rt', 'realtime', compose=compose, quiet=True)
        summary, _log, run = analyse(res['mcap'], sc)
        from csea_ros.analysis.realtime import plant_time_figures
        period = sc.build_reference(None).trajectory.period_s()
        every = plant_time_figures(run, [], settle_s=period)
    t = res['plant_timing']
    row.update({
        'processes': res['processes'], 'ticks': t.get('ticks'), 'rate_hz': t.get('rate_hz'),
        'on_time_fraction': t.get('on_time_fraction'), 'missed_periods': t.get('missed_periods'),
        'jitter_us': t.get('jitter_us'), 'latency_us': t.get('latency_us'),
        'commands_per_state': run.message_count('actuator_command')
        / max(1, run.message_count('joint_states')),
        'stable': summary['stable'], 'knee_error_max_deg': summary['knee_error_max_deg']['all'],
        'knee_error_max_deg_every_sample': every['knee_error_max_deg'],
        'cpu_percent': cpu(res)})
    row['load_average'] += loadavg()
    return row


def bridge(compose: str, cycles: float, rate_hz: float) -> dict:
    from csea_ros.model.simulation import simulate, summarise
    sc = load_scenario('bench_sine_bridge', [('cycles', cycles),
                                             ('params.controller.rate_hz', rate_hz)])
    row: dict[str, Any] = {'compose': compose, 'control_rate_hz': rate_hz,
                           'duration_s': sc.run_duration_s, 'load_average': loadavg()}
    row['floor'] = floor(sc.run_duration_s)
    with tempfile.TemporaryDirectory(prefix='bench_compose_') as tmp:
        res = run_graph(sc, Path(tmp) / 'br', 'realtime', compose=compose, quiet=True)
        summary, _log, run = analyse(res['mcap'], sc)
    t = res.get('plant_timing') or {}
    row.update({
        'processes': res['processes'], 'sync_rate_hz': t.get('rate_hz'),
        'missed_periods': t.get('missed_periods'), 'on_time_fraction': t.get('on_time_fraction'),
        'jitter_us': t.get('jitter_us'), 'faults_latched': t.get('faults'),
        'commands_per_joint_state': run.message_count('actuator_command')
        / max(1, run.message_count('joint_states')),
        'stable': summary['stable'], 'cycles_analysed': summary['cycles'],
        'knee_error_max_deg': summary['knee_error_max_deg']['all'],
        'knee_error_max_deg_in_process': summarise(simulate(sc))['knee_error_max_deg']['all'],
        'cpu_percent': cpu(res)})
    row['load_average'] += loadavg()
    return row


def lockstep(compose: str, cycles: float) -> dict:
    """csea-run as a user runs it (with the plot), timed from start to the printed summary."""
    row: dict[str, Any] = {'compose': compose, 'cycles': cycles, 'load_average': loadavg()}
    with tempfile.TemporaryDirectory(prefix='bench_compose_') as tmp:
        out = Path(tmp) / 'ls'
        cmd = [sys.executable, '-m', 'csea_ros.cli.run', '--scenario', 'thesis_sim', '--set',
               f'cycles={cycles:g}', '--out', str(out), '--quiet', '--compose', compose]
        t0 = time.monotonic()
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                text=True, cwd=ROOT)
        summary_at = None
        lines = []
        assert proc.stdout is not None
        for line in proc.stdout:
            lines.append(line)
            if summary_at is None and line.startswith('scenario '):
                summary_at = time.monotonic() - t0
        proc.wait()
        wall = time.monotonic() - t0
        if proc.returncode != 0:
            raise RuntimeError(f'csea-run --compose {compose} failed:\n' + ''.join(lines[-30:]))
        s = json.loads((out / 'summary.json').read_text())
    timing = s['graph']['plant_timing'] or {}
    counts = s['graph']['message_counts']
    row.update({
        'processes': s['graph']['processes'], 'duration_s': s['duration_s'],
        'real_time_factor_loop': timing.get('real_time_factor'),
        'real_time_factor_graph': s['real_time_factor'],
        'wall_s_to_printed_summary': summary_at, 'wall_s_total': wall,
        'joint_states_recorded': counts.get('/joint_states'), 'samples': s['samples'],
        'recorder_waits': timing.get('recorder_waits'),
        'cpu_percent': {n: round(v['cpu_percent'], 1) for n, v in s['graph']['cpu'].items()
                        if v['cpu_percent'] is not None}})
    row['load_average'] += loadavg()
    return row


ROUND_TRIP_CHILD = r'''
import sys
from csea_ros.hardware.plant_shaft import PlantShaft
from csea_ros.hardware.sim_epos import SimEpos
from csea_ros.model.scenario import load_scenario
from csea_ros.model.simulation import prepare_run
shaft = PlantShaft.from_setup(prepare_run(load_scenario('bench_hold')))
drive = SimEpos(sys.argv[1], shaft, interface=sys.argv[2]).start()
print('up', flush=True)
sys.stdin.read()
drive.stop()
'''


def sync_round_trip(cycles: int) -> list[dict]:
    """cycle() times against the simulated drive in this process and in another one."""
    import numpy as np

    from csea_ros.hardware.can_udp import DEFAULT_GROUP, free_port
    from csea_ros.hardware.epos import EposConfig, EposDriver
    from csea_ros.hardware.plant_shaft import PlantShaft
    from csea_ros.hardware.sim_epos import SimEpos
    from csea_ros.model.simulation import prepare_run
    rows = []
    for where, interface in (('same process', 'virtual'), ('other process', 'csea_udp')):
        channel = (f'bench-rt-{os.getpid()}' if interface == 'virtual'
                   else f'{DEFAULT_GROUP}:{free_port()}')
        load0 = loadavg()
        child = local = None
        if interface == 'virtual':
            shaft = PlantShaft.from_setup(prepare_run(load_scenario('bench_hold')))
            local = SimEpos(channel, shaft).start()
        else:
            child = subprocess.Popen([sys.executable, '-c', ROUND_TRIP_CHILD, channel,
                                      interface], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     text=True, env={**os.environ, 'PYTHONPATH': str(ROOT)})
            assert child.stdout is not None and child.stdout.readline().strip() == 'up'
        driver = EposDriver(EposConfig(channel=channel, interface=interface,
                                       heartbeat_consumer_time_s=0.5, feedback_timeout_s=0.1,
                                       max_missed_feedback=50))
        try:
            driver.bring_up()
            times = []
            for _ in range(cycles):
                t0 = time.perf_counter()
                driver.cycle(0.0)
                times.append(time.perf_counter() - t0)
        finally:
            driver.close()
            if local is not None:
                local.stop()
            if child is not None:
                child.communicate(timeout=10)
        us = np.asarray(times) * 1e6
        rows.append({'where': where, 'interface': interface, 'cycles': cycles,
                     'cycle_us': {'p50': float(np.percentile(us, 50)),
                                  'p99': float(np.percentile(us, 99)), 'max': float(us.max())},
                     'load_average': load0 + loadavg()})
    return rows


def _f(x: Any, fmt: str = '.2f') -> str:
    return 'n/a' if x is None or (isinstance(x, float) and not math.isfinite(x)) else \
        format(x, fmt)


def report(out: dict) -> None:
    print(f"machine: {out['machine']['nproc']} cores, Python {out['machine']['python']}, "
          f"mode {out['mode']}")
    for r in out['realtime_sim_plant']:
        fl, lat, j = r['floor'], r['latency_us'] or {}, r['jitter_us'] or {}
        print(f"real time 1 kHz sim_plant, {r['compose']:>4} ({', '.join(r['processes'])}): "
              f"on time {100 * r['on_time_fraction']:.2f} % (floor "
              f"{100 * fl['on_time_fraction']:.2f} %), missed {r['missed_periods']} (floor "
              f"{fl['missed_periods']}), jitter p99 {_f(j.get('p99'), '.0f')} us, latency p50 "
              f"{_f(lat.get('p50'), '.0f')} us p99 {_f(lat.get('p99'), '.0f')} us, knee error "
              f"max {_f(r['knee_error_max_deg_every_sample'])} deg (every sample), load "
              f"{r['load_average'][0]}..{r['load_average'][3]}")
        print(f"    CPU % per process: {r['cpu_percent']}")
    for r in out['bridge']:
        fl = r['floor']
        print(f"bridge {r['control_rate_hz']:g} Hz, {r['compose']:>4} "
              f"({', '.join(r['processes'])}): {_f(r['sync_rate_hz'], '.0f')} SYNC/s, missed "
              f"{r['missed_periods']} (floor {fl['missed_periods']}), max knee error "
              f"{_f(r['knee_error_max_deg'], '.3f')} deg (in process "
              f"{_f(r['knee_error_max_deg_in_process'], '.3f')}), faults "
              f"{r['faults_latched'] or 'none'}, load {r['load_average'][0]}.."
              f"{r['load_average'][3]}")
        print(f"    CPU % per process: {r['cpu_percent']}")
    for r in out.get('sync_round_trip', []):
        c = r['cycle_us']
        print(f"SYNC round trip (EposDriver.cycle), simulated drive in the {r['where']} "
              f"({r['interface']}): p50 {c['p50']:.0f} us p99 {c['p99']:.0f} us max "
              f"{c['max']:.0f} us, load {r['load_average'][0]}..{r['load_average'][3]}")
    for r in out['lockstep']:
        print(f"lockstep thesis_sim {r['cycles']:g} cycles, {r['compose']:>4}: loop RTF "
              f"{_f(r['real_time_factor_loop'])}, csea-run to the printed summary "
              f"{_f(r['wall_s_to_printed_summary'], '.1f')} s (total {r['wall_s_total']:.1f} s), "
              f"joint_states recorded {r['joint_states_recorded']} of {r['samples']}, load "
              f"{r['load_average'][0]}..{r['load_average'][3]}")
        print(f"    CPU % per process: {r['cpu_percent']}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--short', action='store_true', help='short runs (development)')
    ap.add_argument('--out', type=Path, default=ROOT / 'benchmarks' / 'results' / 'compose.json')
    ap.add_argument('--repeat', type=int, default=None,
                    help='runs per arrangement (default: 1 short, 2 full)')
    ap.add_argument('--only', choices=('realtime', 'bridge', 'lockstep', 'round_trip'),
                    action='append',
                    default=None, help='only these sections (may be repeated)')
    args = ap.parse_args(argv)
    short = args.short
    repeat = args.repeat or (1 if short else 2)
    sections = args.only or ['realtime', 'bridge', 'lockstep', 'round_trip']
    out: dict[str, Any] = {
        'mode': 'short' if short else 'full', 'repeat': repeat,
        'machine': {'nproc': os.cpu_count(), 'python': platform.python_version(),
                    'platform': platform.platform()},
        'realtime_sim_plant': [], 'bridge': [], 'lockstep': [], 'sync_round_trip': []}
    for _ in range(repeat):
        for compose in ('none', 'rt'):
            if 'realtime' in sections:
                out['realtime_sim_plant'].append(realtime_sim_plant(compose, 2 if short else 6))
                print(json.dumps(out['realtime_sim_plant'][-1]), flush=True)
            if 'bridge' in sections:
                out['bridge'].append(bridge(compose, 2 if short else 6, 1000.0))
                print(json.dumps(out['bridge'][-1]), flush=True)
        if 'lockstep' in sections:
            for compose in ('none', 'rt', 'all'):
                out['lockstep'].append(lockstep(compose, 3 if short else 20))
                print(json.dumps(out['lockstep'][-1]), flush=True)
        if 'round_trip' in sections:
            out['sync_round_trip'] += sync_round_trip(1000 if short else 5000)
            print(json.dumps(out['sync_round_trip'][-2:]), flush=True)
    report(out)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=2) + '\n', encoding='utf-8')
    print(f'written: {args.out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
