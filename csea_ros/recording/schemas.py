"""MCAP ``ros2msg`` schema text from installed ``.msg`` files (no rclpy needed).

A ROS 2 message package installs its definitions as ``<prefix>/share/<pkg>/msg/<Type>.msg``.
The schema that rosbag2, Foxglove, ``mcap_ros2`` and ``rosbags`` expect for a channel of type
``pkg/msg/Type`` is the root definition followed by the definition of every message type it uses,
directly or indirectly, each one introduced by a separator line of 80 ``=`` and a line
``MSG: dep_pkg/DepType``::

    <text of pkg/msg/Type.msg>
    ================================================================================
    MSG: std_msgs/Header
    <text of std_msgs/msg/Header.msg>
    ================================================================================
    MSG: builtin_interfaces/Time
    ...

Prefixes searched, in order: the ``search_paths`` argument, every entry of
``AMENT_PREFIX_PATH`` and the running interpreter's prefix (the venv on a machine without ROS).
"""
from __future__ import annotations

import os
import re
import sys
from collections.abc import Iterable, Sequence
from functools import lru_cache
from pathlib import Path

__all__ = [
    'SEPARATOR',
    'UnknownMessageTypeError',
    'find_msg_file',
    'message_definition',
    'message_dependencies',
    'normalize_type_name',
    'search_prefixes',
    'split_type_name',
]

SEPARATOR = '=' * 80

PRIMITIVE_TYPES = frozenset({
    'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16',
    'int32', 'uint32', 'int64', 'uint64', 'string', 'wstring',
})
# ROS 1 spellings still accepted in .msg files; they refer to these ROS 2 messages.
_ALIASES = {
    'Header': ('std_msgs', 'Header'),
    'time': ('builtin_interfaces', 'Time'),
    'duration': ('builtin_interfaces', 'Duration'),
}
_NAME_RE = re.compile(r'^[A-Za-z][A-Za-z0-9_]*$')
# A field's type token: base type, optional string bound, optional array suffix.
_TYPE_TOKEN_RE = re.compile(
    r'^(?P<base>[A-Za-z][A-Za-z0-9_]*(?:/[A-Za-z][A-Za-z0-9_]*){0,2})'
    r'(?:<=\d+)?(?:\[(?:<=)?\d*\])?$')


class UnknownMessageTypeError(LookupError):
    """A message type name is malformed or no ``.msg`` file for it is installed."""

    def __str__(self) -> str:  # LookupError would quote the message
        return str(self.args[0]) if self.args else ''


def split_type_name(type_name: str) -> tuple[str, str]:
    """``'pkg/msg/Type'`` or ``'pkg/Type'`` -> ``('pkg', 'Type')``."""
    if not isinstance(type_name, str):
        raise UnknownMessageTypeError(
            f'message type name must be a string, got {type(type_name).__name__}')
    parts = type_name.strip().split('/')
    if len(parts) == 3 and parts[1] == 'msg':
        parts = [parts[0], parts[2]]
    if len(parts) != 2 or not all(_NAME_RE.match(p) for p in parts):
        raise UnknownMessageTypeError(
            f'malformed message type name {type_name!r}: expected "pkg/msg/Type" '
            '(e.g. "sensor_msgs/msg/JointState")')
    return parts[0], parts[1]


def normalize_type_name(type_name: str) -> str:
    """Canonical ROS 2 name ``pkg/msg/Type`` (the MCAP schema name)."""
    pkg, name = split_type_name(type_name)
    return f'{pkg}/msg/{name}'


def search_prefixes(search_paths: Iterable[str | os.PathLike[str]] | None = None) -> list[Path]:
    """Install prefixes searched for ``share/<pkg>/msg/<Type>.msg``, without duplicates."""
    candidates: list[Path] = [Path(p) for p in (search_paths or ())]
    candidates += [Path(p) for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep)
                   if p]
    candidates.append(Path(sys.prefix))
    out: list[Path] = []
    for path in candidates:
        if path not in out:
            out.append(path)
    return out


