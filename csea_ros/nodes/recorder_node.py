"""``recorder``: record ROS 2 topics as raw CDR into a crash-safe MCAP file; an rclpy shell around
:class:`csea_ros.recording.mcap_recorder.McapRecorder`.

    python -m csea_ros.nodes.recorder_node --ros-args -p output_path:=run.mcap \\
        -p topics:='[joint_states, estop]' -p metadata_json:='{"scenario": "thesis_sim"}'

How topic types are found, shutdown, progress and back-pressure: ``docs/nodes/recorder.md``.
"""
from __future__ import annotations

import importlib
import json
import math
import struct
import sys
import time
from collections.abc import Callable
from typing import Any

import rclpy
from rcl_interfaces.msg import ParameterDescriptor, ParameterType
from rclpy.clock import Clock, ClockType
from rclpy.executors import Executor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock as ClockMsg

from ..recording.mcap_recorder import (
    DEFAULT_CHUNK_SIZE,
    DEFAULT_MAX_CHUNK_INTERVAL_S,
    McapRecorder,
    RecorderError,
)
from ..recording.schemas import (
    UnknownMessageTypeError,
    message_definition,
    normalize_type_name,
    split_type_name,
)
from ..recording.topics import TOPIC_TYPES
from .common import Component
from .scheduling import declare_realtime_priority

__all__ = ['DEFAULT_TOPICS', 'KNOWN_TYPES', 'RecorderConfigError', 'RecorderNode', 'main',
           'resolve_message_class']

NODE_NAME = 'recorder'
DEFAULT_TOPICS = ['joint_states', 'imu', 'ground_contact', 'reference', 'gait_phase',
                  'actuator_command', 'controller_state', '/diagnostics', 'estop',
                  'high_level/state']
# Documented types of our topics (ARCHITECTURE.md), used when the graph does not (yet) show a
# topic. Keys are the names as given in ``topics`` (before namespace resolution).
KNOWN_TYPES = dict(TOPIC_TYPES)


class RecorderConfigError(RuntimeError):
    """The recorder cannot start: bad parameter, unknown or unresolvable topic type."""


def resolve_message_class(type_name: str) -> type:
    """Python class of an installed message type (``pkg/msg/Type``), clear error if missing."""
    pkg, name = split_type_name(type_name)
    try:
        module = importlib.import_module(f'{pkg}.msg')
    except ImportError as err:
        raise UnknownMessageTypeError(
            f'unknown message type {pkg}/msg/{name}: Python package {pkg}.msg cannot be imported '
            f'({err})') from None
    cls = getattr(module, name, None)
    if not isinstance(cls, type):
        raise UnknownMessageTypeError(
            f'unknown message type {pkg}/msg/{name}: {pkg}.msg has no message {name}')
    return cls


def _descriptor(description: str, kind: int, read_only: bool = True) -> ParameterDescriptor:
    return ParameterDescriptor(description=description, type=kind, read_only=read_only)


