"""Write an in-process run (:class:`~csea_ros.model.simulation.RunLog`) as an MCAP recording with
the topics, types and stamps of a lockstep ``csea-run`` (no DDS, no rclpy serialization).

Used by the tests (analysis of recorded runs, identification through MCAP, replay) and by the
analysis benchmark (a 10-minute 1 kHz run with every topic).  The messages follow the nodes'
conventions (``csea_ros/nodes``): every topic stamped k T, log time = sim time, ``joint_states``
with joints ``knee`` and ``actuator`` (measured angles, knee effort = k_s (theta_a - theta_ext)
from the measured angles, actuator effort = the applied command), ``imu`` with the knee angle as
a rotation about +y, ``gait_phase`` from :class:`~csea_ros.model.gait_phase.GaitPhaseDetector`,
``sim/ground_truth`` with the plant's true state.

CDR encoding is vectorised: :class:`CdrLayout` computes the byte layout of a message type whose
strings and sequence lengths are fixed (XCDR1, little endian, alignment relative to the
payload after the 4-byte encapsulation header) and packs all messages of a topic at once through
a numpy structured dtype.  Its output is checked against ``rosbags`` in the tests.
"""
from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.typesys.base import Nodetype
from rosbags.typesys.msg import get_types_from_msg

from ..model.gait_phase import GaitPhaseDetector, GaitPhaseParams
from ..model.plant_io import GROUND_TRUTH_FIELDS
from ..model.simulation import RunLog
from ..recording.mcap_recorder import McapRecorder
from ..recording.schemas import message_definition
from .columns import RECORD_TOPICS

__all__ = ['CdrLayout', 'GROUND_TRUTH_FIELDS', 'TOPICS', 'encode_run', 'write_run_mcap']

# The topics of a csea-run recording (csea_ros.cli.run.RECORD_TOPICS) and their types.
TOPICS = RECORD_TOPICS



_PRIM = {'bool': ('u1', 1), 'byte': ('u1', 1), 'char': ('u1', 1), 'int8': ('i1', 1),
         'uint8': ('u1', 1), 'int16': ('<i2', 2), 'uint16': ('<u2', 2), 'int32': ('<i4', 4),
         'uint32': ('<u4', 4), 'int64': ('<i8', 8), 'uint64': ('<u8', 8),
         'float32': ('<f4', 4), 'float64': ('<f8', 8)}


class CdrLayout:
    """Byte layout of one message type with fixed strings and sequence lengths.

    :param strings: value of every string field by path (``header.frame_id``, ``name[0]``,
        ``layout.dim[0].label``); missing strings are empty.
    :param lengths: length of every sequence by path (``position``, ``name``, ``layout.dim``);
        missing sequences are empty.
    Numeric leaves are addressed by path (``header.stamp.sec``, ``position[1]``,
    ``orientation.w``); :meth:`encode` takes arrays for any of them (the rest stay 0).
    """

    def __init__(self, type_name: str, strings: Mapping[str, str] | None = None,
                 lengths: Mapping[str, int] | None = None) -> None:
        self.type_name = type_name
        self.types = get_types_from_msg(message_definition(type_name), type_name)
        self.strings = dict(strings or {})
        self.lengths = dict(lengths or {})
        self.fields: dict[str, tuple[str, int]] = {}  # path -> (dtype, offset in message)
        self._const: list[tuple[int, bytes]] = []
        end = self._walk(type_name, '', 0)
        self.size = 4 + end
        template = bytearray(self.size)
        template[0:4] = b'\x00\x01\x00\x00'  # CDR little endian
        for off, data in self._const:
            template[off:off + len(data)] = data
        self.template = np.frombuffer(bytes(template), dtype=np.uint8)
        self.dtype = np.dtype({'names': list(self.fields),
                               'formats': [f[0] for f in self.fields.values()],
                               'offsets': [f[1] for f in self.fields.values()],
                               'itemsize': self.size})

    @staticmethod
    def _align(pos: int, size: int) -> int:
        return (pos + size - 1) // size * size

    def _string(self, path: str, pos: int) -> int:
        raw = self.strings.get(path, '').encode('utf-8') + b'\x00'
        pos = self._align(pos, 4)
        self._const.append((4 + pos, len(raw).to_bytes(4, 'little') + raw))
        return pos + 4 + len(raw)

    def _leaf(self, desc: Any, path: str, pos: int) -> int:
        kind = desc[0]
        if kind == Nodetype.BASE:
            base = desc[1][0]
            if base == 'string':
                return self._string(path, pos)
            dtype, size = _PRIM[base]
            pos = self._align(pos, size)
            self.fields[path] = (dtype, 4 + pos)
            return pos + size
        if kind == Nodetype.NAME:
            return self._walk(desc[1], path + '.', pos)
        sub, bound = desc[1]
        if kind == Nodetype.ARRAY:
            count = bound
        else:
            count = int(self.lengths.get(path, 0))
            pos = self._align(pos, 4)
            self._const.append((4 + pos, count.to_bytes(4, 'little')))
            pos += 4
        for i in range(count):
            pos = self._leaf(sub, f'{path}[{i}]', pos)
        return pos

    def _walk(self, type_name: str, prefix: str, pos: int) -> int:
        for name, desc in self.types[type_name][1]:
            pos = self._leaf(desc, prefix + name, pos)
        return pos

    def encode(self, n: int, values: Mapping[str, Any]) -> np.ndarray:
        """``n`` messages back to back, shape (n, size) uint8; ``values`` by leaf path."""
        unknown = sorted(set(values) - set(self.fields))
        if unknown:
            raise KeyError(f'{self.type_name} has no numeric field(s) {unknown}; fields: '
                           f'{sorted(self.fields)}')
        rows = np.tile(self.template, (n, 1))
        rec = rows.view(self.dtype).reshape(n)
        for path, value in values.items():
            rec[path] = value
        return rows


