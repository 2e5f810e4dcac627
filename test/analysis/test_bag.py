"""csea_ros.analysis.bag against files written by an independent writer (mcap_ros2)."""
from __future__ import annotations

import time
import warnings
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2._dynamic import serialize_dynamic
from mcap_ros2.writer import Writer as Ros2Writer

from csea_ros.analysis.bag import (
    EmptyRunError,
    FieldPathError,
    McapFormatError,
    RunTruncatedWarning,
    TopicNotFoundError,
    read_run,
)
from csea_ros.recording.mcap_recorder import McapRecorder
from csea_ros.recording.schemas import message_definition

JS, IMU, DIAG = 'sensor_msgs/msg/JointState', 'sensor_msgs/msg/Imu', \
    'diagnostic_msgs/msg/DiagnosticArray'


def _js(i: int) -> dict:
    names = ['knee', 'actuator'] if i % 4 else ['actuator', 'knee', 'hip']  # order varies
    pos = {'knee': 0.01 * i, 'actuator': -0.02 * i, 'hip': 9.0}
    return {'header': {'stamp': {'sec': i, 'nanosec': 5 * i}, 'frame_id': 'x' * (i % 5)},
            'name': names, 'position': [pos[n] for n in names],
            'velocity': [] if i % 3 == 0 else [float(i)] * len(names),
            'effort': [1.0] * len(names)}


def _imu(i: int) -> dict:
    return {'header': {'stamp': {'sec': 1, 'nanosec': i}, 'frame_id': 'imu' * (i % 3)},
            'orientation': {'x': 0.0, 'y': 0.0, 'z': 0.1 * i, 'w': 1.0},
            'orientation_covariance': [float(k + i) for k in range(9)],
            'angular_velocity': {'x': float(i), 'y': 2.0, 'z': 3.0},
            'angular_velocity_covariance': [0.0] * 9,
            'linear_acceleration': {'x': 0.0, 'y': 0.0, 'z': -9.81},
            'linear_acceleration_covariance': [0.0] * 9}


def _diag(i: int) -> dict:
    return {'header': {'stamp': {'sec': i, 'nanosec': 0}, 'frame_id': ''},
            'status': [{'level': i % 3, 'name': f'dev{k}', 'message': 'ok' * k,
                        'hardware_id': 'h', 'values': [{'key': 'a', 'value': str(i)}] * k}
                       for k in range(1 + i % 2)]}


@pytest.fixture
def ros2_file(tmp_path: Path) -> Path:
    """A run written by mcap_ros2 (independent encoder and writer)."""
    path = tmp_path / 'indep.mcap'
    with open(path, 'wb') as fh:
        writer = Ros2Writer(fh, chunk_size=4096)
        schemas = {t: writer.register_msgdef(t, message_definition(t)) for t in (JS, IMU, DIAG)}
        for i in range(200):
            writer.write_message('/knee/joint_states', schemas[JS], _js(i), log_time=10 * i)
            writer.write_message('/imu', schemas[IMU], _imu(i), log_time=10 * i + 1)
            if i % 20 == 0:
                writer.write_message('/diagnostics', schemas[DIAG], _diag(i), log_time=10 * i)
        writer._writer.add_metadata('csea_run', {'scenario': 'indep', 'seed': '3'})
        writer.finish()
    return path


def test_series_match_the_written_values(ros2_file: Path) -> None:
    run = read_run(ros2_file)
    assert run.complete and not run.truncated and run.problems == []
    assert run.topics == {'/knee/joint_states': JS, '/imu': IMU, '/diagnostics': DIAG}
    assert run.message_counts == {'/knee/joint_states': 200, '/imu': 200, '/diagnostics': 10}
    assert run.metadata == {'scenario': 'indep', 'seed': '3'}
    msgs = [_js(i) for i in range(200)]
    t, v = run.series('joint_states', 'position[0]')        # unique suffix match
    assert list(t) == [10 * i for i in range(200)]
    assert list(v) == [m['position'][0] for m in msgs]
    _, stamp = run.series('/knee/joint_states', 'header.stamp')
    assert stamp.dtype == np.int64 and list(stamp) == [i * 10**9 + 5 * i for i in range(200)]
    _, frame = run.series('joint_states', 'header.frame_id')
    assert list(frame) == [m['header']['frame_id'] for m in msgs]
    _, last = run.series('joint_states', 'position[-1]')
    assert list(last) == [m['position'][-1] for m in msgs]
    _, vel = run.series('joint_states', 'velocity[1]')       # empty in some: NaN
    want = [m['velocity'][1] if m['velocity'] else np.nan for m in msgs]
    np.testing.assert_array_equal(vel, want)
    _, name2 = run.series('joint_states', 'name[2]')
    assert list(name2) == [m['name'][2] if len(m['name']) > 2 else None for m in msgs]
    # float64 after strings of varying length: alignment
    _, cov = run.series('imu', 'orientation_covariance')
    assert cov.shape == (200, 9) and cov[17, 3] == 20.0
    _, oz = run.series('imu', 'orientation.z')
    np.testing.assert_allclose(oz, [0.1 * i for i in range(200)])
    _, az = run.series('imu', 'linear_acceleration.z')
    assert np.all(az == -9.81)
    # nested sequences of messages
    _, level = run.series('/diagnostics', 'status[0].level')
    assert list(level) == [(20 * k) % 3 for k in range(10)]
    _, val = run.series('/diagnostics', 'status[1].values[0].value')
    assert list(val) == [str(20 * k) if (20 * k) % 2 else None for k in range(10)]


