"""The package type-checks: mypy with the repository's mypy.ini (every layer, bodies of
unannotated functions included), so `make test` and CI fail on a type error as `make lint` does."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_mypy_finds_no_type_error():
    r = subprocess.run([sys.executable, '-m', 'mypy', '--config-file', str(ROOT / 'mypy.ini'),
                        '--cache-dir', str(ROOT / '.mypy_cache')],
                       cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    assert 'Success' in r.stdout


def test_mypy_is_not_blind(tmp_path: Path):
    """The same configuration reports a type error in a module it is given (the check works)."""
    bad = tmp_path / 'bad.py'
    bad.write_text('def half(x: float) -> float:\n    return x / 2\n\n\nhalf("one")\n',
                   encoding='utf-8')
    r = subprocess.run([sys.executable, '-m', 'mypy', '--config-file', str(ROOT / 'mypy.ini'),
                        '--cache-dir', str(tmp_path / 'cache'), str(bad)],
                       cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert r.returncode == 1, r.stdout + r.stderr
    assert 'arg-type' in r.stdout
