"""Run every benchmarks/bench_*.py in turn (each prints its figures and writes its JSON)."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path


def main() -> int:
    here = Path(__file__).resolve().parent
    env = dict(os.environ)
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    env.setdefault('ROS_DOMAIN_ID', '77')
    failed = []
    for bench in sorted(here.glob('bench_*.py')):
        print(f'== {bench.name}', flush=True)
        if subprocess.call([sys.executable, str(bench)], env=env) != 0:
            failed.append(bench.name)
    if failed:
        print('failed: ' + ', '.join(failed))
    return 1 if failed else 0


if __name__ == '__main__':
    sys.exit(main())
