"""McapRecorder without ROS: layout, validation, metadata, crash safety of a killed writer."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from mcap.exceptions import EndOfFile
from mcap.reader import NonSeekingReader, make_reader
from mcap_ros2._dynamic import serialize_dynamic
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader

from csea_ros.analysis.bag import read_run
from csea_ros.recording.mcap_recorder import METADATA_NAME, McapRecorder, RecorderError
from csea_ros.recording.recover import recover
from csea_ros.recording.schemas import message_definition

REPO = Path(__file__).resolve().parents[2]
JS = 'sensor_msgs/msg/JointState'


def _js_encoder():
    return serialize_dynamic(JS, message_definition(JS))[JS]


def _js(i: int) -> dict:
    return {'header': {'stamp': {'sec': i, 'nanosec': 7}, 'frame_id': 'f' * (i % 3)},
            'name': ['knee', 'actuator'], 'position': [0.5 * i, -1.0 * i],
            'velocity': [1.0, 2.0], 'effort': [3.0, float(i)]}


def test_roundtrip_with_independent_readers(tmp_path: Path) -> None:
    path = tmp_path / 'run.mcap'
    enc = _js_encoder()
    meta = {'scenario': 'thesis_sim', 'seed': '42', 'git_revision': 'abc123'}
    with McapRecorder(path, meta, chunk_size=4096, compression='lz4') as rec:
        rec.add_topic('/joint_states', JS)
        rec.add_topic('/estop', 'std_msgs/msg/Bool')
        for i in range(300):
            rec.write('/joint_states', enc(_js(i)), 1_000 + 10 * i, 500 + 10 * i)
            if i % 10 == 0:
                rec.write('/estop', b'\x00\x01\x00\x00\x01\x00\x00\x00', 1_001 + 10 * i)
        assert rec.message_counts == {'/joint_states': 300, '/estop': 30}
    rec.close()  # idempotent

    with open(path, 'rb') as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics.message_count == 330
        assert summary.statistics.chunk_count > 5
        assert reader.get_header().profile == 'ros2'
        assert [m.name for m in reader.iter_metadata()] == [METADATA_NAME]
        fh.seek(0)
        assert list(make_reader(fh).iter_metadata())[0].metadata == meta
        schemas = {s.name: s for s in summary.schemas.values()}
        assert schemas[JS].encoding == 'ros2msg'
        assert schemas[JS].data.decode() == message_definition(JS)
        assert {c.message_encoding for c in summary.channels.values()} == {'cdr'}

    with open(path, 'rb') as fh:
        msgs = list(make_reader(fh, decoder_factories=[DecoderFactory()])
                    .iter_decoded_messages(topics=['/joint_states']))
    assert [m.message.sequence for m in msgs] == list(range(300))
    assert [m.message.log_time for m in msgs] == [1_000 + 10 * i for i in range(300)]
    assert [m.message.publish_time for m in msgs] == [500 + 10 * i for i in range(300)]
    assert msgs[7].decoded_message.position == [3.5, -7.0]
    with AnyReader([path]) as ar:
        counts = {c.topic: c.msgcount for c in ar.connections}
        assert counts == {'/joint_states': 300, '/estop': 30}
        for conn, _t, raw in ar.messages(connections=[c for c in ar.connections
                                                     if c.topic == '/estop']):
            assert ar.deserialize(raw, conn.msgtype).data is True
    run = read_run(path)
    assert run.complete and not run.truncated and run.metadata == meta


def test_input_validation(tmp_path: Path) -> None:
    path = tmp_path / 'v.mcap'
    with pytest.raises(RecorderError, match='compression'):
        McapRecorder(path, {}, compression='gzip')
    with pytest.raises(RecorderError, match='chunk_size'):
        McapRecorder(path, {}, chunk_size=0)
    with pytest.raises(RecorderError, match='str to str'):
        McapRecorder(path, {'seed': 3})  # type: ignore[dict-item]
    assert not path.exists()
    rec = McapRecorder(path, {})
    rec.add_topic('/estop', 'std_msgs/msg/Bool')
    ok = b'\x00\x01\x00\x00\x01\x00\x00\x00'
    with pytest.raises(RecorderError, match='unknown topic'):
        rec.write('/nope', ok, 1)
    with pytest.raises(RecorderError, match='must be bytes'):
        rec.write('/estop', 'text', 1)  # type: ignore[arg-type]
    with pytest.raises(RecorderError, match='log_time_ns must be in'):
        rec.write('/estop', ok, -1)
    with pytest.raises(RecorderError, match='must be an int'):
        rec.write('/estop', ok, 1.5)  # type: ignore[arg-type]
    with pytest.raises(RecorderError, match='already registered'):
        rec.add_topic('/estop', 'std_msgs/msg/Int32')
    rec.write('/estop', ok, 20)
    rec.write('/estop', ok, 10)          # non-monotonic is fine
    rec.close()
    with pytest.raises(RecorderError, match='closed'):
        rec.write('/estop', ok, 30)
    with pytest.raises(RecorderError, match='exists'):
        McapRecorder(path, {})
    assert read_run(path).message_count('/estop') == 2


_KILLED_WRITER = '''
import os, sys, time
from csea_ros.recording.mcap_recorder import McapRecorder
rec = McapRecorder(sys.argv[1], {"seed": "1"}, chunk_size=int(sys.argv[2]),
                   max_chunk_interval_s=float(sys.argv[3]))
rec.add_topic("/estop", "std_msgs/msg/Bool")
for i in range(int(sys.argv[4])):
    rec.write("/estop", b"\\x00\\x01\\x00\\x00" + bytes([i % 2]) + b"\\x00\\x00\\x00", 1000 + i)
print("done", flush=True)
while True:          # like the node's main loop: idle, ticking, until killed
    rec.tick()
    time.sleep(0.01)
'''


@pytest.mark.parametrize('chunk_size,interval', [(2048, 0.0), (10_000_000, 0.05)])
def test_sigkill_leaves_file_readable_up_to_last_chunk(tmp_path: Path, chunk_size: int,
                                                       interval: float) -> None:
    path = tmp_path / 'killed.mcap'
    env = dict(os.environ, PYTHONPATH=str(REPO))
    total = 4000
    proc = subprocess.Popen([sys.executable, '-c', _KILLED_WRITER, str(path), str(chunk_size),
                             str(interval), str(total)], stdout=subprocess.PIPE, text=True,
                            env=env, cwd=REPO)
    try:
        line = proc.stdout.readline()   # type: ignore[union-attr]  # bounded: writer is fast
        assert line.strip() == 'done', 'writer did not finish its messages'
        time.sleep(0.3)                 # > max_chunk_interval_s: the time bound has fired
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=10)
    assert proc.returncode == -signal.SIGKILL

    # Independent: mcap's sequential reader (no summary), stopped by the cut-off end.
    seen = 0
    with open(path, 'rb') as fh:
        with pytest.raises(EndOfFile):
            for _schema, _channel, message in NonSeekingReader(fh).iter_messages(
                    log_time_order=False):
                assert message.sequence == seen   # complete chunks: no holes
                seen += 1
    if interval > 0:   # time bound: everything written before the idle period is there
        assert seen == total
    else:              # size bound: at most the open chunk (< 2048 B / 39 B per message) lost
        assert total - 2048 // 39 - 1 <= seen < total
    with pytest.warns(UserWarning, match='without a footer|cut off'):
        run = read_run(path)
    assert run.truncated and not run.complete
    assert run.message_count('/estop') == seen
    assert run.metadata == {'seed': '1'}
    # rosbags needs a footer: after recover() it reads exactly the same messages
    fixed = tmp_path / 'fixed.mcap'
    report = recover(path, fixed)
    assert report.messages == seen and not report.complete
    with AnyReader([fixed]) as ar:
        assert sum(1 for _ in ar.messages()) == seen
