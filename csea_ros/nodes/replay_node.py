"""``replay``: publish a recorded MCAP run back onto its topics with the original timing, as the
raw CDR bytes it was recorded with (reading: :mod:`csea_ros.analysis.bag`).

    replay --ros-args -p path:=run.mcap [-p rate:=2.0] [-p loop:=true]
           [-p topics:='[joint_states, ground_contact]'] [-p start_offset_s:=5.0]

Timing, namespaces, parameters and exit status: ``docs/nodes/replay.md``.
"""
from __future__ import annotations

import importlib
import math
import time
import warnings
from array import array
from typing import Any

import numpy as np
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
    SetParametersResult,
)
from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from ..analysis.bag import (
    EmptyRunError,
    McapFormatError,
    Run,
    RunTruncatedWarning,
    TopicNotFoundError,
)
from ..analysis.bag import read_run as _read_run
from ..model.params import ParameterError

NODE_NAME = 'replay'
TICK_S = 0.001


def message_class(type_name: str) -> Any:
    """The Python class of ``pkg/msg/Type`` (raises ImportError/AttributeError if missing)."""
    parts = type_name.split('/')
    pkg, name = (parts[0], parts[-1])
    return getattr(importlib.import_module(f'{pkg}.msg'), name)


def publish_name(recorded: str) -> str:
    """Relative topic name (namespace applies), except the global ``/clock``."""
    return recorded if recorded == '/clock' else recorded.lstrip('/')


class Schedule:
    """All messages of the chosen topics in log-time order (stable: recording order on ties)."""

    def __init__(self, run: Run, topics: list[str], start_offset_s: float) -> None:
        times, which, index = [], [], []
        for k, topic in enumerate(topics):
            lt = run.data[topic].log_time_ns
            times.append(lt)
            which.append(np.full(lt.size, k, dtype=np.int32))
            index.append(np.arange(lt.size, dtype=np.int64))
        t = np.concatenate(times) if times else np.zeros(0, np.int64)
        w = np.concatenate(which) if which else np.zeros(0, np.int32)
        i = np.concatenate(index) if index else np.zeros(0, np.int64)
        order = np.lexsort((i, w, t))
        t, w, i = t[order], w[order], i[order]
        if t.size:
            keep = t >= int(t[0]) + int(round(start_offset_s * 1e9))
            t, w, i = t[keep], w[keep], i[keep]
        self.t_ns, self.topic, self.index = t, w, i

    def __len__(self) -> int:
        return int(self.t_ns.size)


