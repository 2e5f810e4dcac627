"""Read an MCAP run (as written by the ``recorder`` node) into numpy arrays, without ROS.

    run = read_run('run.mcap')
    t_ns, q = run.series('joint_states', 'position[0]')
    t_ns, stamp_ns = run.series('joint_states', 'header.stamp')   # Time -> int64 ns
    t_ns, knee = run.joint('knee', 'position')                    # JointState by joint name
    run.metadata['scenario']

How it works: the file is scanned record by record (no summary or index is needed, so a file
left by a killed recorder reads up to its last complete chunk). The CDR payloads of each topic
are kept in one contiguous ``uint8`` buffer with an offset per message; ``series`` decodes a field
for all messages of a topic at once with numpy (a vectorised CDR walk driven by the schema
embedded in the file, parsed with ``rosbags.typesys``); no Python object is built per message,
except for string fields. ``Run.messages`` decodes full messages (``rosbags``) when needed.

Times are integer nanoseconds: the log time is the recorder's receive time, or the simulated
``/clock`` time when the recorder ran with ``use_sim_time`` (see metadata ``recorder.log_time``).
Messages are in recording order (per topic, the order in which the recorder received them).
"""
from __future__ import annotations

import io
import os
import re
import struct
import warnings
import zlib
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from mcap.data_stream import ReadDataStream
from mcap.records import Channel, Chunk, Metadata, Schema
from rosbags.typesys import Stores, get_typestore
from rosbags.typesys.base import Nodetype
from rosbags.typesys.msg import get_types_from_msg

__all__ = [
    'EmptyRunError',
    'FieldPathError',
    'McapFormatError',
    'Run',
    'RunTruncatedWarning',
    'TopicData',
    'TopicNotFoundError',
    'read_run',
]

_MAGIC = b'\x89MCAP0\r\n'
_OP_HEADER, _OP_FOOTER, _OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE, _OP_CHUNK = 1, 2, 3, 4, 5, 6
_OP_METADATA, _OP_DATA_END = 0x0C, 0x0F
_MSG_HEAD = struct.Struct('<HIQQ')    # channel id, sequence, log time, publish time
_REC_HEAD = struct.Struct('<BQ')
_TIME_TYPES = frozenset({'builtin_interfaces/msg/Time', 'builtin_interfaces/msg/Duration'})
# CDR primitive -> (numpy dtype, size = alignment)
_PRIMITIVES: dict[str, tuple[str, int]] = {
    'bool': ('u1', 1), 'byte': ('u1', 1), 'char': ('u1', 1), 'int8': ('i1', 1),
    'uint8': ('u1', 1), 'int16': ('<i2', 2), 'uint16': ('<u2', 2), 'int32': ('<i4', 4),
    'uint32': ('<u4', 4), 'int64': ('<i8', 8), 'uint64': ('<u8', 8), 'float32': ('<f4', 4),
    'float64': ('<f8', 8),
}
_TOKEN_RE = re.compile(r'^(?P<name>[A-Za-z_][A-Za-z0-9_]*)(?:\[(?P<index>-?\d+)\])?$')


class McapFormatError(ValueError):
    """The file is not an MCAP file (or its start is destroyed)."""


class EmptyRunError(ValueError):
    """The run contains no messages."""


class TopicNotFoundError(KeyError):
    """A topic is not in the run; the message lists the topics that are."""

    def __str__(self) -> str:
        return str(self.args[0]) if self.args else ''


class FieldPathError(ValueError):
    """A field path does not fit the topic's message type."""


class RunTruncatedWarning(UserWarning):
    """The file ends early or has damaged parts; what was readable has been read."""


class _Unsupported(Exception):
    """The vectorised decoder cannot handle this path; fall back to per-message decoding."""


# --------------------------------------------------------------------------------------------
# per-topic storage
# --------------------------------------------------------------------------------------------
@dataclass
class TopicData:
    """All messages of one topic: raw CDR in one buffer plus per-message arrays."""

    name: str
    type_name: str
    schema_text: str
    log_time_ns: np.ndarray          # int64, one per message
    publish_time_ns: np.ndarray      # int64
    sequence: np.ndarray             # uint32, the recorder's per-topic counter
    buffer: np.ndarray               # uint8, every payload back to back
    offsets: np.ndarray              # int64, start of each payload in buffer
    lengths: np.ndarray              # int64, payload sizes

    @property
    def count(self) -> int:
        return int(self.log_time_ns.shape[0])

    def payload(self, i: int) -> bytes:
        """Raw CDR bytes of message ``i``."""
        start = int(self.offsets[i])
        return self.buffer[start:start + int(self.lengths[i])].tobytes()


