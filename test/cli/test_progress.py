"""csea-run's progress: the controller's status lines and the nodes' warnings become a live line
on a terminal and plain lines otherwise; --quiet shows nothing; a real lockstep run shows it."""
from __future__ import annotations

import io
import os
import re
import subprocess
import sys
from pathlib import Path

from csea_ros.cli.progress import LogFollower, RunProgress
from csea_ros.nodes.impedance_controller_node import format_status

ROOT = Path(__file__).resolve().parents[2]
WARN = '[WARN] [1765000000.5] [impedance_controller]: safe state: joint state too old'


def _status(t_s: float, fsm: int, knee_deg: float, fault: int = 0) -> str:
    line = format_status(int(t_s * 1e9), fsm, knee_deg / 57.29577951308232, 0.01, fault)
    return f'[INFO] [1765000000.0] [impedance_controller]: {line}'


def test_plain_lines_carry_the_status_and_warnings_come_at_once() -> None:
    out = io.StringIO()
    p = RunProgress(26.0, stream=out, plain_period_s=0.0, limit_deg=20.0)
    p.feed('impedance_controller', [_status(13.0, 2, 0.73)])
    p.feed('sim_plant', [WARN])
    p.feed('impedance_controller', [_status(14.0, 1, 25.0, fault=1)])
    p.close()
    lines = out.getvalue().splitlines()
    assert lines[0].startswith('csea-run: 13.0 / 26.0 s simulated, wall ')
    assert 'FSM 2 swing flex., worst knee error 0.73 deg' in lines[0]
    assert re.search(r'real-time factor \d+\.\d\d', lines[0])
    assert lines[1] == f'sim_plant: {WARN}'
    assert 'FSM 1 stance, worst knee error 25.00 deg' in lines[-1]
    assert '(over the stability limit)' in lines[-1] and 'fault 1' in lines[-1]
    assert '1 warnings' in lines[-1]


def test_plain_lines_are_periodic() -> None:
    out = io.StringIO()
    p = RunProgress(26.0, stream=out, plain_period_s=3600.0)
    for k in range(20):
        p.feed('impedance_controller', [_status(0.5 * k, 2, 0.1)])
    assert out.getvalue() == ''  # nothing before the period is up
    p.close()
    assert out.getvalue().count('\n') == 1 and '9.5 / 26.0 s simulated' in out.getvalue()


def test_terminal_shows_a_live_bar() -> None:
    out = io.StringIO()
    p = RunProgress(20.0, stream=out, terminal=True)
    p.feed('impedance_controller', [_status(10.0, 3, 0.5)])
    text = out.getvalue()
    assert ' 50%|' in text and 'FSM 3 swing ext.' in text
    p.feed('sim_plant', [WARN])
    p.close()
    assert WARN in out.getvalue()
    assert '\r' in out.getvalue()  # a line redrawn in place, not a line per update


def test_quiet_shows_nothing() -> None:
    out = io.StringIO()
    p = RunProgress(20.0, stream=out, quiet=True, plain_period_s=0.0, terminal=True)
    p.feed('impedance_controller', [_status(10.0, 3, 0.5), WARN])
    p.finished()
    p.close()
    assert out.getvalue() == ''


def test_log_follower_returns_each_complete_line_once(tmp_path) -> None:
    log = tmp_path / 'n.log'
    f = LogFollower(log)
    assert f.lines() == []  # no file yet
    log.write_bytes(b'one\ntw')
    assert f.lines() == ['one']
    with log.open('ab') as fh:
        fh.write(b'o\nthree\n')
    assert f.lines() == ['two', 'three']
    assert f.lines() == []


def _csea_run(tmp_path: Path, *extra: str) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.run([sys.executable, '-m', 'csea_ros.cli.run', '--scenario', 'bench_sine',
                           '--set', 'cycles=3', '--set', 'reference.frequency_hz=1.0',
                           '--no-plot', '--out', str(tmp_path / 'run'), *extra],
                          cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)


def test_a_lockstep_run_shows_its_progress_and_quiet_turns_it_off(tmp_path) -> None:
    got = _csea_run(tmp_path)
    assert got.returncode == 0, got.stderr[-3000:]
    lines = [ln for ln in got.stderr.splitlines() if ln.startswith('csea-run: ')]
    # not a terminal: plain lines; the last one once the plant has run the whole length
    assert lines and lines[-1].startswith('csea-run: 3.0 / 3.0 s simulated'), got.stderr
    knee = float(re.search(r'worst knee error ([\d.]+) deg', lines[-1]).group(1))
    assert 0 < knee < 20
    assert '\r' not in got.stderr
    assert 'status: t=' in (tmp_path / 'run' / 'impedance_controller.log').read_text()
    quiet = _csea_run(tmp_path / 'q', '--quiet')
    assert quiet.returncode == 0, quiet.stderr[-3000:]
    assert 'simulated' not in quiet.stderr
    assert 'stable: yes' in quiet.stdout