class RecorderNode(Node):
    """Subscribes raw to the configured topics and writes every message to MCAP.

    Raises :class:`RecorderConfigError` from the constructor when it cannot start; the output
    file is created only after every topic's type has been resolved.
    """

    def __init__(self, **node_kwargs: Any) -> None:
        super().__init__(NODE_NAME, **node_kwargs)
        self.realtime_priority = declare_realtime_priority(self)
        p_str, p_arr = ParameterType.PARAMETER_STRING, ParameterType.PARAMETER_STRING_ARRAY
        p_int, p_dbl = ParameterType.PARAMETER_INTEGER, ParameterType.PARAMETER_DOUBLE
        p_bool = ParameterType.PARAMETER_BOOL
        self.declare_parameter('topics', list(DEFAULT_TOPICS), _descriptor(
            'Topics to record; relative names resolve in the node namespace.', p_arr))
        self.declare_parameter('types', [''], _descriptor(
            'Message types parallel to topics (pkg/msg/Type); empty or [""]: discover.', p_arr))
        self.declare_parameter('output_path', '', _descriptor(
            'Output .mcap file (must not exist); empty: recording_<UTC time>.mcap.', p_str))
        self.declare_parameter('overwrite', False, _descriptor(
            'Allow replacing an existing output file.', p_bool))
        self.declare_parameter('compression', 'zstd', _descriptor(
            'Chunk compression: zstd, lz4 or none.', p_str))
        self.declare_parameter('chunk_size', DEFAULT_CHUNK_SIZE, _descriptor(
            'A chunk is closed (and flushed) when its uncompressed size exceeds this (bytes).',
            p_int))
        self.declare_parameter('max_chunk_interval_s', DEFAULT_MAX_CHUNK_INTERVAL_S, _descriptor(
            'A chunk is closed at the latest this long after its first message (s); 0: off.',
            p_dbl))
        self.declare_parameter('fsync', False, _descriptor(
            'fsync after each chunk (survives power loss, not only a killed process).', p_bool))
        self.declare_parameter('metadata_json', '{}', _descriptor(
            'JSON object stored as the run metadata (non-string values are JSON-encoded).', p_str))
        self.declare_parameter('discovery_timeout_s', 2.0, _descriptor(
            'Longest wait for topics without a given type to appear in the graph (s).', p_dbl))
        self.declare_parameter('qos_depth', 1000, _descriptor(
            'Subscription history depth (keep_last).', p_int))
        self.declare_parameter('progress_period_s', 0.05, _descriptor(
            'Publish ~/progress (sim time of the newest /clock written) this often (wall s); '
            '0: off.', p_dbl))

        topics = list(self.get_parameter('topics').value or [])
        types = [t for t in (self.get_parameter('types').value or []) if t]
        if not topics:
            raise RecorderConfigError('parameter topics is empty: nothing to record')
        if types and len(types) != len(topics):
            raise RecorderConfigError(
                f'parameter types has {len(types)} entries but topics has {len(topics)}; give '
                'one type per topic or none at all')
        depth = int(self.get_parameter('qos_depth').value)
        if depth <= 0:
            raise RecorderConfigError(f'qos_depth must be positive, got {depth}')
        metadata = self._parse_metadata(str(self.get_parameter('metadata_json').value))

        resolved = [self._resolve_name(t) for t in topics]
        if len(set(resolved)) != len(resolved):
            raise RecorderConfigError(f'topics resolve to duplicate names: {resolved}')
        given = dict(zip(resolved, types, strict=True)) if types else {}
        type_of = self._resolve_types(topics, resolved, given)
        classes: dict[str, type] = {}
        for name, type_name in type_of.items():
            try:
                message_definition(type_name)          # schema text must be buildable
                classes[name] = resolve_message_class(type_name)
            except UnknownMessageTypeError as err:
                raise RecorderConfigError(f'topic {name}: {err}') from None

        output = str(self.get_parameter('output_path').value) or time.strftime(
            'recording_%Y%m%dT%H%M%SZ.mcap', time.gmtime())
        use_sim_time = bool(self.get_parameter('use_sim_time').value)
        metadata.setdefault('recorder.topics', json.dumps(type_of, sort_keys=True))
        metadata.setdefault('recorder.start_unix_ns', str(time.time_ns()))
        metadata.setdefault('recorder.use_sim_time', str(use_sim_time).lower())
        metadata.setdefault('recorder.log_time', 'ros_time' if use_sim_time else 'receive_time')
        try:
            self.recorder = McapRecorder(
                output, metadata,
                chunk_size=int(self.get_parameter('chunk_size').value),
                compression=str(self.get_parameter('compression').value),
                max_chunk_interval_s=float(self.get_parameter('max_chunk_interval_s').value),
                fsync=bool(self.get_parameter('fsync').value),
                overwrite=bool(self.get_parameter('overwrite').value))
        except (RecorderError, OSError) as err:
            raise RecorderConfigError(str(err)) from None
        for name, type_name in type_of.items():
            self.recorder.add_topic(name, type_name)

        # Reliable: a reliable publisher then retransmits instead of losing samples (a
        # best-effort publisher still matches nothing here: DDS would refuse the pair, so QoS of
        # such topics must be reliable). keep_last 1000: at 1 kHz a full second of buffering
        # while the executor is busy compressing and flushing a chunk, or stalled by GC or disk.
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
        clock_name = self._resolve_name('/clock')
        self._clock_topic = clock_name if type_of.get(clock_name) == \
            'rosgraph_msgs/msg/Clock' else None
        self._sim_ns = 0
        progress_s = float(self.get_parameter('progress_period_s').value)
        if not (math.isfinite(progress_s) and progress_s >= 0.0):
            raise RecorderConfigError(f'progress_period_s must be a finite number >= 0, got '
                                      f'{progress_s!r}')
        self._progress_msg = ClockMsg()
        self._pub_progress = None
        if self._clock_topic is not None and progress_s > 0:
            self._pub_progress = self.create_publisher(
                ClockMsg, '~/progress', QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE))
            self.create_timer(progress_s, self._publish_progress,
                              clock=Clock(clock_type=ClockType.STEADY_TIME))
        self._subscriptions_raw = [
            self.create_subscription(classes[name], name, self._make_callback(name), qos,
                                     raw=True)
            for name in type_of]
        self.get_logger().info(
            f'recording {len(type_of)} topics to {self.recorder.path}: '
            + ', '.join(f'{n} [{t}]' for n, t in type_of.items()))

    def _publish_progress(self) -> None:
        if self._pub_progress is None:  # progress_period_s 0: no progress topic
            return
        msg = self._progress_msg
        msg.clock.sec, msg.clock.nanosec = divmod(self._sim_ns, 1_000_000_000)
        self._pub_progress.publish(msg)

    # -- configuration helpers ---------------------------------------------------------------
    def _resolve_name(self, topic: str) -> str:
        try:
            return self.resolve_topic_name(topic)
        except Exception as err:  # rclpy raises several types for invalid names
            raise RecorderConfigError(f'invalid topic name {topic!r}: {err}') from None

    @staticmethod
    def _parse_metadata(text: str) -> dict[str, str]:
        try:
            raw = json.loads(text or '{}')
        except json.JSONDecodeError as err:
            raise RecorderConfigError(f'metadata_json is not valid JSON: {err}') from None
        if not isinstance(raw, dict):
            raise RecorderConfigError('metadata_json must be a JSON object')
        return {str(k): v if isinstance(v, str) else json.dumps(v, sort_keys=True)
                for k, v in raw.items()}

    def _resolve_types(self, topics: list[str], resolved: list[str],
                       given: dict[str, str]) -> dict[str, str]:
        out: dict[str, str] = {}
        for name, type_name in given.items():
            try:
                out[name] = normalize_type_name(type_name)
            except UnknownMessageTypeError as err:
                raise RecorderConfigError(f'topic {name}: {err}') from None
        if given:
            return out
        timeout = max(0.0, float(self.get_parameter('discovery_timeout_s').value))
        deadline = time.monotonic() + timeout
        graph: dict[str, list[str]] = {}
        while True:
            graph = dict(self.get_topic_names_and_types())
            if all(name in graph for name in resolved) or time.monotonic() >= deadline:
                break
            time.sleep(0.05)
        for topic, name in zip(topics, resolved, strict=True):
            found = graph.get(name, [])
            if len(found) > 1:
                raise RecorderConfigError(
                    f'topic {name} is published with several types {found}; set types')
            if found:
                out[name] = normalize_type_name(found[0])
            elif topic in KNOWN_TYPES:
                out[name] = KNOWN_TYPES[topic]
            else:
                raise RecorderConfigError(
                    f'type of topic {name} cannot be resolved: not in the graph after '
                    f'{timeout:g} s and not one of the known topics; set the types parameter')
        return out

    def _make_callback(self, name: str) -> Callable[[bytes], None]:
        """Log time = receive time (system clock), or sim time with use_sim_time.  Sim time is
        taken from the recorded /clock itself when /clock is one of the topics (the same value
        rclpy's TimeSource gives, without an rclpy Time object per message); else from the
        node clock."""
        clock = self.get_clock()
        write = self.recorder.write
        if not bool(self.get_parameter('use_sim_time').value):
            now_ns = time.time_ns  # ROS time without sim time is the system clock

            def callback(data: bytes) -> None:
                stamp = now_ns()
                write(name, data, stamp, stamp)
            return callback
        if self._clock_topic is not None:
            if name == self._clock_topic:
                def on_clock(data: bytes) -> None:
                    ns = clock_cdr_ns(data)
                    if ns is not None:
                        self._sim_ns = ns
                    write(name, data, self._sim_ns, self._sim_ns)
                return on_clock

            def callback_sim(data: bytes) -> None:
                stamp = self._sim_ns
                write(name, data, stamp, stamp)
            return callback_sim

        def callback_clock(data: bytes) -> None:
            stamp = clock.now().nanoseconds   # /clock time (TimeSource)
            write(name, data, stamp, stamp)
        return callback_clock

    # -- shutdown ----------------------------------------------------------------------------
    def close(self) -> None:
        """Stop subscriptions and close the file (summary + footer). Idempotent."""
        for sub in self._subscriptions_raw:
            self.destroy_subscription(sub)
        self._subscriptions_raw = []
        if not self.recorder.closed:
            self.recorder.close()
            counts = self.recorder.message_counts
            self.get_logger().info(
                f'closed {self.recorder.path}: {sum(counts.values())} messages ('
                + ', '.join(f'{k}: {v}' for k, v in counts.items()) + ')')


