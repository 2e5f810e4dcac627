"""Benchmark: the whole design study of chapter 4 (csea-design) on the shipped gait data.

Measured in this process: every table (4.1, 4.3 with the LP per k_s, the brute forces of 4.4 and
4.8 over 1000 x 200 (k_s, i_G), 4.9), the natural dynamics, the maps of Figures 4.10/4.11
(13 masses x 21 cycle times) and the catalogue, then the report (Markdown, PNGs, design.json).
Target: < 60 s for the full chapter.  JSON to ``benchmarks/results/design.json``.

    python benchmarks/bench_design.py [--repeat 3]
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
RESULT = ROOT / 'benchmarks' / 'results' / 'design.json'
TARGET_S = 60.0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument('--repeat', type=int, default=3)
    args = ap.parse_args()
    os.environ.setdefault('MPLBACKEND', 'Agg')
    from csea_ros.design.catalogue import load_catalogue
    from csea_ros.design.gait_input import shipped_gait
    from csea_ros.design.report import write_report
    from csea_ros.design.study import StudyConfig, run_study

    walls, studies, last = [], [], None
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        res = run_study(shipped_gait(), StudyConfig(), load_catalogue())
        with tempfile.TemporaryDirectory() as d:
            write_report(res, Path(d))
        walls.append(time.perf_counter() - t0)
        studies.append(res['timings_s'])
        last = res
    assert last is not None
    best = min(walls)
    out = {
        'benchmark': 'design', 'date': time.strftime('%Y-%m-%d %H:%M'),
        'machine': {'cpus': os.cpu_count(), 'python': platform.python_version(),
                    'load_1min': os.getloadavg()[0]},
        'wall_s': walls, 'wall_min_s': best, 'target_s': TARGET_S, 'met': best < TARGET_S,
        'parts_s_of_fastest': studies[walls.index(best)],
        'optima': {'table_4_4_E_gc': last['table_4_4']['E_gc'],
                   'table_4_8_E_gc': last['table_4_8']['E_gc'],
                   'table_4_9_locked': last['table_4_9']['locked']},
    }
    print(f'design study + report: {", ".join(f"{w:.1f}" for w in walls)} s '
          f'(min {best:.1f} s, target < {TARGET_S:.0f} s: {"met" if out["met"] else "NOT met"})')
    for k, v in out['parts_s_of_fastest'].items():
        print(f'  {k:12s} {v:6.2f} s')
    RESULT.parent.mkdir(parents=True, exist_ok=True)
    RESULT.write_text(json.dumps(out, indent=2) + '\n', encoding='utf-8')
    print(f'  results: {RESULT}')
    return 0 if out['met'] else 1


if __name__ == '__main__':
    sys.exit(main())
