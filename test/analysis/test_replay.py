"""replay node: recorded runs published back with their timing, into a plain subscriber and into
the ``gait_phase`` node (its output must equal the recorded one).  Every process gets its own
ROS_DOMAIN_ID and ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST."""
from __future__ import annotations

import itertools
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from csea_ros.analysis.bag import read_run

pytestmark = [pytest.mark.ros]
rclpy = pytest.importorskip('rclpy')

ROOT = Path(__file__).resolve().parents[2]
_count = itertools.count()


def _domain() -> int:
    return 150 + (os.getpid() * 11 + 37 + next(_count)) % 80


def _env(domain: int) -> dict[str, str]:
    env = dict(os.environ)
    env.update(ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', ROS_DOMAIN_ID=str(domain),
               PYTHONUNBUFFERED='1')
    env['PYTHONPATH'] = os.pathsep.join([str(ROOT)] + [p for p in env.get('PYTHONPATH', '')
                                                        .split(os.pathsep) if p])
    return env


def _start(module: str, domain: int, *ros_args: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, '-m', module, '--ros-args', *ros_args],
                            env=_env(domain), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True, cwd=ROOT)


def _stop(proc: subprocess.Popen, sig: int = signal.SIGINT) -> tuple[int, str]:
    if proc.poll() is None:
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            pass
    try:
        _out, err = proc.communicate(timeout=15)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        _out, err = proc.communicate(timeout=5)
    return proc.returncode, err


class Listener:
    """Raw subscriptions in this process, in a context of its own on the test's domain."""

    def __init__(self, domain: int, topics: dict[str, str]) -> None:
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

        from csea_ros.nodes.replay_node import message_class
        os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, domain_id=domain)
        self.node = rclpy.create_node(f'listener_{domain}', context=self.ctx)
        try:  # the events executor keeps up with 1 kHz streams in Python (docs/ros2-from-pypi.md)
            from rclpy.experimental import EventsExecutor
            self.executor = EventsExecutor(context=self.ctx)
        except ImportError:
            from rclpy.executors import SingleThreadedExecutor
            self.executor = SingleThreadedExecutor(context=self.ctx)
        self.executor.add_node(self.node)
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10000,
                         reliability=ReliabilityPolicy.RELIABLE)
        self.got: dict[str, list[tuple[int, bytes]]] = {t: [] for t in topics}
        self.subs = {}
        for topic, type_name in topics.items():
            def cb(msg: bytes, topic: str = topic) -> None:
                self.got[topic].append((time.monotonic_ns(), msg))
            self.subs[topic] = self.node.create_subscription(
                message_class(type_name), topic, cb, qos, raw=True)

    def spin_until(self, done, timeout_s: float) -> bool:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.01)
            if done():
                return True
        return False

    def publishers(self, topic: str) -> int:
        return self.subs[topic].get_publisher_count()

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.ctx)


@pytest.fixture
def listener_factory():
    made: list[Listener] = []

    def make(domain: int, topics: dict[str, str]) -> Listener:
        lst = Listener(domain, topics)
        made.append(lst)
        return lst
    yield make
    for lst in made:
        lst.close()


