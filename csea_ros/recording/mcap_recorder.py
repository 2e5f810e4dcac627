"""Crash-safe MCAP writer for raw ROS 2 CDR messages (no rclpy needed).

Layout of a file (``ros2`` profile, ``ros2msg`` schemas, ``cdr`` messages)::

    magic, Header(profile='ros2'), Metadata('csea_run'),
    Chunk(Schema, Channel, Message...), MessageIndex..., Chunk(...), MessageIndex..., ...
    DataEnd, summary (schemas, channels, statistics, chunk/metadata indexes), Footer, magic

Crash safety: a chunk is closed when its uncompressed size exceeds ``chunk_size`` bytes or when
it has been open for ``max_chunk_interval_s`` seconds (checked on every ``write`` and ``tick``),
and the file is flushed to the operating system right after each chunk. A process killed with
SIGKILL therefore leaves a file whose data section is complete up to its last closed chunk; only
the messages of the open chunk (at most ``chunk_size`` bytes or ``max_chunk_interval_s`` seconds)
are lost. Such a file has no summary and no footer; readers that scan sequentially
(``mcap`` ``StreamReader``/``NonSeekingReader``, ``csea_ros.analysis.bag.read_run``) read every
complete chunk. ``fsync=True`` also survives power loss, at a cost per chunk.
"""
from __future__ import annotations

import os
import time
from pathlib import Path
from typing import IO, Any

from mcap.writer import CompressionType, Writer

from csea_ros.recording.schemas import message_definition, normalize_type_name

__all__ = ['DEFAULT_CHUNK_SIZE', 'METADATA_NAME', 'McapRecorder', 'RecorderError']

DEFAULT_CHUNK_SIZE = 256 * 1024
DEFAULT_MAX_CHUNK_INTERVAL_S = 1.0
METADATA_NAME = 'csea_run'
_COMPRESSIONS = {'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4,
                 'none': CompressionType.NONE, '': CompressionType.NONE}


class RecorderError(ValueError):
    """Invalid use of :class:`McapRecorder` (bad argument, unknown topic, closed recorder)."""