class _TopicBuilder:
    """Collects one topic's messages chunk by chunk (numpy pieces, no per-message objects)."""

    def __init__(self) -> None:
        self.pieces: list[np.ndarray] = []
        self.offsets: list[np.ndarray] = []
        self.lengths: list[np.ndarray] = []
        self.log: list[np.ndarray] = []
        self.pub: list[np.ndarray] = []
        self.seq: list[np.ndarray] = []
        self.size = 0

    def add(self, data: np.ndarray, starts: list[int], lengths: list[int], log: list[int],
            pub: list[int], seq: list[int]) -> None:
        st = np.asarray(starts, dtype=np.int64)
        ln = np.asarray(lengths, dtype=np.int64)
        total = int(ln.sum())
        # gather the variable-length slices into one piece without a Python loop
        new_starts = np.zeros_like(ln)
        np.cumsum(ln[:-1], out=new_starts[1:])
        index = np.repeat(st - new_starts, ln) + np.arange(total, dtype=np.int64)
        self.pieces.append(data[index])
        self.offsets.append(new_starts + self.size)
        self.lengths.append(ln)
        self.log.append(np.asarray(log, dtype=np.uint64).astype(np.int64))
        self.pub.append(np.asarray(pub, dtype=np.uint64).astype(np.int64))
        self.seq.append(np.asarray(seq, dtype=np.uint32))
        self.size += total

    def build(self, name: str, type_name: str, schema_text: str) -> TopicData:
        def cat(parts: list[np.ndarray], dtype: Any) -> np.ndarray:
            return np.concatenate(parts) if parts else np.zeros(0, dtype=dtype)
        return TopicData(name=name, type_name=type_name, schema_text=schema_text,
                         log_time_ns=cat(self.log, np.int64),
                         publish_time_ns=cat(self.pub, np.int64),
                         sequence=cat(self.seq, np.uint32), buffer=cat(self.pieces, np.uint8),
                         offsets=cat(self.offsets, np.int64), lengths=cat(self.lengths, np.int64))