def test_replay_into_a_subscriber_keeps_count_order_bytes_and_timing(sine_mcap,
                                                                     listener_factory) -> None:
    run = read_run(sine_mcap)
    js = run.topic('joint_states')
    domain = _domain()
    lst = listener_factory(domain, {'joint_states': 'sensor_msgs/msg/JointState',
                                    'reference': 'csea_msgs/msg/KneeReference'})
    rate = 1.0
    proc = _start('csea_ros.nodes.replay_node', domain, '-p', f'path:={sine_mcap}',
                  '-p', f'rate:={rate}', '-p', 'topics:=[joint_states]',
                  '-p', 'wait_for_subscribers_s:=20.0')
    try:
        ok = lst.spin_until(lambda: len(lst.got['joint_states']) >= js.count, 60.0)
        code = proc.wait(timeout=30)
    finally:
        _, err = _stop(proc)
    err_log = err
    assert ok, f'received {len(lst.got["joint_states"])} of {js.count}\n{err}'
    assert code == 0, err
    got = lst.got['joint_states']
    assert len(got) == js.count
    assert lst.got['reference'] == []  # filtered out
    for i in (0, 1, js.count // 2, js.count - 1):
        assert got[i][1] == js.payload(i)  # the recorded bytes, unchanged
    stamps = run.series('joint_states', 'header.stamp')[1]
    from rosbags.typesys import Stores, get_typestore
    store = get_typestore(Stores.LATEST)
    recv = np.array([(lambda m: m.header.stamp.sec * 10**9 + m.header.stamp.nanosec)(
        store.deserialize_cdr(b, 'sensor_msgs/msg/JointState')) for _, b in got])
    assert np.array_equal(recv, stamps)  # order kept
    arrival = np.array([a for a, _ in got], dtype=np.int64)
    expected = (js.log_time_ns - js.log_time_ns[0]) / rate
    dev = (arrival - arrival[0]) - expected
    span = expected[-1]
    # Tolerances: the replay's own 1 ms tick, plus DDS and the Python listener on 2 shared cores
    # (docs/ros2-from-pypi.md: p99 1.2 ms, max 4 ms for a 1 kHz timer on an idle machine; under the
    # load of a parallel test suite bursts of 50-150 ms were seen here, hence no bound on the
    # tail: the typical error and the absence of drift are what the replay controls).
    err = np.abs(dev - np.median(dev))
    pct = [np.median(err), np.percentile(err, 95), np.percentile(err, 99), err.max(), dev[-1]]
    print('replay timing error ms: median, p95, p99, max, end:',
          ' '.join(f'{x / 1e6:.2f}' for x in pct))
    assert abs(dev[-1]) < 0.05 * span + 0.05e9  # total duration follows the rate
    assert np.median(err) < 5e6  # 5 ms typical timing error
    assert 'lateness against the schedule' in err_log


def test_start_offset_loop_and_sigterm(sine_mcap, listener_factory) -> None:
    run = read_run(sine_mcap)
    n = run.message_count('joint_states')
    domain = _domain()
    lst = listener_factory(domain, {'joint_states': 'sensor_msgs/msg/JointState'})
    proc = _start('csea_ros.nodes.replay_node', domain, '-p', f'path:={sine_mcap}',
                  '-p', 'rate:=20.0', '-p', 'loop:=true', '-p', 'start_offset_s:=4.0',
                  '-p', 'topics:=[/joint_states]', '-p', 'wait_for_subscribers_s:=20.0')
    try:
        per_loop = n - 4000  # 6 s recorded, the first 4 s skipped
        ok = lst.spin_until(lambda: len(lst.got['joint_states']) >= 2 * per_loop + 10, 60.0)
        assert proc.poll() is None  # looping: still running
    finally:
        code, err = _stop(proc, signal.SIGTERM)
    assert ok, err
    assert code == 0, err  # clean shutdown on SIGTERM
    from rosbags.typesys import Stores, get_typestore
    store = get_typestore(Stores.LATEST)
    first = store.deserialize_cdr(lst.got['joint_states'][0][1], 'sensor_msgs/msg/JointState')
    assert first.header.stamp.sec == 4 and first.header.stamp.nanosec == 0
    # The loop restarts at the offset.  At rate 20 (20 k messages/s) a listener on 2 shared
    # cores may drop a few samples, so find the restart instead of assuming lossless delivery.
    stamps = [store.deserialize_cdr(raw, 'sensor_msgs/msg/JointState').header.stamp
              for _, raw in lst.got['joint_states'][:2 * per_loop]]
    restarts = [i for i, st in enumerate(stamps) if (st.sec, st.nanosec) == (4, 0)]
    assert restarts[0] == 0 and len(restarts) >= 2
    received_per_loop = restarts[1] - restarts[0]
    assert 0.95 * per_loop <= received_per_loop <= per_loop


def test_bad_input_exits_2_with_a_reason(tmp_path) -> None:
    junk = tmp_path / 'junk.mcap'
    junk.write_text('not mcap')
    domain = _domain()
    for args in (['-p', f'path:={tmp_path / "none.mcap"}'], ['-p', f'path:={junk}'], [],
                 ['-p', f'path:={junk}', '-p', 'rate:=-1.0']):
        proc = _start('csea_ros.nodes.replay_node', domain, *args)
        try:
            _out, err = proc.communicate(timeout=30)
        finally:
            _stop(proc)
        code = proc.returncode
        assert code == 2, err
        assert 'Traceback' not in err and 'error' in err


def test_gait_phase_node_on_replayed_data_reproduces_the_recorded_phase(gait_fsm_mcap,
                                                                        listener_factory) -> None:
    """The gait_phase node (a separate process) fed with the replayed joint_states and
    ground_contact publishes what the recording holds on gait_phase."""
    if not (ROOT / 'csea_ros' / 'nodes' / 'gait_phase_node.py').is_file():
        pytest.skip('gait_phase node not available')
    run = read_run(gait_fsm_mcap)
    recorded = {f: run.series('gait_phase', f)[1] for f in
                ('header.stamp', 'phase', 'progress', 'cycle_count', 'cycle_period_s')}
    n = recorded['phase'].size
    domain = _domain()
    lst = listener_factory(domain, {'gait_phase': 'csea_msgs/msg/GaitPhase'})
    # one estimate per sample, as the fixture's recording holds (lockstep default: 100 Hz grid)
    node = _start('csea_ros.nodes.gait_phase_node', domain, '-p', 'lockstep_rate_hz:=0.0')
    replay = None
    try:
        assert lst.spin_until(lambda: lst.publishers('gait_phase') >= 1, 30.0), 'no gait_phase'
        replay = _start('csea_ros.nodes.replay_node', domain, '-p', f'path:={gait_fsm_mcap}',
                        '-p', 'rate:=1.0', '-p', 'topics:=[joint_states, ground_contact]',
                        '-p', 'wait_for_subscribers_s:=20.0')
        ok = lst.spin_until(lambda: len(lst.got['gait_phase']) >= n, 90.0)
        assert replay.wait(timeout=30) == 0
    finally:
        if replay is not None:
            _stop(replay)
        code, err = _stop(node)
    assert ok, f'{len(lst.got["gait_phase"])} of {n} estimates\n{err}'
    from rosbags.typesys import Stores, get_typestore
    store = get_typestore(Stores.EMPTY)
    from rosbags.typesys.msg import get_types_from_msg

    from csea_ros.recording.schemas import message_definition
    store.register(get_types_from_msg(message_definition('csea_msgs/msg/GaitPhase'),
                                      'csea_msgs/msg/GaitPhase'))
    msgs = [store.deserialize_cdr(b, 'csea_msgs/msg/GaitPhase') for _, b in lst.got['gait_phase']]
    stamp = np.array([m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in msgs])
    assert np.array_equal(stamp, recorded['header.stamp'])
    assert np.array_equal([m.phase for m in msgs], recorded['phase'])
    assert np.array_equal([m.cycle_count for m in msgs], recorded['cycle_count'])
    assert np.allclose([m.progress for m in msgs], recorded['progress'], atol=1e-9)
    assert np.allclose([m.cycle_period_s for m in msgs], recorded['cycle_period_s'], atol=1e-9)
    assert recorded['cycle_count'].max() >= 3 and set(np.unique(recorded['phase'])) >= {1, 2, 3}