class McapRecorder:
    """Write raw CDR messages of ROS 2 topics to one MCAP file.

    :param path: output file; it must not exist unless ``overwrite`` is true.
    :param metadata: key/value strings stored as the metadata record ``csea_run`` at the start
        of the file (scenario, parameters, git revision, seed: whatever the caller gives).
    :param chunk_size: a chunk is closed once its uncompressed size exceeds this (bytes).
    :param compression: ``'zstd'``, ``'lz4'`` or ``'none'``.
    :param max_chunk_interval_s: a chunk is closed at the latest this long after it was opened
        (wall time, checked in :meth:`write` and :meth:`tick`); ``0`` disables the time bound.
    :param fsync: ``os.fsync`` after each chunk as well (survives power loss, not only SIGKILL).
    :param search_paths: extra install prefixes for finding ``.msg`` files.
    """

    def __init__(self, path: str | os.PathLike[str], metadata: dict[str, str] | None = None,
                 chunk_size: int = DEFAULT_CHUNK_SIZE, compression: str = 'zstd', *,
                 max_chunk_interval_s: float = DEFAULT_MAX_CHUNK_INTERVAL_S,
                 fsync: bool = False, overwrite: bool = False,
                 search_paths: list[str] | None = None,
                 library: str = 'csea_ros.recording') -> None:
        if not isinstance(chunk_size, int) or isinstance(chunk_size, bool) or chunk_size <= 0:
            raise RecorderError(f'chunk_size must be a positive integer (bytes), got '
                                f'{chunk_size!r}')
        if compression not in _COMPRESSIONS:
            raise RecorderError(f'compression must be one of zstd, lz4, none; got '
                                f'{compression!r}')
        if not max_chunk_interval_s >= 0.0:
            raise RecorderError(f'max_chunk_interval_s must be >= 0, got '
                                f'{max_chunk_interval_s!r}')
        meta = dict(metadata or {})
        for key, value in meta.items():
            if not isinstance(key, str) or not isinstance(value, str):
                raise RecorderError(f'metadata must map str to str; got {key!r}: {value!r} '
                                    '(encode numbers or JSON as strings)')
        self.path = Path(path)
        if self.path.exists() and not overwrite:
            raise RecorderError(f'output file {self.path} exists; refusing to overwrite it')
        self._search_paths = search_paths
        self._chunk_size = chunk_size
        self._max_interval = float(max_chunk_interval_s)
        self._fsync = fsync
        self._topics: dict[str, tuple[int, str]] = {}   # topic -> (channel id, type name)
        self._schemas: dict[str, int] = {}
        self._sequence: dict[str, int] = {}
        self._counts: dict[str, int] = {}
        self._closed = False
        self._file: IO[bytes] = open(self.path, 'wb')  # noqa: SIM115 (closed in close())
        try:
            self._writer = Writer(self._file, chunk_size=chunk_size,
                                  compression=_COMPRESSIONS[compression])
            self._writer.start(profile='ros2', library=library)
            self._writer.add_metadata(METADATA_NAME, meta)
            self._sync()
        except BaseException:
            self._file.close()
            raise
        self._last_pos = self._file.tell()
        self._chunk_open_since: float | None = None

    # -- setup -------------------------------------------------------------------------------
    def add_topic(self, name: str, type_name: str) -> None:
        """Register a topic (full name as recorded, e.g. ``/joint_states``) and its type."""
        self._check_open()
        if not isinstance(name, str) or not name:
            raise RecorderError(f'topic name must be a non-empty string, got {name!r}')
        type_name = normalize_type_name(type_name)
        if name in self._topics:
            if self._topics[name][1] != type_name:
                raise RecorderError(f'topic {name} already registered with type '
                                    f'{self._topics[name][1]}, not {type_name}')
            return
        if type_name not in self._schemas:
            text = message_definition(type_name, self._search_paths)
            self._schemas[type_name] = self._writer.register_schema(
                name=type_name, encoding='ros2msg', data=text.encode('utf-8'))
        channel_id = self._writer.register_channel(
            topic=name, message_encoding='cdr', schema_id=self._schemas[type_name])
        self._topics[name] = (channel_id, type_name)
        self._sequence[name] = 0
        self._counts[name] = 0

    # -- data --------------------------------------------------------------------------------
    def write(self, topic: str, cdr_bytes: bytes | bytearray | memoryview, log_time_ns: int,
              publish_time_ns: int | None = None) -> None:
        """Append one serialized message. Times are integer nanoseconds >= 0 (any order)."""
        self._check_open()
        entry = self._topics.get(topic)
        if entry is None:
            raise RecorderError(f'unknown topic {topic!r}; registered: '
                                f'{sorted(self._topics) or "none"} (call add_topic first)')
        if not isinstance(cdr_bytes, bytes | bytearray | memoryview):
            raise RecorderError(f'payload of {topic} must be bytes (raw CDR), got '
                                f'{type(cdr_bytes).__name__}')
        data = bytes(cdr_bytes)
        if len(data) < 4:
            raise RecorderError(f'payload of {topic} has {len(data)} bytes: a CDR message has '
                                'at least its 4-byte encapsulation header')
        if publish_time_ns is None:
            publish_time_ns = log_time_ns
        for label, value in (('log_time_ns', log_time_ns), ('publish_time_ns', publish_time_ns)):
            if not isinstance(value, int) or isinstance(value, bool):
                raise RecorderError(f'{label} must be an int (ns), got {value!r}')
            if value < 0 or value >= 2**64:
                raise RecorderError(f'{label} must be in [0, 2^64) ns, got {value}')
        seq = self._sequence[topic]
        self._sequence[topic] = (seq + 1) & 0xFFFFFFFF
        self._counts[topic] += 1
        if self._chunk_open_since is None:
            self._chunk_open_since = time.monotonic()
        self._writer.add_message(channel_id=entry[0], log_time=log_time_ns, data=data,
                                 publish_time=publish_time_ns, sequence=seq)
        pos = self._file.tell()
        if pos != self._last_pos:      # the writer closed a chunk: push it to the OS now
            self._sync()
            self._last_pos = pos
            self._chunk_open_since = None
        else:
            self.tick()

    def tick(self) -> None:
        """Close the open chunk if it is older than ``max_chunk_interval_s`` (call periodically)."""
        if self._closed or self._chunk_open_since is None or self._max_interval <= 0.0:
            return
        if time.monotonic() - self._chunk_open_since >= self._max_interval:
            self.flush()

    def flush(self) -> None:
        """Close the open chunk (if it has messages) and flush the file to the OS."""
        self._check_open()
        self._writer.flush()
        self._sync()
        self._last_pos = self._file.tell()
        self._chunk_open_since = None

    def close(self) -> None:
        """Write the summary and footer and close the file. Idempotent."""
        if self._closed:
            return
        self._closed = True
        try:
            self._writer.finish()
            self._sync()
        finally:
            self._file.close()

    # -- info --------------------------------------------------------------------------------
    @property
    def closed(self) -> bool:
        return self._closed

    @property
    def topics(self) -> dict[str, str]:
        """Registered topics -> type names."""
        return {name: entry[1] for name, entry in self._topics.items()}

    @property
    def message_counts(self) -> dict[str, int]:
        return dict(self._counts)

    def __enter__(self) -> McapRecorder:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def _check_open(self) -> None:
        if self._closed:
            raise RecorderError(f'recorder for {self.path} is closed')

    def _sync(self) -> None:
        self._file.flush()
        if self._fsync:
            os.fsync(self._file.fileno())
