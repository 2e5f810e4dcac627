"""Benchmark of the ROS graph: every node and the recorder as separate processes.

    .venv/bin/python benchmarks/bench_graph.py [--rt-cycles 4] [--lockstep-cycles 8]

* real time at 1 kHz (``sim_plant`` loop thread on the monotonic clock): achieved rate, period
  jitter (|tick interval - T|) p50/p99/max, missed periods (intervals > 1.5 T), sensor-to-command
  latency (command arrival at the plant minus the stamp of the joint state it answers) p50/p99;
* lockstep: real-time factor of the stepping loop with recording on (plant's loop wall time;
  and of the whole run including start-up), 8 cycles (10.4 s, more samples than a queue holds:
  the sustained rate with the plant kept within 1 s of the recorder);
* CPU per node (user + system from /proc/<pid>/stat over the node's life);
* the machine's floor in the same run (``platform_floor.py``): a bare 1 kHz loop doing nothing,
  SCHED_FIFO like the plant, for as long as the real-time run: the periods this machine (a
  Firecracker VM) misses by itself.
Prints the figures and writes benchmarks/results/graph.json (with the machine's load average
at start and end: the figures depend on what else runs).  DDS stays on loopback.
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
sys.path.insert(0, str(ROOT))
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
os.environ.setdefault('ROS_DOMAIN_ID', str(10 + os.getpid() % 90))

from csea_ros.cli.run import DEFAULT_RT_PRIORITY, analyse, run_graph  # noqa: E402
from csea_ros.model.scenario import load_scenario  # noqa: E402


def _machine() -> dict:
    try:
        lscpu = subprocess.run(['lscpu'], capture_output=True, text=True).stdout
        model = next((line.split(':', 1)[1].strip() for line in lscpu.splitlines()
                      if line.startswith('Model name')), '')
    except OSError:
        model = ''
    return {'nproc': os.cpu_count(), 'cpu': model, 'python': platform.python_version(),
            'load_average_at_start': os.getloadavg()}


def _cpu(result: dict) -> dict:
    return {n: round(v['cpu_percent'], 1) for n, v in result['cpu'].items()
            if v['cpu_percent'] is not None}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument('--rt-cycles', type=float, default=4.0)
    ap.add_argument('--lockstep-cycles', type=float, default=8.0)
    ap.add_argument('--out', type=Path, default=ROOT / 'benchmarks' / 'results' / 'graph.json')
    args = ap.parse_args(argv)
    out: dict = {'machine': _machine(), 'scenario': 'thesis_sim'}
    floor = subprocess.run([sys.executable, str(ROOT / 'benchmarks' / 'platform_floor.py'),
                            '--duration', '5', '--priority', str(DEFAULT_RT_PRIORITY)],
                           capture_output=True, text=True, check=True)
    out['floor_bare_loop'] = json.loads(floor.stdout)
    with tempfile.TemporaryDirectory(prefix='bench_graph_') as tmp:
        sc = load_scenario('thesis_sim', [('cycles', args.rt_cycles)])
        t0 = time.monotonic()
        rt = run_graph(sc, Path(tmp) / 'rt', 'realtime', compose='none')
        summary, _log, run = analyse(rt['mcap'], sc)
        timing = rt['plant_timing']
        out['realtime'] = {
            'duration_s': sc.run_duration_s, 'control_rate_hz': sc.params.controller.rate_hz,
            'achieved_rate_hz': timing.get('rate_hz'),
            'period_jitter_us': timing.get('jitter_us'),
            'missed_periods': timing.get('missed_periods'),
            'on_time_fraction': timing.get('on_time_fraction'),
            'realtime_priority': DEFAULT_RT_PRIORITY,
            'missed_periods_total': timing.get('missed_total'),
            'ticks': timing.get('ticks'),
            'sensor_to_command_latency_us': timing.get('latency_us'),
            'commands_per_state': (run.message_count('actuator_command')
                                   / max(1, run.message_count('joint_states'))),
            'cpu_percent': _cpu(rt), 'wall_s': time.monotonic() - t0,
            'stable': summary['stable'],
            'knee_error_max_deg': summary['knee_error_max_deg']['all'],
        }
        sc = load_scenario('thesis_sim', [('cycles', args.lockstep_cycles)])
        ls = run_graph(sc, Path(tmp) / 'ls', 'lockstep', compose='none')  # as documented
        lt = ls['plant_timing']
        out['lockstep'] = {
            'duration_s': sc.run_duration_s, 'steps': lt.get('steps'),
            'loop_wall_s': lt.get('loop_wall_s'),
            'real_time_factor_loop': lt.get('real_time_factor'),
            'real_time_factor_with_startup': ls['real_time_factor'],
            'recording': True, 'cpu_percent': _cpu(ls),
            # times the plant waited for the recorder (max_recorder_lag_s): a lossless recording
            'recorder_waits': lt.get('recorder_waits'),
        }
    out['machine']['load_average_at_end'] = os.getloadavg()
    r, l_ = out['realtime'], out['lockstep']
    j, lat = r['period_jitter_us'] or {}, r['sensor_to_command_latency_us'] or {}
    print(f"machine: {out['machine']['nproc']} cores, {out['machine']['cpu']}, load "
          f"{out['machine']['load_average_at_start'][0]:.2f}")
    print(f"real time 1 kHz, {r['duration_s']:.1f} s: rate {r['achieved_rate_hz']:.1f} Hz, "
          f"jitter p50 {j.get('p50', float('nan')):.0f} us p99 {j.get('p99', float('nan')):.0f} "
          f"us max {j.get('max', float('nan')):.0f} us, missed periods {r['missed_periods']} "
          f"(on time {100 * r['on_time_fraction']:.2f} %), "
          f"latency p50 {lat.get('p50', float('nan')):.0f} us p99 "
          f"{lat.get('p99', float('nan')):.0f} us, commands/state "
          f"{r['commands_per_state']:.3f}, stable {r['stable']}")
    print(f"  CPU % per node: {r['cpu_percent']}")
    fl = out['floor_bare_loop']
    print(f"  floor, bare 1 kHz loop (SCHED_FIFO {fl['priority']}, no ROS): missed periods "
          f"{fl['missed_periods']} of {fl['ticks']} (on time {100 * fl['on_time_fraction']:.2f} "
          f"%), jitter p99 {fl['jitter_us']['p99']:.0f} us max {fl['jitter_us']['max'] / 1e3:.1f} "
          f"ms, stalls > 5 ms: {fl['stalls_over_5ms']}")
    print(f"lockstep {l_['duration_s']:.1f} s sim, {l_['steps']} steps: loop RTF "
          f"{l_['real_time_factor_loop']:.3f} (with start-up "
          f"{l_['real_time_factor_with_startup']:.3f}), waits for the recorder "
          f"{l_['recorder_waits']}, CPU % {l_['cpu_percent']}")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=2) + '\n', encoding='utf-8')
    print(f'written: {args.out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
