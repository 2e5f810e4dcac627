"""Streaming analysis of long recordings: the file is read in windows of log time, the evaluation
columns are rebuilt per window and only they are kept, so memory is bounded by the window, not
by the recording (a 10-minute 1 kHz run has about 0.7 GB of payloads).

Windows follow the chunks of the file: window w owns the rows whose stamp lies in
[start_w, start_w + window_s) and is built from every chunk that overlaps
[start_w - overlap_s, start_w + window_s + overlap_s), so a row whose messages straddle a chunk
boundary is complete in its own window and the reference of the step before is there too.  The
mapping topics -> columns is :func:`csea_ros.analysis.columns.run_columns`, applied to each
window, with a worker process when ``workers`` > 0 (reading and column building then overlap on
two cores).

Only lockstep recordings (stamps on the simulated clock, ``recorder.log_time`` = ros_time) are
windowed; a real-time recording is analysed whole (its rows are timed relative to the start).
"""
from __future__ import annotations

import io
import os
import warnings
from collections import deque
from collections.abc import Callable, Iterable
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.typesys.msg import get_types_from_msg

from . import bag
from .bag import Run, RunTruncatedWarning
from .columns import run_columns

__all__ = ['NotLockstepError', 'parallel_columns', 'stream_columns', 'stream_windows']


class _WindowScanner(bag._Scanner):
    """The reader's scanner, handing over each chunk's messages instead of keeping them."""

    def __init__(self, wanted: set[str] | None, on_chunk: Callable[[dict], None]) -> None:
        super().__init__(wanted)
        self.on_chunk = on_chunk
        self.counts: dict[int, int] = {}

    def chunk(self, data: bytes, where: str) -> None:
        super().chunk(data, where)
        if self.builders:
            taken, self.builders = self.builders, {}
            for cid, b in taken.items():
                self.counts[cid] = self.counts.get(cid, 0) + sum(x.size for x in b.log)
            self.on_chunk(taken)


def _run_from(scanner: bag._Scanner, builders: dict[int, bag._TopicBuilder], path: Path,
              wanted: set[str] | None) -> Run:
    """A :class:`Run` of one window's messages (problems were reported by the scan already)."""
    return bag.build_run(scanner, builders, path, wanted, report_problems=False,
                         parse_types=_types)


_TYPE_CACHE: dict[tuple[str, str], dict[str, Any]] = {}


def _types(text: str, name: str) -> dict[str, Any]:
    key = (name, text)
    if key not in _TYPE_CACHE:
        _TYPE_CACHE[key] = get_types_from_msg(text, name)
    return _TYPE_CACHE[key]


def _merge(parts: Iterable[dict[int, bag._TopicBuilder]]) -> dict[int, bag._TopicBuilder]:
    out: dict[int, bag._TopicBuilder] = {}
    for part in parts:
        for cid, b in part.items():
            m = out.get(cid)
            if m is None:
                m = out[cid] = bag._TopicBuilder()
            for piece, off in zip(b.pieces, b.offsets, strict=True):
                m.pieces.append(piece)
                m.offsets.append(off - off[0] + m.size if off.size else off)
                m.size += int(piece.size)
            m.lengths += b.lengths
            m.log += b.log
            m.pub += b.pub
            m.seq += b.seq
    return out