def find_msg_file(type_name: str,
                  search_paths: Iterable[str | os.PathLike[str]] | None = None) -> Path:
    """Path of the installed ``.msg`` file of ``type_name``; clear error if there is none."""
    pkg, name = split_type_name(type_name)
    prefixes = search_prefixes(search_paths)
    for prefix in prefixes:
        candidate = prefix / 'share' / pkg / 'msg' / f'{name}.msg'
        if candidate.is_file():
            return candidate
    known = [p for p in prefixes if (p / 'share' / pkg).is_dir()]
    hint = (f'package {pkg!r} is installed in {known[0]} but has no msg/{name}.msg'
            if known else f'package {pkg!r} was not found (is it built and sourced?)')
    raise UnknownMessageTypeError(
        f'unknown message type {pkg}/msg/{name}: {hint}; searched '
        f'{", ".join(str(p) for p in prefixes)} (AMENT_PREFIX_PATH and the Python prefix)')


def _field_types(text: str, own_pkg: str) -> list[tuple[str, str]]:
    """Message types (pkg, Type) that the fields of one ``.msg`` text refer to, in order."""
    out: list[tuple[str, str]] = []
    for raw_line in text.splitlines():
        line = raw_line.split('#', 1)[0].strip()
        if not line:
            continue
        token = line.split()[0]
        match = _TYPE_TOKEN_RE.match(token)
        if match is None:
            raise UnknownMessageTypeError(
                f'cannot parse field line {raw_line.strip()!r} of a {own_pkg} message')
        base = match.group('base')
        if base in PRIMITIVE_TYPES:
            continue
        if base in _ALIASES:
            ref = _ALIASES[base]
        elif '/' in base:
            ref = split_type_name(base)
        else:
            ref = (own_pkg, base)
        if ref not in out:
            out.append(ref)
    return out


def _read_text(path: Path) -> str:
    text = path.read_text(encoding='utf-8')
    return text if text.endswith('\n') else text + '\n'


@lru_cache(maxsize=256)
def _definition_cached(type_name: str, prefixes: tuple[Path, ...]) -> tuple[str, tuple[str, ...]]:
    pkg, name = split_type_name(type_name)
    root_text = _read_text(find_msg_file(type_name, prefixes))
    deps: list[tuple[str, str]] = []
    texts: dict[tuple[str, str], str] = {}
    queue = [(ref, (pkg, name)) for ref in _field_types(root_text, pkg)]
    while queue:  # breadth first: order of first use
        ref, used_by = queue.pop(0)
        if ref in texts or ref == (pkg, name):
            continue
        try:
            text = _read_text(find_msg_file(f'{ref[0]}/{ref[1]}', prefixes))
        except UnknownMessageTypeError as err:
            raise UnknownMessageTypeError(
                f'{pkg}/msg/{name}: dependency {ref[0]}/msg/{ref[1]} (used by '
                f'{used_by[0]}/msg/{used_by[1]}) cannot be resolved: {err}') from None
        texts[ref] = text
        deps.append(ref)
        queue += [(sub, ref) for sub in _field_types(text, ref[0])]
    parts = [root_text]
    parts += [f'{SEPARATOR}\nMSG: {dpkg}/{dname}\n{texts[(dpkg, dname)]}' for dpkg, dname in deps]
    return ''.join(parts), tuple(f'{dpkg}/msg/{dname}' for dpkg, dname in deps)


def message_definition(type_name: str,
                       search_paths: Sequence[str | os.PathLike[str]] | None = None) -> str:
    """The ``ros2msg`` schema text of ``type_name`` (root definition plus all dependencies)."""
    return _definition_cached(normalize_type_name(type_name),
                              tuple(search_prefixes(search_paths)))[0]


def message_dependencies(type_name: str,
                         search_paths: Sequence[str | os.PathLike[str]] | None = None
                         ) -> list[str]:
    """Names (``pkg/msg/Type``) of every message type ``type_name`` depends on."""
    return list(_definition_cached(normalize_type_name(type_name),
                                   tuple(search_prefixes(search_paths)))[1])
