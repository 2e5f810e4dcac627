"""ros2msg schema text built from installed .msg files."""
from __future__ import annotations

from pathlib import Path

import pytest
from mcap.records import Schema
from mcap_ros2.decoder import DecoderFactory
from rosbags.typesys.msg import get_types_from_msg

from csea_ros.recording.schemas import (
    SEPARATOR,
    UnknownMessageTypeError,
    find_msg_file,
    message_definition,
    message_dependencies,
    normalize_type_name,
)


def _sections(text: str) -> list[str]:
    """'MSG:' names of the dependency sections, in order."""
    parts = text.split(SEPARATOR + '\n')
    return [p.splitlines()[0] for p in parts[1:]]


def test_joint_state_schema_has_root_then_all_dependencies() -> None:
    text = message_definition('sensor_msgs/msg/JointState')
    root = find_msg_file('sensor_msgs/msg/JointState').read_text()
    assert text.startswith(root)
    assert _sections(text) == ['MSG: std_msgs/Header', 'MSG: builtin_interfaces/Time']
    assert 'int32 sec' in text.split('MSG: builtin_interfaces/Time\n')[1]
    assert message_dependencies('sensor_msgs/JointState') == [
        'std_msgs/msg/Header', 'builtin_interfaces/msg/Time']


def test_package_relative_types_resolve_recursively() -> None:
    deps = message_dependencies('diagnostic_msgs/msg/DiagnosticArray')
    assert set(deps) == {'std_msgs/msg/Header', 'builtin_interfaces/msg/Time',
                         'diagnostic_msgs/msg/DiagnosticStatus', 'diagnostic_msgs/msg/KeyValue'}


def test_no_dependencies_gives_the_file_alone() -> None:
    text = message_definition('std_msgs/msg/Bool')
    assert SEPARATOR not in text and 'bool data' in text


@pytest.mark.parametrize('type_name', [
    'sensor_msgs/msg/JointState', 'sensor_msgs/msg/Imu', 'diagnostic_msgs/msg/DiagnosticArray',
    'std_msgs/msg/Bool', 'rosgraph_msgs/msg/Clock'])
def test_both_readers_parse_the_schema(type_name: str) -> None:
    text = message_definition(type_name)
    types = get_types_from_msg(text, type_name)          # rosbags
    assert type_name in types
    for dep in message_dependencies(type_name):
        assert dep in types
    schema = Schema(id=1, name=type_name, encoding='ros2msg', data=text.encode())
    assert DecoderFactory().decoder_for('cdr', schema) is not None   # mcap_ros2


def test_custom_package_with_header_alias_and_relative_names(tmp_path: Path) -> None:
    msg_dir = tmp_path / 'share' / 'fake_msgs' / 'msg'
    msg_dir.mkdir(parents=True)
    (msg_dir / 'Outer.msg').write_text(
        '# comment with a # inside\nHeader header\nInner[] inners  # relative\n'
        'Inner[3] fixed\nstring<=8 short_name\nuint8 MODE_A=1\n')
    (msg_dir / 'Inner.msg').write_text('builtin_interfaces/Duration d\nfloat64 x\n')
    text = message_definition('fake_msgs/msg/Outer', search_paths=[tmp_path])
    assert _sections(text) == ['MSG: std_msgs/Header', 'MSG: fake_msgs/Inner',
                               'MSG: builtin_interfaces/Time', 'MSG: builtin_interfaces/Duration']
    types = get_types_from_msg(text, 'fake_msgs/msg/Outer')
    assert 'fake_msgs/msg/Inner' in types and 'builtin_interfaces/msg/Duration' in types


def test_unknown_types_give_clear_errors(tmp_path: Path) -> None:
    with pytest.raises(UnknownMessageTypeError, match='nope_msgs/msg/Nope.*not found'):
        message_definition('nope_msgs/msg/Nope')
    with pytest.raises(UnknownMessageTypeError, match='has no msg/NoSuch.msg'):
        message_definition('std_msgs/msg/NoSuch')
    with pytest.raises(UnknownMessageTypeError, match='malformed'):
        normalize_type_name('JointState')
    msg_dir = tmp_path / 'share' / 'broken_msgs' / 'msg'
    msg_dir.mkdir(parents=True)
    (msg_dir / 'A.msg').write_text('Missing m\n')
    with pytest.raises(UnknownMessageTypeError, match='dependency broken_msgs/msg/Missing'):
        message_definition('broken_msgs/msg/A', search_paths=[tmp_path])


def test_custom_csea_msgs_when_installed() -> None:
    try:
        find_msg_file('csea_msgs/msg/GaitPhase')
    except UnknownMessageTypeError:
        pytest.skip('csea_msgs not built into this prefix yet')
    text = message_definition('csea_msgs/msg/GaitPhase')
    assert 'csea_msgs/msg/GaitPhase' in get_types_from_msg(text, 'csea_msgs/msg/GaitPhase')