def stream_windows(path: str | os.PathLike[str], handle: Callable[[Run, int, int], None], *,
                   topics: Iterable[str] | None = None, window_s: float = 30.0,
                   overlap_s: float = 1.0) -> Run:
    """Call ``handle(run, own_start_ns, own_end_ns)`` for each window of the file; returns an
    empty :class:`Run` with the file's metadata, state (complete/truncated/problems) and, in
    ``message_counts_total``, the messages per topic."""
    p = Path(path)
    wanted = None if topics is None else {str(t) for t in topics}
    window_ns, overlap_ns = int(window_s * 1e9), int(overlap_s * 1e9)
    buffered: deque[tuple[dict[int, bag._TopicBuilder], int, int]] = deque()
    state: dict[str, int | None] = {'start': None}
    scanner: _WindowScanner

    def emit(end: int | None) -> None:
        start = state['start']
        assert start is not None
        stop = end if end is not None else 2 ** 62
        parts = [b for b, lo, hi in buffered if hi >= start - overlap_ns and lo < stop + overlap_ns]
        handle(_run_from(scanner, _merge(parts), p, wanted), start, stop)
        while buffered and buffered[0][2] < stop - overlap_ns:
            buffered.popleft()
        state['start'] = stop

    def on_chunk(builders: dict[int, bag._TopicBuilder]) -> None:
        logs = [np.concatenate(b.log) for b in builders.values() if b.log]
        if not logs:
            return
        lo = int(min(x.min() for x in logs))
        hi = int(max(x.max() for x in logs))
        buffered.append((builders, lo, hi))
        if state['start'] is None:
            state['start'] = lo
        while hi >= int(state['start']) + window_ns + overlap_ns:  # type: ignore[arg-type]
            emit(int(state['start']) + window_ns)  # type: ignore[arg-type]

    scanner = _WindowScanner(wanted, on_chunk)
    with open(p, 'rb') as fh:
        size = os.fstat(fh.fileno()).st_size
        if size < len(bag._MAGIC):
            raise bag.McapFormatError(f'{p} is not an MCAP file ({size} bytes)')
        scanner.scan(fh, size)
    if state['start'] is not None:
        emit(None)
    if scanner.truncated or scanner.problems:
        warnings.warn(f'{p}: ' + '; '.join(scanner.problems) + ' -- read what was readable',
                      RunTruncatedWarning, stacklevel=2)
    total = _run_from(scanner, {}, p, wanted)
    counts = {scanner.channels[c].topic: n for c, n in scanner.counts.items()
              if c in scanner.channels}
    total.message_counts_total = counts  # type: ignore[attr-defined]
    if not counts:
        raise bag.EmptyRunError(f'{p} contains no messages; topics: '
                                f'{", ".join(sorted(total.topics)) or "none"}')
    return total


class NotLockstepError(ValueError):
    """The recording is not on the simulated clock: analyse it whole."""


def _columns_job(run: Run, scenario: Any, start_ns: int, stop_ns: int
                 ) -> dict[str, np.ndarray] | None:
    try:
        cols = run_columns(run, scenario)
    except (bag.TopicNotFoundError, ValueError, KeyError, IndexError):
        return None  # a window without the rows' topics (e.g. the tail of a killed run)
    t_ns = np.rint(cols['t_s'] * 1e9).astype(np.int64)
    keep = (t_ns >= start_ns) & (t_ns < stop_ns)
    return {k: v[keep] for k, v in cols.items()}


def stream_columns(path: str | os.PathLike[str], scenario: Any, *,
                   topics: Iterable[str] | None = None, window_s: float = 30.0,
                   overlap_s: float = 1.0, workers: int = 1
                   ) -> tuple[dict[str, np.ndarray], Run, Any]:
    """Evaluation columns of a lockstep recording, window by window (see the module doc).

    ``scenario``: a Scenario, or a callable that makes it from the first window's
    :class:`Run` (its metadata).  Returns (columns, the file's Run without data, scenario).
    Raises :class:`NotLockstepError` for a real-time recording.
    """
    futures: list[Future | dict | None] = []
    pool = ProcessPoolExecutor(max_workers=workers) if workers > 0 else None
    pending: deque[Future] = deque()

    chosen: dict[str, Any] = {}

    def handle(run: Run, start: int, stop: int) -> None:
        if 'scenario' not in chosen:
            if run.metadata.get('recorder.log_time', 'ros_time') != 'ros_time':
                raise NotLockstepError(f'{path}: recorded on the receive clock (real time)')
            chosen['scenario'] = scenario(run) if callable(scenario) else scenario
        scenario_ = chosen['scenario']
        if pool is None:
            futures.append(_columns_job(run, scenario_, start, stop))
            return
        while len(pending) >= 2:  # at most two windows in flight: memory stays bounded
            pending.popleft().result()
        f = pool.submit(_columns_job, run, scenario_, start, stop)
        pending.append(f)
        futures.append(f)

    try:
        total = stream_windows(path, handle, topics=topics, window_s=window_s,
                               overlap_s=overlap_s)
        parts = [f.result() if isinstance(f, Future) else f for f in futures]
    finally:
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)
    done = [x for x in parts if x is not None and x['t_s'].size]
    if not done:
        raise ValueError('no complete control step in the recording')
    cols = {k: np.concatenate([x[k] for x in done]) for k in done[0]}
    order = np.argsort(cols['t_s'], kind='stable')
    t = cols['t_s'][order]
    first = np.concatenate([[True], np.diff(t) > 0])  # a row in two windows: keep one
    return {k: v[order][first] for k, v in cols.items()}, total, chosen['scenario']



