"""In-process real-time factor of thesis_sim (simulated seconds per wall second).

Compares, in the same run, the default integration (4 RK4 sub-steps per 1 ms control period,
0.25 ms) with the thesis's own maximum step of 1e-4 s (10 sub-steps) and reports how far the two
trajectories differ, so the speed figure comes with its accuracy.

    python benchmarks/bench_sim.py [--repeats 3] [--json benchmarks/results/sim.json]
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from csea_ros.model.scenario import load_scenario  # noqa: E402
from csea_ros.model.simulation import simulate, summarise  # noqa: E402


def _machine() -> dict:
    cpu = ''
    try:
        for line in Path('/proc/cpuinfo').read_text().splitlines():
            if line.startswith('model name'):
                cpu = line.split(':', 1)[1].strip()
                break
    except OSError:
        pass
    return {'cpu': cpu, 'cores': os.cpu_count(), 'python': platform.python_version(),
            'numpy': np.__version__}


def measure(substeps: int, repeats: int) -> tuple[dict, np.ndarray]:
    sc = load_scenario('thesis_sim', sets=[('simulation.substeps', substeps)])
    factors, log = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        log = simulate(sc)
        wall = time.perf_counter() - t0
        factors.append(sc.run_duration_s / wall)
    s = summarise(log)
    return ({'substeps': substeps, 'step_s': sc.params.controller.period_s / substeps,
             'real_time_factor_median': statistics.median(factors),
             'real_time_factor_min': min(factors), 'real_time_factor_max': max(factors),
             'simulated_s': sc.run_duration_s,
             'actuator_error_max_deg': s['actuator_error_max_deg']['all']},
            log['actuator_angle'])


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument('--repeats', type=int, default=3)
    ap.add_argument('--json', type=Path, default=Path(__file__).parent / 'results' / 'sim.json')
    args = ap.parse_args()
    default, a = measure(4, args.repeats)
    fine, b = measure(10, args.repeats)
    result = {'benchmark': 'thesis_sim in-process real-time factor', 'machine': _machine(),
              'default': default, 'thesis_step_1e-4': fine,
              'trajectory_difference_max_deg': float(np.rad2deg(np.max(np.abs(a - b)))),
              'target_real_time_factor': 20.0}
    for name in ('default', 'thesis_step_1e-4'):
        r = result[name]
        print(f"{name:>17}: step {r['step_s'] * 1e3:.2f} ms  real-time factor "
              f"{r['real_time_factor_median']:.1f} (min {r['real_time_factor_min']:.1f}, "
              f"max {r['real_time_factor_max']:.1f}) over {r['simulated_s']:.0f} s simulated")
    print(f"  max actuator-angle difference between the two: "
          f"{result['trajectory_difference_max_deg']:.2e} deg")
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(result, indent=2) + '\n')
    print(f'  written: {args.json}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
