"""The ``recorder`` node on a real (loopback-only) DDS graph.

In-process: publisher node + RecorderNode in one executor; the file is read back by rosbags and
by mcap_ros2 (independent of csea_ros.analysis) and compared message by message.
As a process: ``python -m csea_ros.nodes.recorder_node --ros-args ...`` stopped by SIGINT /
SIGTERM (valid file, exit 0), killed by SIGKILL (readable to its last chunk), and refused
configurations (exit 2, clear message, no file).
"""
from __future__ import annotations

import itertools
import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'   # before any DDS participant

import rclpy  # noqa: E402
from mcap.exceptions import EndOfFile  # noqa: E402
from mcap.reader import NonSeekingReader, make_reader  # noqa: E402
from mcap_ros2.decoder import DecoderFactory  # noqa: E402
from rclpy.context import Context  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from rosbags.highlevel import AnyReader  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Bool  # noqa: E402

from csea_ros.analysis.bag import read_run  # noqa: E402
from csea_ros.nodes.recorder_node import RecorderConfigError, RecorderNode  # noqa: E402
from csea_ros.recording.schemas import message_definition  # noqa: E402

pytestmark = pytest.mark.ros
REPO = Path(__file__).resolve().parents[2]
_ids = itertools.count()


def _domain_id() -> int:
    """A ROS_DOMAIN_ID per test, derived from the pid so parallel runs rarely meet (1..100)."""
    return 1 + (os.getpid() * 7 + next(_ids) * 13) % 100


def _joint_state(i: int) -> JointState:
    msg = JointState()
    msg.header.stamp.sec = 100 + i
    msg.header.stamp.nanosec = 1000 * i
    msg.header.frame_id = 'base' if i % 2 else ''
    msg.name = ['knee', 'actuator']
    msg.position = [0.001 * i, -0.002 * i]
    msg.velocity = [float(i), 1.0]
    msg.effort = [] if i % 5 == 0 else [0.5, float(-i)]
    return msg


@pytest.fixture
def ros_context() -> Iterator[Context]:
    ctx = Context()
    rclpy.init(context=ctx, domain_id=_domain_id())
    try:
        yield ctx
    finally:
        ctx.try_shutdown()