def _stamp(prefix: str, ns: np.ndarray) -> dict[str, np.ndarray]:
    return {f'{prefix}.sec': ns // 1_000_000_000, f'{prefix}.nanosec': ns % 1_000_000_000}


def gait_phase_columns(t_s: np.ndarray, contact: np.ndarray, knee_velocity: np.ndarray,
                       params: GaitPhaseParams | None = None) -> dict[str, np.ndarray]:
    """What the ``gait_phase`` node publishes for these samples (pure model)."""
    det = GaitPhaseDetector((params or GaitPhaseParams()).validate())
    n = t_s.size
    phase = np.zeros(n, np.uint8)
    progress = np.zeros(n)
    period = np.zeros(n)
    count = np.zeros(n, np.uint32)
    for i, (t, c, v) in enumerate(zip(t_s.tolist(), contact.tolist(), knee_velocity.tolist(),
                                      strict=True)):
        est = det.update(t, bool(c), v)
        phase[i], progress[i], period[i], count[i] = (int(est.phase), est.progress,
                                                      est.cycle_period_s, est.cycle_count)
    return {'phase': phase, 'progress': progress, 'cycle_period_s': period,
            'cycle_count': count}


def encode_run(log: RunLog) -> dict[str, tuple[str, np.ndarray]]:
    """Every topic of a recording of ``log``: topic -> (type, (n, size) uint8 payloads)."""
    c = log.columns
    n = len(log)
    period_ns = int(round(log.period_s * 1e9))
    ns = np.arange(n, dtype=np.int64) * period_ns
    p = log.scenario.params
    k_s = p.actuator.stiffness_nm_per_rad
    a, knee = c['actuator_angle_measured'], c['knee_angle_measured']
    out: dict[str, tuple[str, np.ndarray]] = {}

    def put(topic: str, layout: CdrLayout, values: dict[str, Any]) -> None:
        out[topic] = (layout.type_name, layout.encode(n, values))

    put('/clock', CdrLayout(TOPICS['/clock']), _stamp('clock', ns))
    put('ground_contact', CdrLayout(TOPICS['ground_contact']),
        {**_stamp('header.stamp', ns), 'contact': c['ground_contact'] > 0.5})
    js = CdrLayout(TOPICS['joint_states'], {'name[0]': 'knee', 'name[1]': 'actuator'},
                   {'name': 2, 'position': 2, 'velocity': 2, 'effort': 2})
    put('joint_states', js, {**_stamp('header.stamp', ns), 'position[0]': knee,
                             'position[1]': a, 'velocity[0]': c['knee_velocity'],
                             'velocity[1]': c['actuator_velocity_measured'],
                             'effort[0]': k_s * (a - knee), 'effort[1]': c['torque_command']})
    put('imu', CdrLayout(TOPICS['imu'], {'header.frame_id': 'knee'}),
        {**_stamp('header.stamp', ns), 'orientation.y': np.sin(0.5 * knee),
         'orientation.w': np.cos(0.5 * knee), 'angular_velocity.y': c['knee_velocity'],
         'linear_acceleration_covariance[0]': -1.0})
    truth = {'t_s': c['t_s'], 'applied_torque': c['torque_command'],
             'step': np.arange(n, dtype=float), 'stamp_sec': (ns // 1_000_000_000).astype(float),
             'stamp_nanosec': (ns % 1_000_000_000).astype(float)}
    missing = [f for f in GROUND_TRUTH_FIELDS if f not in truth and f not in c]
    if missing:
        raise KeyError(f'sim/ground_truth fields without a source in the run log: {missing}')
    gt = CdrLayout(TOPICS['sim/ground_truth'],
                   {'layout.dim[0].label': ','.join(GROUND_TRUTH_FIELDS)},
                   {'layout.dim': 1, 'data': len(GROUND_TRUTH_FIELDS)})
    put('sim/ground_truth', gt, {
        'layout.dim[0].size': len(GROUND_TRUTH_FIELDS),
        'layout.dim[0].stride': len(GROUND_TRUTH_FIELDS),
        **{f'data[{i}]': truth.get(f, c.get(f)) for i, f in enumerate(GROUND_TRUTH_FIELDS)}})
    period = log.scenario.build_reference(None).trajectory.period_s()
    put('reference', CdrLayout(TOPICS['reference']), {
        **_stamp('header.stamp', ns), 'knee_angle': c['knee_angle_d'],
        'knee_velocity': c['knee_velocity_d'], 'knee_acceleration': 0.0,
        'knee_torque': c['torque_ext_d'], 'actuator_angle': c['actuator_angle_d'],
        'actuator_velocity': c['actuator_velocity_d'],
        'actuator_acceleration': c['actuator_acceleration_d'], 'progress': c['progress'],
        'cycle_period_s': period if math.isfinite(period) else 0.0,
        'ground_contact_expected': c['ground_contact'] > 0.5})
    gp = gait_phase_columns(c['t_s'], c['ground_contact'] > 0.5, c['knee_velocity'])
    put('gait_phase', CdrLayout(TOPICS['gait_phase'], {'detector': 'contact+knee_velocity'}),
        {**_stamp('header.stamp', ns), **gp})
    fsm = c['fsm_state']
    put('actuator_command', CdrLayout(TOPICS['actuator_command']), {
        **_stamp('header.stamp', ns), 'motor_torque': c['torque_command'],
        'brake_engage': c['brake_engage'] > 0.5, 'mode': np.where(fsm == 1, 2, 1),
        'fsm_state': fsm})
    put('controller_state', CdrLayout(TOPICS['controller_state']), {
        **_stamp('header.stamp', ns), 'fsm_state': fsm, 'brake_engaged': c['brake_engage'] > 0.5,
        'knee_error': knee - c['knee_angle_d'],
        'actuator_error': a - c['actuator_angle_d'],
        'control_input': c['control_input'], 'torque_command': c['torque_command'],
        'torque_impedance': c['torque_impedance'],
        'torque_friction_compensation': c['torque_friction'],
        'torque_inertia_shaping': c['torque_inertia_shaping'],
        'spring_torque_estimate': c['spring_torque_estimate'],
        'storage_function': c['storage_function']})
    return out


def write_run_mcap(log: RunLog, path: str | Path, *, topics: list[str] | None = None,
                   chunk_size: int = 1 << 20, compression: str = 'zstd',
                   metadata: dict[str, str] | None = None, overwrite: bool = True) -> Path:
    """Record ``log`` to ``path`` as a lockstep csea-run would (metadata included: scenario
    name, seed, mode, duration and the merged scenario document as JSON)."""
    enc = encode_run(log)
    chosen = list(enc) if topics is None else topics
    sc = log.scenario
    meta = {'scenario': sc.name, 'seed': str(sc.seed), 'mode': 'lockstep',
            'duration_s': json.dumps(sc.run_duration_s),
            'document': json.dumps(sc.document, sort_keys=True, default=str),
            'recorder.log_time': 'ros_time', 'recorder.use_sim_time': 'true',
            'recorder.topics': json.dumps({t: enc[t][0] for t in chosen}, sort_keys=True),
            'generator': 'csea_ros.analysis.synthetic'}
    meta.update(metadata or {})
    n = len(log)
    ns = (np.arange(n, dtype=np.int64) * int(round(log.period_s * 1e9))).tolist()
    with McapRecorder(path, meta, chunk_size=chunk_size, compression=compression,
                      max_chunk_interval_s=0.0, overwrite=overwrite) as rec:
        payloads = []
        for t in chosen:
            full = t if t.startswith('/') else '/' + t
            rec.add_topic(full, enc[t][0])
            payloads.append((full, enc[t][1]))
        write = rec.write
        for i in range(n):
            stamp = ns[i]
            for full, rows in payloads:
                write(full, rows[i].data, stamp, stamp)
    return Path(path)
