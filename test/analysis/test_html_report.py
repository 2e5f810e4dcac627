"""csea-analyze report / compare --report: the page has every summary key, every figure, the node
logs' warnings, scenario and parameters, and renders in a real headless browser (Chromium)."""
from __future__ import annotations

import json
import re
import shutil
import subprocess
from pathlib import Path

import pytest

from csea_ros.analysis import html_report
from csea_ros.cli import analyze as cli

FIGURES = 6  # figure_6_5, cycles, torque_angle, fsm, gait_cycle, torque_angle_cycles
# Offline and without a profile of the user's (see the Makefile: make test installs chromium).
CHROMIUM_FLAGS = ('--headless', '--no-sandbox', '--disable-gpu', '--disable-quic',
                  '--no-first-run', '--disable-background-networking',
                  '--disable-component-update', '--disable-sync')
WARN_LINE = '[WARN] [1765000000.100000000] [sim_plant]: knee 3.2 deg off at t=1.5 s'
INFO_LINE = '[INFO] [1765000000.000000000] [sim_plant]: ready: lockstep'


def _run_dir(tmp_path: Path, src: Path, name: str) -> Path:
    """A run directory as csea-run leaves it: run.mcap and a node log."""
    d = tmp_path / name
    d.mkdir()
    shutil.copyfile(src, d / 'run.mcap')
    (d / 'sim_plant.log').write_text(f'{INFO_LINE}\n{WARN_LINE}\n', encoding='utf-8')
    return d


def _chromium(args: list[str], tmp_path: Path) -> subprocess.CompletedProcess:
    exe = shutil.which('chromium') or shutil.which('chromium-browser')
    assert exe, 'chromium is not installed: `make test` installs it (apt-get install chromium)'
    profile = tmp_path / 'chromium-profile'
    return subprocess.run([exe, *CHROMIUM_FLAGS, f'--user-data-dir={profile}', *args],
                          capture_output=True, text=True, timeout=120)


@pytest.fixture(scope='module')
def report_page(gait_fsm_mcap: Path, tmp_path_factory: pytest.TempPathFactory
                ) -> tuple[Path, Path]:
    tmp = tmp_path_factory.mktemp('report')
    run_dir = _run_dir(tmp, gait_fsm_mcap, 'gait-a')
    out = tmp / 'out'
    js = tmp / 's.json'
    assert cli.main(['summary', str(run_dir / 'run.mcap'), '--json', str(js)]) == 0
    assert cli.main(['report', str(run_dir / 'run.mcap'), '--out', str(out)]) == 0
    return out / 'report.html', js


def test_report_has_every_key_figure_and_warning(report_page) -> None:
    page, js = report_page
    text = page.read_text(encoding='utf-8')
    summary = json.loads(js.read_text())
    keys = [k for k, _ in html_report.flatten(summary)]
    assert 'knee_error_max_deg.swing' in keys and 'energy_per_cycle_j.electrical' in keys
    for k in keys:
        assert f'<code>{k}</code>' in text, k
    assert text.count('<img class="figure"') == FIGURES
    assert text.count('src="data:image/png;base64,') == FIGURES  # self-contained
    assert 'http://' not in text and 'https://' not in text
    assert WARN_LINE in text and INFO_LINE not in text
    assert 'bench_gait_fsm' in text and 'stiffness_nm_per_rad' in text  # scenario, params
    assert 'No controller fault recorded' in text


def test_report_renders_in_a_headless_browser(report_page, tmp_path) -> None:
    page, _ = report_page
    url = page.resolve().as_uri()
    dom = _chromium(['--virtual-time-budget=10000', '--dump-dom', url], tmp_path)
    assert dom.returncode == 0, dom.stderr[-2000:]
    body = re.search(r'<body[^>]*>', dom.stdout)
    assert body, dom.stdout[:500]
    attrs = dict(re.findall(r'([\w-]+)="([^"]*)"', body.group(0)))
    # the page's load handler counted the images the browser decoded
    assert attrs.get('data-figures') == str(FIGURES)
    assert attrs.get('data-figures-rendered') == str(FIGURES)
    shot = tmp_path / 'shot.png'
    got = _chromium(['--window-size=1300,2000', f'--screenshot={shot}', url], tmp_path)
    assert got.returncode == 0, got.stderr[-2000:]
    assert shot.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n' and shot.stat().st_size > 20_000


def test_compare_report_shows_the_runs_side_by_side(sine_mcap, gait_fsm_mcap, tmp_path) -> None:
    a = _run_dir(tmp_path, sine_mcap, 'sine-a')
    b = _run_dir(tmp_path, gait_fsm_mcap, 'gait-b')
    out = tmp_path / 'cmp'
    assert cli.main(['compare', str(a / 'run.mcap'), str(b / 'run.mcap'), '--report',
                     str(out)]) == 0
    text = (out / 'report.html').read_text(encoding='utf-8')
    assert text.count('<img class="figure"') == 2 * FIGURES
    assert 'repeat(2, minmax(0, 1fr))' in text
    assert '<h2>sine-a (bench_sine)</h2>' in text and '<h2>gait-b (bench_gait_fsm)</h2>' in text
    assert text.index('sine-a (bench_sine)') < text.index('gait-b (bench_gait_fsm)')


def test_log_problems_keep_warnings_and_errors_only(tmp_path) -> None:
    (tmp_path / 'reference.log').write_text(
        f'{INFO_LINE}\n[ERROR] [1.0] [reference]: bad\nTraceback (most recent call last):\n'
        '[DEBUG] [1.0] [reference]: x\n', encoding='utf-8')
    (tmp_path / 'other.log').write_text('[WARN] not a node of the graph\n', encoding='utf-8')
    assert html_report.log_problems(tmp_path) == {
        'reference': ['[ERROR] [1.0] [reference]: bad', 'Traceback (most recent call last):']}


def test_report_of_a_real_csea_run(tmp_path) -> None:
    """A lockstep csea-run's directory: its node logs and its summary.json's graph figures."""
    import os
    import sys
    root = Path(__file__).resolve().parents[2]
    run = tmp_path / 'run'
    got = subprocess.run([sys.executable, '-m', 'csea_ros.cli.run', '--scenario', 'bench_sine',
                          '--set', 'cycles=3', '--set', 'reference.frequency_hz=1.0',
                          '--no-plot', '--quiet', '--out', str(run)], cwd=root,
                         env=dict(os.environ, PYTHONPATH=str(root)), capture_output=True,
                         text=True, timeout=300)
    assert got.returncode == 0, got.stderr[-3000:]
    assert cli.main(['report', str(run / 'run.mcap'), '--out', str(tmp_path / 'rep')]) == 0
    text = (tmp_path / 'rep' / 'report.html').read_text(encoding='utf-8')
    assert text.count('<img class="figure"') == FIGURES
    for node in ('sim_plant', 'reference', 'impedance_controller', 'gait_phase', 'recorder'):
        assert f'<b>{node}.log</b>' in text, node
    assert '<code>graph.mode</code></td><td>lockstep</td>' in text
    assert '<h1>run: bench_sine (stable)</h1>' in text