# -- parallel: complete files, chunk ranges per worker process --------------------------------
def _summary(path: Path) -> Any:
    """(summary, metadata) of a complete MCAP file, or None (truncated, no index)."""
    from mcap.reader import make_reader
    try:
        with open(path, 'rb') as fh:
            reader = make_reader(fh)
            summary = reader.get_summary()
            if summary is None or not summary.chunk_indexes:
                return None
            meta: dict[str, dict[str, str]] = {}
            for m in reader.iter_metadata():
                meta.setdefault(m.name, {}).update(m.metadata)
            return summary, meta
    except Exception:
        return None


def _range_job(path: str, chunks: list[tuple[int, int]], own: tuple[int, int], schemas: dict,
               channels: dict, metadata: dict, wanted: set[str] | None, scenario: Any,
               window_s: float, overlap_s: float) -> tuple[dict[str, np.ndarray] | None,
                                                          dict[int, int], list[str]]:
    """Worker: read the given chunks (offset, length), build windows, return the columns of the
    rows in ``own`` = [start_ns, stop_ns), the message counts per channel and problems."""
    from mcap.data_stream import ReadDataStream
    from mcap.records import Chunk
    parts: list[dict[str, np.ndarray]] = []

    def handle(run: Run, start: int, stop: int) -> None:
        cols = _columns_job(run, scenario, max(start, own[0]), min(stop, own[1]))
        if cols is not None and cols['t_s'].size:
            parts.append(cols)

    win = _Windower(handle, window_s, overlap_s)
    scanner = _WindowScanner(wanted, win.on_chunk)
    scanner.schemas.update(schemas)
    scanner.channels.update(channels)
    scanner.metadata.update(metadata)
    scanner.complete = True
    win.scanner = scanner
    win.path = Path(path)
    win.wanted = wanted
    with open(path, 'rb') as fh:
        for offset, length in chunks:
            fh.seek(offset + 9)
            body = fh.read(length - 9)
            try:
                chunk = Chunk.read(ReadDataStream(io.BytesIO(body)))
                data = bag._decompress(chunk)
            except Exception as err:
                scanner.problems.append(f'chunk at byte {offset} unreadable ({err}); skipped')
                continue
            scanner.chunk(data, f'chunk at byte {offset}')
    win.finish()
    if not parts:
        return None, scanner.counts, scanner.problems
    return ({k: np.concatenate([p[k] for p in parts]) for k in parts[0]}, scanner.counts,
            scanner.problems)


class _Windower:
    """The window bookkeeping of :func:`stream_windows`, for a scanner fed chunk by chunk."""

    def __init__(self, handle: Callable[[Run, int, int], None], window_s: float,
                 overlap_s: float) -> None:
        self.handle = handle
        self.window_ns, self.overlap_ns = int(window_s * 1e9), int(overlap_s * 1e9)
        self.buffered: deque[tuple[dict[int, bag._TopicBuilder], int, int]] = deque()
        self.start: int | None = None
        self.scanner: Any = None
        self.path = Path('.')
        self.wanted: set[str] | None = None

    def emit(self, end: int | None) -> None:
        start = self.start
        assert start is not None
        stop = end if end is not None else 2 ** 62
        ov = self.overlap_ns
        parts = [b for b, lo, hi in self.buffered if hi >= start - ov and lo < stop + ov]
        self.handle(_run_from(self.scanner, _merge(parts), self.path, self.wanted), start, stop)
        while self.buffered and self.buffered[0][2] < stop - ov:
            self.buffered.popleft()
        self.start = stop

    def on_chunk(self, builders: dict[int, bag._TopicBuilder]) -> None:
        logs = [np.concatenate(b.log) for b in builders.values() if b.log]
        if not logs:
            return
        lo = int(min(x.min() for x in logs))
        hi = int(max(x.max() for x in logs))
        self.buffered.append((builders, lo, hi))
        if self.start is None:
            self.start = lo
        while hi >= self.start + self.window_ns + self.overlap_ns:
            self.emit(self.start + self.window_ns)

    def finish(self) -> None:
        if self.start is not None:
            self.emit(None)