def clock_cdr_ns(data: bytes) -> int | None:
    """sim time (ns) of a raw rosgraph_msgs/Clock CDR message: encapsulation header (4 bytes,
    byte 1 = 0 big / 1 little endian), then builtin_interfaces/Time (int32 sec, uint32 nanosec).
    None for a malformed message."""
    if len(data) < 12:
        return None
    sec, nsec = struct.unpack_from('<iI' if data[1] & 1 else '>iI', data, 4)
    return sec * 1_000_000_000 + nsec


DRAIN_QUIET_S = 0.3
DRAIN_MAX_S = 10.0


def drain(executor: Executor, node: RecorderNode) -> None:
    """After SIGINT/SIGTERM: write what is still queued (the reader histories of a recorder
    that lags behind a fast loop) until nothing has arrived for DRAIN_QUIET_S, at most
    DRAIN_MAX_S, then close."""
    end = time.monotonic() + DRAIN_MAX_S
    last_total, last_change = -1, time.monotonic()
    while rclpy.ok() and time.monotonic() < end:
        executor.spin_once(timeout_sec=0.02)
        total = sum(node.recorder.message_counts.values())
        now = time.monotonic()
        if total != last_total:
            last_total, last_change = total, now
        elif now - last_change >= DRAIN_QUIET_S:
            return


def _tick(node: RecorderNode) -> None:
    node.recorder.tick()


# how this node runs, alone (main) or composed (knee_container)
COMPONENT = Component(RecorderNode, NODE_NAME, __doc__, config_errors=(RecorderConfigError,),
                      after_spin=_tick, before_close=drain)


def main(args: list[str] | None = None) -> int:
    """Entry point of the ``recorder`` executable. Returns the process exit status."""
    return COMPONENT.main(args)


if __name__ == '__main__':
    sys.exit(main())