class ReplayNode(Node):
    """The ``replay`` node (``docs/nodes/replay.md``)."""
    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        d = ParameterDescriptor
        self.declare_parameter('path', '', d(
            description='MCAP file to replay', type=ParameterType.PARAMETER_STRING,
            read_only=True))
        self.declare_parameter('rate', 1.0, d(
            description='playback speed factor (2.0 = twice as fast); may change while playing',
            type=ParameterType.PARAMETER_DOUBLE,
            floating_point_range=[FloatingPointRange(from_value=0.001, to_value=1000.0)]))
        self.declare_parameter('loop', False, d(
            description='start again after the last message', type=ParameterType.PARAMETER_BOOL))
        self.declare_parameter('topics', [''], d(
            description='topics to replay (empty: every recorded topic)',
            type=ParameterType.PARAMETER_STRING_ARRAY, read_only=True))
        self.declare_parameter('start_offset_s', 0.0, d(
            description='skip the first seconds of the recording (s)',
            type=ParameterType.PARAMETER_DOUBLE, read_only=True,
            floating_point_range=[FloatingPointRange(from_value=0.0, to_value=1e7)]))
        self.declare_parameter('wait_for_subscribers_s', 0.0, d(
            description='wait up to this long for a subscriber on every topic before starting',
            type=ParameterType.PARAMETER_DOUBLE, read_only=True,
            floating_point_range=[FloatingPointRange(from_value=0.0, to_value=3600.0)]))
        self.declare_parameter('qos_depth', 1000, d(
            description='keep-last depth of the reliable publishers',
            type=ParameterType.PARAMETER_INTEGER, read_only=True,
            integer_range=[IntegerRange(from_value=1, to_value=100000, step=1)]))
        path = str(self.get_parameter('path').value)
        if not path:
            raise ParameterError('path: give the MCAP file (-p path:=run.mcap)')
        self.rate = float(self.get_parameter('rate').value)
        self.loop = bool(self.get_parameter('loop').value)
        wanted = [t for t in self.get_parameter('topics').value or [] if t]
        self.run = self._read(path, wanted or None)
        from .common import reliable
        qos = reliable(int(self.get_parameter('qos_depth').value))
        self.names: list[str] = []
        self.publishers_: list[Any] = []
        for name in sorted(self.run.data):
            type_name = self.run.topics[name]
            try:
                cls = message_class(type_name)
            except (ImportError, AttributeError):
                if wanted:
                    raise ParameterError(f'topics: type {type_name} of {name} is not '
                                         'installed') from None
                self.get_logger().warning(f'{name}: type {type_name} is not installed; skipped')
                continue
            if self.run.data[name].count == 0:
                continue
            self.names.append(name)
            self.publishers_.append(self.create_publisher(cls, publish_name(name), qos))
        self.schedule = Schedule(self.run, self.names,
                                 float(self.get_parameter('start_offset_s').value))
        if len(self.schedule) == 0:
            raise ParameterError(f'path: nothing to replay from {path} (no messages on '
                                 f'{", ".join(self.names) or "any installed type"} after the '
                                 'start offset)')
        self.wait_s = float(self.get_parameter('wait_for_subscribers_s').value)
        self.created_ns = time.monotonic_ns()
        self.start_ns: int | None = None
        self.cursor = 0
        self.loops = 0
        self.published = 0
        self.lateness_us = array('i')  # publish time minus due time, per message
        self.finished = False
        self.linger_s = 0.5
        self.exit_status = 0
        self.add_on_set_parameters_callback(self._on_set)
        self.timer = self.create_timer(TICK_S, self._tick,
                                       clock=Clock(clock_type=ClockType.STEADY_TIME))
        span = (self.schedule.t_ns[-1] - self.schedule.t_ns[0]) * 1e-9
        self.get_logger().info(f'{path}: {len(self.schedule)} messages on {len(self.names)} '
                               f'topics, {span:.2f} s recorded, rate {self.rate:g}'
                               f'{", loop" if self.loop else ""}')

    def _read(self, path: str, topics: list[str] | None) -> Run:
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter('always', RunTruncatedWarning)
                run = _read_run(path, topics=topics)
        except FileNotFoundError:
            raise ParameterError(f'path: no such file: {path}') from None
        except (McapFormatError, EmptyRunError, TopicNotFoundError, OSError) as exc:
            raise ParameterError(f'path: {exc}') from None
        for w in caught:
            self.get_logger().warning(str(w.message))
        return run

    def _on_set(self, params: list[Any]) -> SetParametersResult:
        for p in params:
            if p.name == 'rate':
                v = float(p.value)
                if not (math.isfinite(v) and v > 0):
                    return SetParametersResult(successful=False, reason='rate must be > 0')
                if self.start_ns is not None and self.cursor < len(self.schedule):
                    # re-anchor: the next message stays due at the same position of the run
                    now = time.monotonic_ns()
                    rel = int(self.schedule.t_ns[self.cursor] - self.schedule.t_ns[0])
                    self.start_ns = now - int(rel / v)
                self.rate = v
            elif p.name == 'loop':
                self.loop = bool(p.value)
        return SetParametersResult(successful=True)

    def _ready(self) -> bool:
        if self.wait_s <= 0:
            return True
        if all(p.get_subscription_count() > 0 for p in self.publishers_):
            return True
        return (time.monotonic_ns() - self.created_ns) * 1e-9 >= self.wait_s

    def _tick(self) -> None:
        if self.finished:
            return
        now = time.monotonic_ns()
        if self.start_ns is None:
            if not self._ready():
                return
            self.start_ns = now
        sch = self.schedule
        t0 = int(sch.t_ns[0])
        n = len(sch)
        while self.cursor < n:
            due = self.start_ns + int((int(sch.t_ns[self.cursor]) - t0) / self.rate)
            if due > now:
                break
            k = int(sch.topic[self.cursor])
            data = self.run.data[self.names[k]]
            self.publishers_[k].publish(data.payload(int(sch.index[self.cursor])))
            self.lateness_us.append(min((time.monotonic_ns() - due) // 1000, 2 ** 31 - 1))
            self.cursor += 1
            self.published += 1
        if self.cursor >= n:
            self.loops += 1
            if self.loop:
                self.cursor = 0
                self.start_ns = time.monotonic_ns()
            else:
                self.finished = True
                late = np.frombuffer(self.lateness_us, dtype=np.int32) / 1000.0
                self.get_logger().info(
                    f'done: {self.published} messages published; lateness against the '
                    f'schedule ms: median {np.median(late):.3f} p99 '
                    f'{np.percentile(late, 99):.3f} max {late.max():.3f}')


def main(args: list[str] | None = None) -> int:
    """Entry point of the ``replay`` executable; returns the exit status."""
    from .common import main_for
    return main_for(ReplayNode, NODE_NAME, __doc__, args)


if __name__ == '__main__':
    import sys
    sys.exit(main())