def parallel_columns(path: str | os.PathLike[str], scenario: Any, *,
                     topics: Iterable[str] | None = None, workers: int = 2,
                     window_s: float = 30.0, overlap_s: float = 1.0, parts_per_worker: int = 1,
                     on_part: Callable[[int, int], None] | None = None
                     ) -> tuple[dict[str, np.ndarray], dict[str, int], Any, list[str]] | None:
    """Columns of a *complete* lockstep recording, its chunks split by time into
    ``workers * parts_per_worker`` parts for ``workers`` processes (each reads and maps its
    share, with ``overlap_s`` of context on both sides).  ``on_part(done, total)`` is called as
    parts finish (progress).
    Returns (columns, messages per topic, scenario, problems), or None when the file has no summary
    (truncated) so the caller streams it instead.  ``scenario`` as in :func:`stream_columns`."""
    p = Path(path)
    got = _summary(p)
    if got is None:
        return None
    summary, metadata = got
    run0 = Run(path=p, topics={}, metadata=dict(metadata.get('csea_run', {})),
               metadata_records=metadata, data={}, complete=True, truncated=False)
    if run0.metadata.get('recorder.log_time', 'ros_time') != 'ros_time':
        raise NotLockstepError(f'{p}: recorded on the receive clock (real time)')
    sc = scenario(run0) if callable(scenario) else scenario
    idx = sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)
    t_lo = min(c.message_start_time for c in idx)
    t_hi = max(c.message_end_time for c in idx) + 1
    n_parts = max(1, workers * max(1, parts_per_worker))
    edges = [t_lo + (t_hi - t_lo) * k // n_parts for k in range(n_parts)] + [2 ** 62]
    edges[0] = -1
    ov = int(overlap_s * 1e9)
    wanted = None if topics is None else {str(t) for t in topics}
    jobs = []
    with ProcessPoolExecutor(max_workers=workers) as pool:
        for k in range(n_parts):
            lo, hi = edges[k], edges[k + 1]
            mine = [(c.chunk_start_offset, c.chunk_length) for c in idx
                    if c.message_end_time >= lo - ov and c.message_start_time < hi + ov]
            jobs.append(pool.submit(_range_job, str(p), mine, (lo, hi), dict(summary.schemas),
                                    dict(summary.channels), metadata, wanted, sc, window_s,
                                    overlap_s))
        if on_part is not None:
            for done, _job in enumerate(as_completed(jobs), start=1):
                on_part(done, n_parts)
        results = [j.result() for j in jobs]
    parts = [r[0] for r in results if r[0] is not None and r[0]['t_s'].size]
    if not parts:
        raise ValueError('no complete control step in the recording')
    cols = {k: np.concatenate([x[k] for x in parts]) for k in parts[0]}
    order = np.argsort(cols['t_s'], kind='stable')
    t = cols['t_s'][order]
    first = np.concatenate([[True], np.diff(t) > 0])
    counts: dict[str, int] = {}
    for stats in summary.statistics.channel_message_counts.items() if summary.statistics \
            else []:
        cid, n = stats
        if cid in summary.channels:
            counts[summary.channels[cid].topic] = int(n)
    problems = [x for r in results for x in r[2]]
    return {k: v[order][first] for k, v in cols.items()}, counts, sc, problems