def _spin_until(executor: SingleThreadedExecutor, condition, timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return True
        executor.spin_once(timeout_sec=0.02)
    return condition()


def test_in_process_graph_recorded_and_read_back_by_two_readers(
        ros_context: Context, tmp_path: Path) -> None:
    out = tmp_path / 'graph.mcap'
    n = 120
    rec = RecorderNode(context=ros_context, parameter_overrides=[
        Parameter('topics', value=['joint_states', 'estop']),
        Parameter('types', value=['sensor_msgs/msg/JointState', 'std_msgs/msg/Bool']),
        Parameter('output_path', value=str(out)),
        Parameter('chunk_size', value=2048),
        Parameter('metadata_json', value=json.dumps({'scenario': 'unit', 'seed': 7})),
    ])
    pub_node = rclpy.create_node('fake_bridge', context=ros_context)
    qos = QoSProfile(depth=n, reliability=ReliabilityPolicy.RELIABLE)
    pub_js = pub_node.create_publisher(JointState, 'joint_states', qos)
    pub_b = pub_node.create_publisher(Bool, 'estop', qos)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(rec)
    executor.add_node(pub_node)
    try:
        assert _spin_until(executor, lambda: pub_js.get_subscription_count() > 0
                           and pub_b.get_subscription_count() > 0, 10.0), 'no DDS match'
        for i in range(n):
            pub_js.publish(_joint_state(i))
            if i % 3 == 0:
                pub_b.publish(Bool(data=i % 2 == 0))
            executor.spin_once(timeout_sec=0.0)
        expected = {'/joint_states': n, '/estop': len(range(0, n, 3))}
        assert _spin_until(executor, lambda: rec.recorder.message_counts == expected, 10.0), \
            rec.recorder.message_counts
    finally:
        rec.close()
        executor.shutdown()
        rec.destroy_node()
        pub_node.destroy_node()

    # rosbags
    with AnyReader([out]) as ar:
        conns = {c.topic: c for c in ar.connections}
        assert {t: c.msgtype for t, c in conns.items()} == {
            '/joint_states': 'sensor_msgs/msg/JointState', '/estop': 'std_msgs/msg/Bool'}
        assert {t: c.msgcount for t, c in conns.items()} == expected
        assert conns['/joint_states'].msgdef.data == message_definition(
            'sensor_msgs/msg/JointState')
        rb = [(t, ar.deserialize(raw, c.msgtype), raw)
              for c, t, raw in ar.messages(connections=[conns['/joint_states']])]
    # mcap_ros2
    with open(out, 'rb') as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        mr = list(reader.iter_decoded_messages(topics=['/joint_states']))
        fh.seek(0)
        meta = {m.name: m.metadata for m in make_reader(fh).iter_metadata()}['csea_run']
    assert meta['scenario'] == 'unit' and meta['seed'] == '7'
    assert json.loads(meta['recorder.topics'])['/estop'] == 'std_msgs/msg/Bool'
    assert len(rb) == len(mr) == n
    for i, ((t, a, raw), b) in enumerate(zip(rb, mr, strict=True)):
        want = _joint_state(i)
        assert t == b.message.log_time                       # same timestamps
        assert b.message.sequence == i
        assert raw == b.message.data                         # same bytes
        assert list(a.position) == list(b.decoded_message.position) == list(want.position)
        assert list(a.effort) == list(want.effort)
        assert a.header.frame_id == b.decoded_message.header.frame_id == want.header.frame_id
        assert a.header.stamp.sec == want.header.stamp.sec
    times = [t for t, _a, _r in rb]
    assert times == sorted(times) and abs(times[0] - time.time_ns()) < 60e9  # receive time

    run = read_run(out)     # and the analysis reader agrees with both
    t_ns, q = run.series('joint_states', 'position[1]')
    assert list(t_ns) == times and list(q) == [-0.002 * i for i in range(n)]
    assert list(run.series('estop', 'data')[1]) == [i % 2 == 0 for i in range(0, n, 3)]


def test_unknown_type_in_process_raises_before_creating_a_file(
        ros_context: Context, tmp_path: Path) -> None:
    out = tmp_path / 'none.mcap'
    with pytest.raises(RecorderConfigError, match='nope_msgs/msg/Nope'):
        RecorderNode(context=ros_context, parameter_overrides=[
            Parameter('topics', value=['a', 'b']),
            Parameter('types', value=['std_msgs/msg/Bool', 'nope_msgs/msg/Nope']),
            Parameter('output_path', value=str(out))])
    assert not out.exists()


# ---------------------------------------------------------------------------------------------
# as separate processes
# ---------------------------------------------------------------------------------------------
_PUBLISHER = '''
import sys, time, rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool
rclpy.init()
node = rclpy.create_node("fake_bridge")
qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
pj = node.create_publisher(JointState, "joint_states", qos)
pb = node.create_publisher(Bool, "estop", qos)
period, i, end = 1.0 / float(sys.argv[1]), 0, time.monotonic() + float(sys.argv[2])
while time.monotonic() < end:
    m = JointState(name=["knee", "actuator"], position=[float(i), -float(i)])
    pj.publish(m)
    pb.publish(Bool(data=bool(i % 2)))
    i += 1
    rclpy.spin_once(node, timeout_sec=period)
'''


def _env(domain: int) -> dict[str, str]:
    return dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
                ROS_DOMAIN_ID=str(domain), PYTHONPATH=str(REPO), PYTHONUNBUFFERED='1')