def test_joint_by_name_follows_changing_order(ros2_file: Path) -> None:
    run = read_run(ros2_file)
    assert run.joint_names('joint_states') == ['actuator', 'knee', 'hip']
    _, knee = run.joint('knee', 'position')
    np.testing.assert_allclose(knee, [0.01 * i for i in range(200)])
    _, hip = run.joint('hip')
    assert np.all(hip[::4] == 9.0) and np.all(np.isnan(np.delete(hip, np.s_[::4])))
    with pytest.raises(TopicNotFoundError, match="joint 'ankle'.*knee"):
        run.joint('ankle')


def test_messages_decode_and_slow_path_agree(ros2_file: Path) -> None:
    run = read_run(ros2_file, topics=['imu'])
    assert list(run.topics) == ['/imu']
    first = next(run.messages('imu'))
    assert first[0] == 1 and first[1].linear_acceleration.z == -9.81
    tokens = [('angular_velocity', None), ('x', None)]
    slow, valid = run._extract_slow(run.topic('imu'), tokens)
    assert valid.all()
    np.testing.assert_array_equal(slow, run.series('imu', 'angular_velocity.x')[1])


def test_clear_errors(ros2_file: Path, tmp_path: Path) -> None:
    run = read_run(ros2_file)
    with pytest.raises(KeyError, match="'estop' is not in .*recorded topics: /diagnostics"):
        run.series('estop', 'data')
    with pytest.raises(FieldPathError, match="no field 'pos'.*position"):
        run.series('joint_states', 'pos[0]')
    with pytest.raises(FieldPathError, match='different length'):
        run.series('joint_states', 'position')
    with pytest.raises(FieldPathError, match='is a message'):
        run.series('imu', 'orientation')
    with pytest.raises(FieldPathError, match='cannot parse'):
        run.series('imu', 'orientation..x')
    with pytest.raises(TopicNotFoundError, match='not in'):
        read_run(ros2_file, topics=['/nope'])
    empty = tmp_path / 'empty.mcap'
    with McapRecorder(empty, {'scenario': 'e'}) as rec:
        rec.add_topic('/estop', 'std_msgs/msg/Bool')
    with pytest.raises(EmptyRunError, match='no messages.*estop'):
        read_run(empty)
    assert read_run(empty, allow_empty=True).series('estop', 'data')[1].shape == (0,)
    junk = tmp_path / 'junk.mcap'
    junk.write_bytes(b'not an mcap file at all')
    with pytest.raises(McapFormatError):
        read_run(junk)


def _recorded(tmp_path: Path, n: int = 2000) -> tuple[Path, int]:
    enc = serialize_dynamic(JS, message_definition(JS))[JS]
    path = tmp_path / 'rec.mcap'
    with McapRecorder(path, {'seed': '9'}, chunk_size=8192) as rec:
        rec.add_topic('/joint_states', JS)
        for i in range(n):
            rec.write('/joint_states', enc(_js(i)), 1000 + i)
    return path, n


def test_truncated_file_reads_complete_chunks_and_warns(tmp_path: Path) -> None:
    path, n = _recorded(tmp_path)
    full = path.read_bytes()
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(full[:len(full) // 2])
    with pytest.warns(RunTruncatedWarning, match='cut off'):
        run = read_run(cut)
    assert run.truncated and not run.complete and run.metadata == {'seed': '9'}
    count = run.message_count('joint_states')
    assert 0 < count < n
    _, q = run.series('joint_states', 'position[0]')
    assert list(q) == [_js(i)['position'][0] for i in range(count)]   # a clean prefix


def test_corrupted_chunk_is_skipped_and_reported(tmp_path: Path) -> None:
    path, n = _recorded(tmp_path)
    with open(path, 'rb') as fh:
        summary = make_reader(fh).get_summary()
    assert summary is not None and len(summary.chunk_indexes) > 3
    second = summary.chunk_indexes[1]
    data = bytearray(path.read_bytes())
    data[second.chunk_start_offset + second.chunk_length - 10] ^= 0xFF   # compressed data
    bad = tmp_path / 'bad.mcap'
    bad.write_bytes(bytes(data))
    with pytest.warns(RunTruncatedWarning, match='unreadable'):
        run = read_run(bad)
    assert any('unreadable' in p for p in run.problems)
    count = run.message_count('joint_states')
    assert 0 < count < n and not run.truncated and run.complete
    seq = run.topic('joint_states').sequence        # exactly one chunk's messages missing
    gap = np.nonzero(np.diff(seq.astype(np.int64)) != 1)[0]
    assert len(gap) == 1 and seq[0] == 0 and seq[-1] == n - 1


def test_large_run_is_decoded_vectorised(tmp_path: Path) -> None:
    enc = serialize_dynamic(JS, message_definition(JS))[JS]
    payloads = [enc(_js(i)) for i in range(50)]
    n = 100_000
    path = tmp_path / 'big.mcap'
    with McapRecorder(path, {}, chunk_size=1 << 20) as rec:
        rec.add_topic('/joint_states', JS)
        for i in range(n):
            rec.write('/joint_states', payloads[i % 50], i)
    start = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter('error')
        run = read_run(path)
    t, q = run.series('joint_states', 'position[0]')
    _, knee = run.joint('knee')
    elapsed = time.perf_counter() - start
    assert t.shape == q.shape == knee.shape == (n,)
    assert q[51] == _js(1)['position'][0]
    assert knee[n - 1] == _js((n - 1) % 50)['position'][_js((n - 1) % 50)['name'].index('knee')]
    assert elapsed < 10.0, f'{elapsed:.1f} s for {n} messages'
