"""Progress of a csea-run while it runs: a live status line on a terminal (tqdm), plain periodic
lines otherwise (CI logs), warnings and faults of the nodes as they happen.

The figures come from the node logs the runner writes anyway: the controller's status line
(``impedance_controller_node.format_status``: sim time, FSM state, the worst knee and actuator
error so far, fault code, once per wall-clock second) and every node's WARN/ERROR lines (a safe
state names its fault there).  Logs are followed incrementally, never re-read.
"""
from __future__ import annotations

import math
import re
import shutil
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import IO

from ..analysis.progress import StepProgress

STATUS = re.compile(r'status: t=(?P<t>[-\d.]+) fsm=(?P<fsm>\d+) '
                    r'knee_error_max_deg=(?P<knee>[-\d.naif]+) '
                    r'actuator_error_max_deg=(?P<act>[-\d.naif]+) fault=(?P<fault>\d+)')
PROBLEM = re.compile(r'\[(WARN|ERROR|FATAL)\]')
FSM_NAMES = {0: '-', 1: '1 stance', 2: '2 swing flex.', 3: '3 swing ext.'}
UNIX_NS_LIKE_S = 1e6  # a status time above this is wall-clock (real time), not sim time


class LogFollower:
    """New complete lines of a growing log file since the last call."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._offset = 0
        self._partial = b''

    def lines(self) -> list[str]:
        try:
            with self.path.open('rb') as fh:
                fh.seek(self._offset)
                data = fh.read()
        except OSError:
            return []
        self._offset += len(data)
        data = self._partial + data
        *done, self._partial = data.split(b'\n')
        return [d.decode('utf-8', errors='replace') for d in done]


@dataclass
class Status:
    sim_s: float = 0.0
    fsm: int = 0
    knee_error_max_deg: float = 0.0
    actuator_error_max_deg: float = 0.0
    fault: int = 0
    problems: int = 0


class RunProgress:
    """Shows a run's progress on ``stream``: ``update`` with the runner's new log lines."""

    def __init__(self, total_s: float, *, stream: IO[str] | None = None, quiet: bool = False,
                 plain_period_s: float = 10.0, limit_deg: float = math.inf,
                 terminal: bool | None = None) -> None:
        self.total_s = total_s
        self.stream = stream if stream is not None else sys.stderr
        self.quiet = quiet
        self.plain_period_s = plain_period_s
        self.limit_deg = limit_deg
        self.status = Status()
        self._t0 = time.monotonic()
        self._first_t: float | None = None
        self._loop_t0: float | None = None  # monotonic time of the loop's start
        self._next_plain = self._t0 + plain_period_s
        self._bar = None
        is_tty = terminal if terminal is not None else bool(
            getattr(self.stream, 'isatty', lambda: False)())
        if not quiet and is_tty:
            from tqdm import tqdm
            # a terminal that reports no width (a pty behind `script`, some CI runners) gets 120
            sized = shutil.get_terminal_size((0, 0)).columns >= 40
            self._bar = tqdm(total=round(total_s, 3), file=self.stream, dynamic_ncols=sized,
                             ncols=None if sized else 120, nrows=None if sized else 24,
                             leave=True, unit='s sim',
                             bar_format='{percentage:3.0f}%|{bar:20}| {desc}')

    # -- input ----------------------------------------------------------------------------------
    def feed(self, node: str, lines: list[str]) -> None:
        for line in lines:
            m = STATUS.search(line)
            if m:
                t = float(m['t'])
                if t > UNIX_NS_LIKE_S:  # real time: stamps are wall-clock
                    self._first_t = t if self._first_t is None else self._first_t
                    t -= self._first_t
                if self._loop_t0 is None:  # the loop's first period
                    self._loop_t0 = time.monotonic() - max(t, 0.0)
                s = self.status
                s.sim_s, s.fsm = t, int(m['fsm'])
                s.knee_error_max_deg = float(m['knee'])
                s.actuator_error_max_deg = float(m['act'])
                s.fault = int(m['fault'])
            elif PROBLEM.search(line):
                self.status.problems += 1
                self._say(f'{node}: {line.strip()}')
        self._show()

    # -- output ---------------------------------------------------------------------------------
    def line(self) -> str:
        """The status as one line of text."""
        s = self.status
        now = time.monotonic()
        wall = now - self._t0
        loop = now - self._loop_t0 if self._loop_t0 is not None else 0.0
        rtf = s.sim_s / loop if loop > 0 else 0.0  # the loop's, without the start-up
        over = ' (over the stability limit)' if max(s.knee_error_max_deg,
                                                     s.actuator_error_max_deg) >= \
            self.limit_deg else ''
        return (f'{s.sim_s:.1f} / {self.total_s:.1f} s simulated, wall {wall:.1f} s, '
                f'real-time factor {rtf:.2f}, FSM {FSM_NAMES.get(s.fsm, s.fsm)}, '
                f'worst knee error {s.knee_error_max_deg:.2f} deg, actuator '
                f'{s.actuator_error_max_deg:.2f} deg{over}'
                + (f', fault {s.fault}' if s.fault else '')
                + (f', {s.problems} warnings' if s.problems else ''))

    def _say(self, text: str) -> None:
        if self.quiet:
            return
        if self._bar is not None:
            self._bar.write(text, file=self.stream)
        else:
            print(text, file=self.stream, flush=True)

    def _show(self) -> None:
        if self.quiet:
            return
        if self._bar is not None:
            total = self._bar.total
            sim_s = round(self.status.sim_s, 3)
            self._bar.n = sim_s if total is None else min(sim_s, total)
            self._bar.set_description_str(self.line(), refresh=False)
            self._bar.refresh()
        elif time.monotonic() >= self._next_plain:
            self._next_plain = time.monotonic() + self.plain_period_s
            print(f'csea-run: {self.line()}', file=self.stream, flush=True)

    def finished(self) -> None:
        """The plant has run the whole length."""
        self.status.sim_s = self.total_s
        self._show()

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None
        elif not self.quiet:
            print(f'csea-run: {self.line()}', file=self.stream, flush=True)


__all__ = ['LogFollower', 'RunProgress', 'Status', 'StepProgress']