class _Procs:
    def __init__(self) -> None:
        self.procs: list[subprocess.Popen[str]] = []

    def start(self, args: list[str], env: dict[str, str]) -> subprocess.Popen[str]:
        proc = subprocess.Popen([sys.executable, *args], env=env, cwd=REPO, text=True,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        self.procs.append(proc)
        return proc

    def stop_all(self) -> None:
        for proc in self.procs:
            if proc.poll() is None:
                proc.kill()
            proc.communicate(timeout=10)


@pytest.fixture
def procs() -> Iterator[_Procs]:
    p = _Procs()
    try:
        yield p
    finally:
        p.stop_all()


def _recorder_args(out: Path, *params: str) -> list[str]:
    args = ['-m', 'csea_ros.nodes.recorder_node', '--ros-args',
            '-p', f'output_path:={out}']
    for p in params:
        args += ['-p', p]
    return args


def _wait_for_messages(path: Path, timeout: float) -> None:
    """Until the file holds at least one closed chunk (it grows past header + metadata)."""
    deadline = time.monotonic() + timeout
    base = None
    while time.monotonic() < deadline:
        if path.exists():
            size = path.stat().st_size
            base = size if base is None else base
            if size > base + 200:
                return
        time.sleep(0.05)
    raise AssertionError(f'{path} did not grow within {timeout} s')


@pytest.mark.fault
@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_process_stopped_by_signal_writes_a_valid_file(procs: _Procs, tmp_path: Path,
                                                       sig: signal.Signals) -> None:
    env = _env(_domain_id())
    out = tmp_path / 'run.mcap'
    procs.start(['-c', _PUBLISHER, '200', '30'], env)
    meta = json.dumps({'scenario': 'proc', 'parameters': {'k_s': 296.0}, 'git': 'deadbeef'})
    rec = procs.start(_recorder_args(out, 'topics:=[joint_states, estop]',
                                     'max_chunk_interval_s:=0.2', 'discovery_timeout_s:=10.0',
                                     f"metadata_json:='{meta}'"), env)
    _wait_for_messages(out, 20)
    time.sleep(0.5)
    rec.send_signal(sig)
    _stdout, stderr = rec.communicate(timeout=15)
    assert rec.returncode == 0, stderr
    assert 'closed' in stderr
    with open(out, 'rb') as fh:           # complete file: summary and footer present
        summary = make_reader(fh).get_summary()
    assert summary is not None and summary.statistics.message_count > 10
    with AnyReader([out]) as ar:
        counts = {c.topic: c.msgcount for c in ar.connections}
        msgs = [ar.deserialize(raw, c.msgtype) for c, _t, raw in
                ar.messages(connections=[c for c in ar.connections
                                         if c.topic == '/joint_states'])]
    assert set(counts) == {'/joint_states', '/estop'} and counts['/joint_states'] > 10
    pos = [m.position[0] for m in msgs]
    assert pos == [pos[0] + k for k in range(len(pos))]     # no message lost in between
    run = read_run(out)
    assert run.complete and run.metadata['scenario'] == 'proc'
    assert json.loads(run.metadata['parameters']) == {'k_s': 296.0}
    assert run.metadata['git'] == 'deadbeef'
    assert json.loads(run.metadata['recorder.topics']) == {
        '/joint_states': 'sensor_msgs/msg/JointState', '/estop': 'std_msgs/msg/Bool'}


@pytest.mark.fault
def test_process_killed_by_sigkill_is_readable_up_to_last_chunk(procs: _Procs,
                                                                tmp_path: Path) -> None:
    env = _env(_domain_id())
    out = tmp_path / 'killed.mcap'
    procs.start(['-c', _PUBLISHER, '200', '30'], env)
    rec = procs.start(_recorder_args(out, 'topics:=[joint_states, estop]',
                                     "types:=['sensor_msgs/msg/JointState', "
                                     "'std_msgs/msg/Bool']", 'chunk_size:=4096',
                                     'max_chunk_interval_s:=0.2'), env)
    _wait_for_messages(out, 20)
    time.sleep(1.0)
    rec.send_signal(signal.SIGKILL)
    rec.communicate(timeout=10)
    assert rec.returncode == -signal.SIGKILL
    # mcap's sequential reader (no summary) reads every complete chunk, then hits the end
    complete = 0
    with open(out, 'rb') as fh:
        try:
            for _s, _c, _m in NonSeekingReader(fh).iter_messages(log_time_order=False):
                complete += 1
        except EndOfFile:
            pass
    assert complete > 50      # > 1 s at 200 Hz on two topics, minus at most the open chunk
    with pytest.warns(UserWarning):
        run = read_run(out)
    assert run.truncated and run.message_count() == complete
    seq = run.topic('joint_states').sequence
    assert list(seq) == list(range(len(seq)))     # complete chunks: no holes


def test_process_unknown_type_exits_nonzero_without_a_file(procs: _Procs,
                                                           tmp_path: Path) -> None:
    env = _env(_domain_id())
    out = tmp_path / 'never.mcap'
    bad = procs.start(_recorder_args(out, 'topics:=[joint_states, thing]',
                                     "types:=['sensor_msgs/msg/JointState', "
                                     "'nope_msgs/msg/Thing']"), env)
    unresolvable = procs.start(_recorder_args(tmp_path / 'never2.mcap', 'topics:=[no_such_topic]',
                                              'discovery_timeout_s:=0.3'), env)
    _o, err = bad.communicate(timeout=30)
    assert bad.returncode == 2 and 'nope_msgs/msg/Thing' in err and 'Traceback' not in err
    _o, err2 = unresolvable.communicate(timeout=30)
    assert unresolvable.returncode == 2 and 'cannot be resolved' in err2
    assert not out.exists() and not (tmp_path / 'never2.mcap').exists()
