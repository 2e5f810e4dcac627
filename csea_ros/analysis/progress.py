"""Progress over a known number of steps (the runs of a sweep, the parts of a large recording):
a tqdm bar on a terminal, a plain line per step otherwise (CI logs).  No ROS."""
from __future__ import annotations

import shutil
import sys
import time
from typing import IO


class StepProgress:
    """Progress over a known number of steps (the runs of a sweep): a tqdm bar on a terminal,
    a plain line per step otherwise."""

    def __init__(self, total: int, prog: str, what: str, *, stream: IO[str] | None = None,
                 quiet: bool = False, terminal: bool | None = None) -> None:
        self.total, self.prog, self.what = total, prog, what
        self.stream = stream if stream is not None else sys.stderr
        self.quiet = quiet
        self.count = 0
        self._t0 = time.monotonic()
        self._bar = None
        is_tty = terminal if terminal is not None else bool(
            getattr(self.stream, 'isatty', lambda: False)())
        if not quiet and is_tty:
            from tqdm import tqdm
            sized = shutil.get_terminal_size((0, 0)).columns >= 40
            self._bar = tqdm(total=total, file=self.stream, desc=what, dynamic_ncols=sized,
                             ncols=None if sized else 120, nrows=None if sized else 24)

    def done(self, label: str) -> None:
        """One step finished; ``label`` says which (and how it went)."""
        self.count += 1
        if self.quiet:
            return
        if self._bar is not None:
            self._bar.set_postfix_str(label, refresh=False)
            self._bar.update(1)
        else:
            print(f'{self.prog}: {self.what} {self.count}/{self.total} done ({label}), wall '
                  f'{time.monotonic() - self._t0:.1f} s', file=self.stream, flush=True)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None


__all__ = ['StepProgress']