# --------------------------------------------------------------------------------------------
# vectorised CDR walk
# --------------------------------------------------------------------------------------------
class _Walker:
    """Decodes one field path for all messages of a topic at once.

    ``rel`` arrays are byte positions relative to each message's CDR origin (just after the
    4-byte encapsulation header); alignment is relative to that origin, as in XCDR1.
    ``valid`` marks messages where the path exists (sequence long enough, payload intact).
    """

    def __init__(self, topic: TopicData, types: dict[str, Any]) -> None:
        self.buf = topic.buffer
        self.origin = topic.offsets + 4
        self.end = topic.lengths - 4
        self.types = types
        self.n = topic.count
        self.last = max(int(self.buf.shape[0]) - 1, 0)
        if self.n and not np.all(self.buf[topic.offsets + 1] == 1):
            raise _Unsupported('big-endian or unknown CDR encapsulation')

    # -- primitives ---------------------------------------------------------------------------
    @staticmethod
    def _align(rel: np.ndarray, size: int) -> np.ndarray:
        return (rel + (size - 1)) & ~(size - 1) if size > 1 else rel

    def _gather(self, rel: np.ndarray, size: int, dtype: str, valid: np.ndarray,
                count: int = 1) -> np.ndarray:
        width = size * count
        idx = (self.origin + rel)[:, None] + np.arange(width, dtype=np.int64)
        np.clip(idx, 0, self.last, out=idx)
        raw = self.buf[idx] if self.buf.shape[0] else np.zeros((self.n, width), np.uint8)
        out = np.ascontiguousarray(raw).view(dtype)
        return out.reshape(self.n, count) if count != 1 else out.reshape(self.n)

    def _element_count(self, kind: int, bound: int, rel: np.ndarray,
                       valid: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Element count of an array (fixed ``bound``) or a sequence (u32 length prefix, aligned
        to 4); a length that runs past the message end (every element takes >= 1 byte) marks the
        message invalid with count 0."""
        if kind == Nodetype.ARRAY:
            return np.full(self.n, bound, dtype=np.int64), rel, valid
        rel = self._align(rel, 4)
        count = self._u32(rel, valid)
        rel = rel + 4
        valid = self._check(rel + count, valid)
        return np.where(valid, count, 0), rel, valid

    def _check(self, rel: np.ndarray, valid: np.ndarray) -> np.ndarray:
        return valid & (rel <= self.end) & (rel >= 0)

    def _u32(self, rel: np.ndarray, valid: np.ndarray) -> np.ndarray:
        return self._gather(rel, 4, '<u4', valid).astype(np.int64)

    def _fields(self, type_name: str) -> list[tuple[str, Any]]:
        try:
            return self.types[type_name][1]
        except KeyError:
            raise _Unsupported(f'no definition of {type_name} in the schema') from None

    # -- skipping -----------------------------------------------------------------------------
    def skip(self, desc: Any, rel: np.ndarray, valid: np.ndarray
             ) -> tuple[np.ndarray, np.ndarray]:
        kind = desc[0]
        if kind == Nodetype.BASE:
            base = desc[1][0]
            if base == 'string':
                rel = self._align(rel, 4)
                length = self._u32(rel, valid)
                valid = self._check(rel + 4 + length, valid)
                return rel + 4 + length, valid
            if base not in _PRIMITIVES:
                raise _Unsupported(f'type {base}')
            size = _PRIMITIVES[base][1]
            rel = self._align(rel, size) + size
            return rel, self._check(rel, valid)
        if kind == Nodetype.NAME:
            for _name, sub in self._fields(desc[1]):
                rel, valid = self.skip(sub, rel, valid)
            return rel, valid
        sub, bound = desc[1]
        count, rel, valid = self._element_count(kind, bound, rel, valid)
        if sub[0] == Nodetype.BASE and sub[1][0] in _PRIMITIVES:
            size = _PRIMITIVES[sub[1][0]][1]
            rel = np.where(count > 0, self._align(rel, size), rel) + count * size
            return rel, self._check(rel, valid)
        for k in range(int(count.max(initial=0))):
            active = count > k
            moved, ok = self.skip(sub, rel, valid & active)
            rel = np.where(active, moved, rel)
            valid = np.where(active, ok, valid)
        return rel, valid

    # -- reading ------------------------------------------------------------------------------
    def read_base(self, base: str, rel: np.ndarray, valid: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray]:
        if base == 'string':
            rel = self._align(rel, 4)
            length = self._u32(rel, valid)
            valid = self._check(rel + 4 + length, valid)
            out = np.empty(self.n, dtype=object)
            starts = self.origin + rel + 4
            for i in range(self.n):   # strings need a Python object each anyway
                if valid[i]:
                    a = int(starts[i])
                    out[i] = self.buf[a:a + max(int(length[i]) - 1, 0)].tobytes().decode(
                        'utf-8', errors='replace')
            return out, valid
        if base not in _PRIMITIVES:
            raise _Unsupported(f'type {base}')
        dtype, size = _PRIMITIVES[base]
        rel = self._align(rel, size)
        valid = self._check(rel + size, valid)
        values = self._gather(rel, size, dtype, valid)
        return (values != 0 if base == 'bool' else values), valid

    def extract(self, type_name: str, tokens: list[tuple[str, int | np.ndarray | None]],
                rel: np.ndarray, valid: np.ndarray, done: str = ''
                ) -> tuple[np.ndarray, np.ndarray]:
        name, index = tokens[0]
        rest = tokens[1:]
        here = f'{done}.{name}' if done else name
        fields = self._fields(type_name)
        for fname, desc in fields:
            if fname == name:
                break
            rel, valid = self.skip(desc, rel, valid)
        else:
            raise FieldPathError(f'{type_name} has no field {name!r} (in {here!r}); fields: '
                                 + ', '.join(f for f, _ in fields))
        kind = desc[0]
        if kind in (Nodetype.BASE, Nodetype.NAME) and index is not None:
            raise FieldPathError(f'{here!r} is not an array; remove the index')
        if kind == Nodetype.BASE:
            if rest:
                raise FieldPathError(f'{here!r} is a {desc[1][0]}, it has no field '
                                     f'{rest[0][0]!r}')
            return self.read_base(desc[1][0], rel, valid)
        if kind == Nodetype.NAME:
            if rest:
                return self.extract(desc[1], rest, rel, valid, here)
            if desc[1] in _TIME_TYPES:
                sec, valid = self.read_base('int32', rel, valid)
                nsec, valid = self.read_base('uint32', self._align(rel, 4) + 4, valid)
                return sec.astype(np.int64) * 1_000_000_000 + nsec.astype(np.int64), valid
            sub_fields = ', '.join(f for f, _ in self._fields(desc[1]))
            raise FieldPathError(f'{here!r} is a message ({desc[1]}); choose one of its '
                                 f'fields: {sub_fields}')
        sub, bound = desc[1]
        count, rel, valid = self._element_count(kind, bound, rel, valid)
        prim = sub[0] == Nodetype.BASE and sub[1][0] in _PRIMITIVES
        if index is None:
            if rest:
                raise FieldPathError(f'{here!r} is an array: index it, e.g. {here}[0].'
                                     f'{rest[0][0]}')
            if not prim:
                raise _Unsupported('whole array of non-primitive elements')
            counts = np.unique(count[valid])
            if counts.shape[0] > 1:
                raise FieldPathError(
                    f'{here!r} has a different length in different messages '
                    f'({counts.min()}..{counts.max()}); select one element, e.g. {here}[0]')
            m = int(counts[0]) if counts.shape[0] else 0
            dtype, size = _PRIMITIVES[sub[1][0]]
            rel = np.where(count > 0, self._align(rel, size), rel)
            valid = self._check(rel + m * size, valid)
            if m == 0:
                return np.zeros((self.n, 0), dtype=dtype), valid
            values = self._gather(rel, size, dtype, valid, count=m).reshape(self.n, m)
            return (values != 0 if sub[1][0] == 'bool' else values), valid
        idx = np.broadcast_to(np.asarray(index, dtype=np.int64), (self.n,))
        idx = np.where(idx < 0, count + idx, idx)
        valid = valid & (idx >= 0) & (idx < count)
        idx = np.where(valid, idx, 0)
        if prim:
            size = _PRIMITIVES[sub[1][0]][1]
            rel = self._align(rel, size) + idx * size
            element_rel = rel
        else:
            element_rel = rel
            for k in range(int(idx.max(initial=0))):
                active = valid & (idx > k)
                moved, ok = self.skip(sub, element_rel, active)
                element_rel = np.where(active, moved, element_rel)
                valid = np.where(active, ok, valid)
        if sub[0] == Nodetype.BASE:
            if rest:
                raise FieldPathError(f'{here!r} elements are {sub[1][0]}, they have no field '
                                     f'{rest[0][0]!r}')
            return self.read_base(sub[1][0], element_rel, valid)
        if not rest:
            if sub[1] in _TIME_TYPES:
                sec, valid = self.read_base('int32', element_rel, valid)
                nsec, valid = self.read_base('uint32', self._align(element_rel, 4) + 4, valid)
                return sec.astype(np.int64) * 1_000_000_000 + nsec.astype(np.int64), valid
            raise FieldPathError(f'{here}[i] is a message ({sub[1]}); choose one of its fields')
        return self.extract(sub[1], rest, element_rel, valid, f'{here}[i]')

    def region(self, type_name: str, name: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Absolute start and end (and validity) of top-level field ``name``'s bytes."""
        rel = np.zeros(self.n, dtype=np.int64)
        valid = np.ones(self.n, dtype=bool)
        for fname, desc in self._fields(type_name):
            if fname == name:
                start = self._align(rel, 4)
                end, valid = self.skip(desc, rel, valid)
                return self.origin + start, self.origin + end, valid
            rel, valid = self.skip(desc, rel, valid)
        raise FieldPathError(f'{type_name} has no field {name!r}')


def _parse_path(field_path: str) -> list[tuple[str, int | None]]:
    if not isinstance(field_path, str) or not field_path.strip():
        raise FieldPathError(f'field path must be a non-empty string, got {field_path!r}')
    tokens: list[tuple[str, int | None]] = []
    for part in field_path.strip().split('.'):
        match = _TOKEN_RE.match(part)
        if match is None:
            raise FieldPathError(f'cannot parse {part!r} in field path {field_path!r}: use '
                                 'names, dots and [index], e.g. "position[0]", "header.stamp"')
        index = match.group('index')
        tokens.append((match.group('name'), int(index) if index is not None else None))
    return tokens


def _decode_string_list(raw: bytes) -> list[str]:
    """A CDR ``string[]`` starting at a 4-aligned position."""
    (count,) = struct.unpack_from('<I', raw, 0)
    pos, out = 4, []
    for _ in range(count):
        pos = (pos + 3) & ~3
        (length,) = struct.unpack_from('<I', raw, pos)
        out.append(raw[pos + 4:pos + 4 + max(length - 1, 0)].decode('utf-8', errors='replace'))
        pos += 4 + length
    return out


# --------------------------------------------------------------------------------------------
# the run
# --------------------------------------------------------------------------------------------
@dataclass
class Run:
    """One recorded run. ``topics`` maps topic name -> message type (every recorded channel)."""

    path: Path
    topics: dict[str, str]
    metadata: dict[str, str]
    metadata_records: dict[str, dict[str, str]]
    data: dict[str, TopicData]
    complete: bool
    truncated: bool
    problems: list[str] = field(default_factory=list)
    _types: dict[str, dict[str, Any]] = field(default_factory=dict, repr=False)
    _typestore: Any = field(default=None, repr=False)

    # -- lookup -------------------------------------------------------------------------------
    def resolve_topic(self, topic: str) -> str:
        """Full recorded name for ``topic``: exact, with a leading ``/``, or a unique suffix
        (``joint_states`` finds ``/knee/joint_states``)."""
        if topic in self.topics:
            return topic
        if '/' + topic in self.topics:
            return '/' + topic
        suffix = [t for t in self.topics if t.endswith('/' + topic.lstrip('/'))]
        if len(suffix) == 1:
            return suffix[0]
        if len(suffix) > 1:
            raise TopicNotFoundError(f'topic {topic!r} is ambiguous in {self.path}: '
                                     f'{", ".join(sorted(suffix))}; give the full name')
        available = ', '.join(f'{t} [{self.topics[t]}, {self.message_count(t)} msgs]'
                              for t in sorted(self.topics)) or 'none'
        raise TopicNotFoundError(f'topic {topic!r} is not in {self.path}; recorded topics: '
                                 f'{available}')

    def topic(self, topic: str) -> TopicData:
        return self.data[self.resolve_topic(topic)]

    def message_count(self, topic: str | None = None) -> int:
        if topic is None:
            return sum(d.count for d in self.data.values())
        name = topic if topic in self.data else self.resolve_topic(topic)
        return self.data[name].count

    @property
    def message_counts(self) -> dict[str, int]:
        return {name: d.count for name, d in self.data.items()}

    def times(self, topic: str) -> np.ndarray:
        """Log times (int64 ns) of every message of ``topic``."""
        return self.topic(topic).log_time_ns

    # -- decoding -----------------------------------------------------------------------------
    def series(self, topic: str, field_path: str, time: str = 'log'
               ) -> tuple[np.ndarray, np.ndarray]:
        """``(t_ns, values)`` of one field for every message of ``topic``.

        ``field_path``: ``phase``, ``position[0]``, ``header.stamp`` (Time/Duration -> int64 ns),
        ``status[0].level``, ``orientation_covariance`` (whole fixed-length array -> 2-D).
        ``time``: ``'log'`` (recorder time), ``'publish'`` or ``'header'`` (``header.stamp``).
        Messages where an indexed element is missing give NaN (values become float64).
        """
        data = self.topic(topic)
        values, valid = self._extract(data, _parse_path(field_path))
        if not np.all(valid):
            values = _with_missing(values, valid)
        return self._time_axis(data, time), values

    def fields(self, topic: str) -> list[str]:
        """Top-level field names of the topic's message type."""
        data = self.topic(topic)
        return [name for name, _ in self._types[data.name][data.type_name][1]]

    def joint(self, joint_name: str, field_name: str = 'position', topic: str = 'joint_states',
              time: str = 'log') -> tuple[np.ndarray, np.ndarray]:
        """``(t_ns, values)`` of one joint of a ``sensor_msgs/msg/JointState`` topic, found by
        name in every message (``field_name``: position, velocity or effort). Messages
        without that joint (or with a short array) give NaN."""
        data = self.topic(topic)
        if data.type_name != 'sensor_msgs/msg/JointState':
            raise FieldPathError(f'{data.name} is {data.type_name}, not sensor_msgs/msg/JointState')
        if field_name not in ('position', 'velocity', 'effort'):
            raise FieldPathError(f'field_name must be position, velocity or effort, got '
                                 f'{field_name!r}')
        index = self.joint_indices(topic, joint_name)
        values, valid = self._extract(data, [(field_name, index)], allow_fallback=False)
        values = _with_missing(values.astype(np.float64), valid & (index >= 0))
        return self._time_axis(data, time), values

    def joint_names(self, topic: str = 'joint_states') -> list[str]:
        """Every joint name that occurs on a JointState topic, in order of first appearance."""
        groups, inverse = self._name_groups(self.topic(topic))
        first = {int(g): i for i, g in reversed(list(enumerate(inverse.tolist())))}
        out: list[str] = []
        for g in sorted(first, key=first.__getitem__):
            out += [n for n in groups[g] if n not in out]
        return out

    def joint_indices(self, topic: str, joint_name: str) -> np.ndarray:
        """Per message, the index of ``joint_name`` in ``name`` (-1 where absent)."""
        data = self.topic(topic)
        groups, inverse = self._name_groups(data)
        lookup = np.array([names.index(joint_name) if joint_name in names else -1
                           for names in groups], dtype=np.int64)
        if data.count and not np.any(lookup >= 0):
            raise TopicNotFoundError(f'joint {joint_name!r} is not in {data.name}; joints: '
                                     f'{", ".join(self.joint_names(topic)) or "none"}')
        return lookup[inverse] if data.count else np.zeros(0, dtype=np.int64)

    def messages(self, topic: str) -> Iterator[tuple[int, Any]]:
        """``(log_time_ns, message)`` decoded with rosbags, one Python object per message."""
        data = self.topic(topic)
        store = self._store()
        for i in range(data.count):
            yield int(data.log_time_ns[i]), store.deserialize_cdr(data.payload(i), data.type_name)

    def summary(self) -> dict[str, Any]:
        """Plain-data overview (JSON-serialisable)."""
        return {
            'path': str(self.path), 'complete': self.complete, 'truncated': self.truncated,
            'problems': list(self.problems), 'metadata': dict(self.metadata),
            'topics': {n: {'type': t, 'messages': self.message_count(n)}
                       for n, t in self.topics.items()},
        }

    # -- internals ----------------------------------------------------------------------------
    def _time_axis(self, data: TopicData, time: str) -> np.ndarray:
        if time == 'log':
            return data.log_time_ns
        if time == 'publish':
            return data.publish_time_ns
        if time == 'header':
            stamp, valid = self._extract(data, _parse_path('header.stamp'), allow_fallback=False)
            if not np.all(valid):
                raise FieldPathError(f'some messages of {data.name} have no readable header')
            return stamp
        raise ValueError(f"time must be 'log', 'publish' or 'header', got {time!r}")

    def _extract(self, data: TopicData, tokens: list[tuple[str, Any]],
                 allow_fallback: bool = True) -> tuple[np.ndarray, np.ndarray]:
        types = self._types[data.name]
        try:
            walker = _Walker(data, types)
            return walker.extract(data.type_name, tokens, np.zeros(data.count, np.int64),
                                  np.ones(data.count, dtype=bool))
        except _Unsupported:
            if not allow_fallback:
                raise
        return self._extract_slow(data, tokens)

    def _extract_slow(self, data: TopicData, tokens: list[tuple[str, Any]]
                      ) -> tuple[np.ndarray, np.ndarray]:
        """Per-message decoding with rosbags, for paths the vectorised walk cannot do."""
        store = self._store()
        out: list[Any] = []
        valid = np.ones(data.count, dtype=bool)
        for i in range(data.count):
            try:
                value: Any = store.deserialize_cdr(data.payload(i), data.type_name)
                for name, index in tokens:
                    value = getattr(value, name)
                    if index is not None:
                        value = value[index]
            except (IndexError, AttributeError) as err:
                if isinstance(err, AttributeError) and i == 0:
                    raise FieldPathError(f'{data.type_name} has no field path '
                                         f'{".".join(n for n, _ in tokens)!r}') from None
                value = None
                valid[i] = False
            except Exception:  # damaged payload
                value = None
                valid[i] = False
            out.append(value)
        try:
            return np.asarray(out), valid
        except ValueError:
            arr = np.empty(len(out), dtype=object)
            arr[:] = out
            return arr, valid

    def _name_groups(self, data: TopicData) -> tuple[list[list[str]], np.ndarray]:
        """Distinct ``name`` lists of a JointState topic and, per message, which one it has."""
        if data.count == 0:
            return [], np.zeros(0, dtype=np.int64)
        walker = _Walker(data, self._types[data.name])
        start, end, _valid = walker.region(data.type_name, 'name')
        length = end - start
        groups: list[list[str]] = []
        inverse = np.zeros(data.count, dtype=np.int64)
        for size in np.unique(length):
            members = np.nonzero(length == size)[0]
            idx = start[members][:, None] + np.arange(int(size), dtype=np.int64)
            np.clip(idx, 0, walker.last, out=idx)
            for row, selected in _distinct_rows(data.buffer[idx]):
                try:
                    names = _decode_string_list(row.tobytes())
                except struct.error:
                    names = []
                inverse[members[selected]] = len(groups)
                groups.append(names)
        return groups, inverse

    def _store(self) -> Any:
        if self._typestore is None:
            store = get_typestore(Stores.EMPTY)
            merged: dict[str, Any] = {}
            for types in self._types.values():
                merged.update(types)
            store.register(merged)
            self._typestore = store
        return self._typestore


def _distinct_rows(rows: np.ndarray) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """Distinct rows of a 2-D array and the row indices of each (few distinct rows: fast)."""
    remaining = np.arange(rows.shape[0])
    for _ in range(64):
        if remaining.shape[0] == 0:
            return
        key = rows[remaining[0]]
        same = np.all(rows[remaining] == key, axis=1)
        yield key, remaining[same]
        remaining = remaining[~same]
    if remaining.shape[0]:
        keys, which = np.unique(rows[remaining], axis=0, return_inverse=True)
        which = which.reshape(-1)
        for r, key in enumerate(keys):
            yield key, remaining[which == r]


def _with_missing(values: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Mark messages without a value: NaN for numbers, None for objects."""
    if values.dtype == object:
        out = values.copy()
        out[~valid] = None
        return out
    out = values.astype(np.float64)
    out[~valid] = np.nan
    return out


# --------------------------------------------------------------------------------------------
# reading the file
# --------------------------------------------------------------------------------------------
def _decompress(chunk: Chunk) -> bytes:
    if chunk.compression == 'zstd':
        import zstandard
        data = zstandard.ZstdDecompressor().decompress(
            chunk.data, max_output_size=chunk.uncompressed_size)
    elif chunk.compression == 'lz4':
        import lz4.frame
        data = lz4.frame.decompress(chunk.data)
    elif chunk.compression == '':
        data = bytes(chunk.data)
    else:
        raise ValueError(f'unsupported chunk compression {chunk.compression!r}')
    if len(data) != chunk.uncompressed_size:
        raise ValueError(f'chunk decompresses to {len(data)} bytes, expected '
                         f'{chunk.uncompressed_size}')
    if chunk.uncompressed_crc and zlib.crc32(data) != chunk.uncompressed_crc:
        raise ValueError('chunk CRC mismatch')
    return data


class _Scanner:
    def __init__(self, wanted: set[str] | None) -> None:
        self.wanted = wanted
        self.schemas: dict[int, Schema] = {}
        self.channels: dict[int, Channel] = {}
        self.builders: dict[int, _TopicBuilder] = {}
        self.metadata: dict[str, dict[str, str]] = {}
        self.problems: list[str] = []
        self.complete = False
        self.truncated = False

    def record(self, op: int, body: bytes) -> None:
        if op == _OP_SCHEMA:
            schema = Schema.read(ReadDataStream(io.BytesIO(body)))
            self.schemas.setdefault(schema.id, schema)
        elif op == _OP_CHANNEL:
            channel = Channel.read(ReadDataStream(io.BytesIO(body)))
            self.channels.setdefault(channel.id, channel)
        elif op == _OP_METADATA:
            meta = Metadata.read(ReadDataStream(io.BytesIO(body)))
            self.metadata.setdefault(meta.name, {}).update(meta.metadata)

    def chunk(self, data: bytes, where: str) -> None:
        """Split one decompressed chunk into per-channel message arrays."""
        per: dict[int, tuple[list[int], list[int], list[int], list[int], list[int]]] = {}
        pos, size = 0, len(data)
        unpack_rec, unpack_msg = _REC_HEAD.unpack_from, _MSG_HEAD.unpack_from
        while pos + 9 <= size:
            op, length = unpack_rec(data, pos)
            body = pos + 9
            if body + length > size:
                self.problems.append(f'{where}: record runs past the end of its chunk')
                break
            if op == _OP_MESSAGE:
                if length < _MSG_HEAD.size:
                    self.problems.append(f'{where}: malformed message record')
                    break
                channel, seq, log, pub = unpack_msg(data, body)
                lists = per.get(channel)
                if lists is None:
                    lists = per[channel] = ([], [], [], [], [])
                lists[0].append(body + _MSG_HEAD.size)
                lists[1].append(length - _MSG_HEAD.size)
                lists[2].append(log)
                lists[3].append(pub)
                lists[4].append(seq)
            elif op in (_OP_SCHEMA, _OP_CHANNEL):
                self.record(op, data[body:body + length])
            pos = body + length
        if not per:
            return
        array = np.frombuffer(data, dtype=np.uint8)
        for channel, lists in per.items():
            if not self._want(channel):
                continue
            builder = self.builders.get(channel)
            if builder is None:
                builder = self.builders[channel] = _TopicBuilder()
            builder.add(array, *lists)

    def _want(self, channel_id: int) -> bool:
        channel = self.channels.get(channel_id)
        if channel is None:
            self.problems.append(f'messages of unknown channel {channel_id} skipped')
            return False
        return self.wanted is None or channel.topic in self.wanted or \
            channel.topic.lstrip('/') in self.wanted

    def scan(self, fh: io.BufferedReader, file_size: int) -> None:
        if fh.read(len(_MAGIC)) != _MAGIC:
            raise McapFormatError('not an MCAP file (bad magic at the start)')
        while True:
            start = fh.tell()
            head = fh.read(9)
            if not head:
                self.truncated = True
                self.problems.append(f'file ends at byte {start} without a footer')
                return
            if len(head) < 9:
                self.truncated = True
                self.problems.append(f'partial record header at byte {start}')
                return
            op, length = _REC_HEAD.unpack(head)
            if start + 9 + length > file_size:
                self.truncated = True
                self.problems.append(
                    f'record (opcode {op:#x}) at byte {start} is cut off: {length} bytes '
                    f'announced, {file_size - start - 9} present (unfinished chunk lost)')
                return
            if op == _OP_FOOTER:
                self.complete = True
                return
            if op == _OP_CHUNK:
                body = fh.read(length)
                try:
                    chunk = Chunk.read(ReadDataStream(io.BytesIO(body)))
                    data = _decompress(chunk)
                except Exception as err:  # damaged chunk: skip it, keep going
                    self.problems.append(f'chunk at byte {start} unreadable ({err}); skipped')
                    continue
                self.chunk(data, f'chunk at byte {start}')
            elif op == _OP_MESSAGE:
                body = fh.read(length)
                self.chunk(head + body, f'message at byte {start}')
            elif op in (_OP_SCHEMA, _OP_CHANNEL, _OP_METADATA):
                try:
                    self.record(op, fh.read(length))
                except Exception as err:
                    self.problems.append(f'record at byte {start} unreadable ({err})')
            else:  # header, indexes, attachments, data end, summary: not needed
                fh.seek(length, io.SEEK_CUR)


def read_run(path: str | os.PathLike[str], topics: Iterable[str] | None = None,
             allow_empty: bool = False) -> Run:
    """Read an MCAP run.

    :param topics: only keep these topics (full names or names without the leading ``/``);
        ``None`` keeps all.
    :param allow_empty: return a run without messages instead of raising
        :class:`EmptyRunError`.

    A file without footer (recorder killed) or with damaged chunks is read as far as possible;
    then ``Run.truncated`` is true, ``Run.problems`` says what was lost and a
    :class:`RunTruncatedWarning` is issued.
    """
    path = Path(path)
    wanted = None if topics is None else {str(t) for t in topics}
    scanner = _Scanner(wanted)
    with open(path, 'rb') as fh:
        size = os.fstat(fh.fileno()).st_size
        if size < len(_MAGIC):
            raise McapFormatError(f'{path} is not an MCAP file ({size} bytes)')
        scanner.scan(fh, size)

    if scanner.truncated or scanner.problems:
        warnings.warn(f'{path}: ' + '; '.join(scanner.problems) + ' -- read what was readable',
                      RunTruncatedWarning, stacklevel=2)
    run = build_run(scanner, scanner.builders, path, wanted)
    topic_types = run.topics
    if wanted is not None:
        missing = sorted(t for t in wanted
                         if t not in topic_types and '/' + t.lstrip('/') not in topic_types)
        if missing:
            raise TopicNotFoundError(
                f'topics {missing} are not in {path}; recorded: '
                f'{", ".join(sorted(c.topic for c in scanner.channels.values())) or "none"}')
    if run.message_count() == 0 and not allow_empty:
        why = (' (the recorder was probably killed before its first chunk was complete)'
               if run.truncated else '')
        raise EmptyRunError(f'{path} contains no messages{why}; topics: '
                            f'{", ".join(sorted(topic_types)) or "none"}')
    return run


def build_run(scanner: _Scanner, builders: dict[int, _TopicBuilder], path: Path,
              wanted: set[str] | None, *, report_problems: bool = True,
              parse_types: Any = get_types_from_msg) -> Run:
    """The :class:`Run` of scanned messages: channels -> schemas -> per-topic data.

    Shared by :func:`read_run` and the windowed reader of :mod:`csea_ros.analysis.stream`
    (which passes ``report_problems=False`` so a skipped topic is reported once, and a cached
    ``parse_types``).
    """
    types_by_topic: dict[str, dict[str, Any]] = {}
    topic_types: dict[str, str] = {}
    data: dict[str, TopicData] = {}
    for cid, channel in scanner.channels.items():
        if wanted is not None and channel.topic not in wanted and \
                channel.topic.lstrip('/') not in wanted:
            continue
        schema = scanner.schemas.get(channel.schema_id)
        if schema is None or schema.encoding != 'ros2msg' or channel.message_encoding != 'cdr':
            if report_problems:
                scanner.problems.append(f'topic {channel.topic}: not ros2msg/cdr, skipped')
            continue
        text = schema.data.decode('utf-8', errors='replace')
        try:
            types_by_topic[channel.topic] = parse_types(text, schema.name)
        except Exception as err:
            if report_problems:
                scanner.problems.append(
                    f'topic {channel.topic}: schema unreadable ({err}), skipped')
            continue
        topic_types[channel.topic] = schema.name
        data[channel.topic] = builders.get(cid, _TopicBuilder()).build(channel.topic,
                                                                      schema.name, text)
    return Run(path=path, topics=topic_types, metadata=dict(scanner.metadata.get('csea_run', {})),
               metadata_records=scanner.metadata, data=data, complete=scanner.complete,
               truncated=scanner.truncated, problems=scanner.problems, _types=types_by_topic)
