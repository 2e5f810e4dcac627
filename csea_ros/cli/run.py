"""csea-run: run a scenario through the ROS graph (every node a separate process) and analyse it.

    csea-run --scenario thesis_sim [--set key=value ...] [--seed N] [--out DIR] [--json PATH]
             [--mode lockstep|realtime] [--record TOPIC ...] [--timeout S] [--keep-logs]
    ros2 run csea_ros run --scenario thesis_sim

Starts ``sim_plant``, ``reference``, ``impedance_controller``, ``gait_phase`` and ``recorder``
(``python -m csea_ros.nodes.<name>_node``, each in its own process group) with one generated
``--params-file`` (the scenario's dataclasses via :func:`csea_ros.nodes.common.scenario_to_values`),
stops when the plant has run the scenario's length (lockstep: sim time reaches it; a wall-clock
``--timeout`` guards), stops the other nodes (SIGINT, then SIGKILL of the group after a grace
period; always, in ``finally``), and analyses the MCAP: the columns of
:data:`csea_ros.model.simulation.LOG_COLUMNS` are rebuilt from the recorded topics
(:func:`run_columns`) and evaluated by :func:`csea_ros.model.evaluation.evaluate`, so the summary
has the keys of ``csea-sim`` (plus ``graph``: mode, message counts, wall time).  DIR (default
``runs/<scenario>-<time>/``) receives ``summary.json``, ``plot.png``, ``run.mcap``, the params
file and one log per node.

A scenario with ``plant: bridge`` (``bench_sine_bridge``, ``bench_gait_bridge``) runs
``hardware_bridge`` with its simulated devices (SimEpos on python-can's virtual bus, SimRazor on a
pty, both in the bridge's process) in place of ``sim_plant``, always in real time (the bridge
refuses sim time): the other nodes and the recorder start first, the bridge last (once every
node has logged its ready marker); the bridge ends the run (exit 0) after the scenario's
duration, and also writes ``plant_timing.json``.  ``/diagnostics`` is recorded too.

Sweep scenarios (``bench_sine``, ``bench_gait``) run the scenario's own single value (the value
in its ``reference`` section, changed with ``--set``); ``csea-sim`` runs the sweeps in process.

Every child gets ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` unless set, and ``ROS_DOMAIN_ID``
from the environment or, when unset, a free-looking one derived from the pid (10..99).
Exit code 0 when the run is stable, 1 when it is not, 2 on bad input or a node that failed to
start, 3 on a timeout.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np
import yaml

from ..model.params import ParameterError
from ..model.scenario import Scenario, list_scenarios, load_scenario, parse_set
from ..model.simulation import LOG_COLUMNS, RunLog

NODES = ('sim_plant', 'reference', 'impedance_controller', 'gait_phase')
RECORD_TOPICS = {
    'joint_states': 'sensor_msgs/msg/JointState',
    'imu': 'sensor_msgs/msg/Imu',
    'ground_contact': 'csea_msgs/msg/GroundContact',
    'reference': 'csea_msgs/msg/KneeReference',
    'gait_phase': 'csea_msgs/msg/GaitPhase',
    'actuator_command': 'csea_msgs/msg/ActuatorCommand',
    'controller_state': 'csea_msgs/msg/ControllerState',
    'sim/ground_truth': 'std_msgs/msg/Float64MultiArray',
    '/clock': 'rosgraph_msgs/msg/Clock',
}
EXIT_STABLE, EXIT_UNSTABLE, EXIT_INPUT, EXIT_TIMEOUT = 0, 1, 2, 3
# Every node logs this once its ready marker is up (common.ReadyMarker); the bridge is started
# after it plus BRIDGE_SETTLE_S.
READY_LOG = 'ready: '
BRIDGE_SETTLE_S = 1.0
REALTIME_NICE = 5
END_HOLD_PERIODS, END_HOLD_S = 10, 0.25  # real-time analysis, see hold_on_grid


class RunError(RuntimeError):
    """The graph could not run (a node failed, a timeout); ``code`` is the exit status."""

    def __init__(self, message: str, code: int = EXIT_INPUT) -> None:
        super().__init__(message)
        self.code = code


def child_env(base: dict[str, str] | None = None) -> dict[str, str]:
    """Environment of every child: DDS on loopback and a domain of its own unless set."""
    env = dict(os.environ if base is None else base)
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    env.setdefault('ROS_DOMAIN_ID', str(10 + os.getpid() % 90))
    env.setdefault('PYTHONUNBUFFERED', '1')
    env.setdefault('MPLBACKEND', 'Agg')
    # The children import csea_ros from where this process imported it.
    root = str(Path(__file__).resolve().parents[2])
    paths = [p for p in env.get('PYTHONPATH', '').split(os.pathsep) if p]
    if (Path(root) / 'csea_ros').is_dir() and root not in paths:
        env['PYTHONPATH'] = os.pathsep.join([root] + paths)
    return env


# -- parameter file ------------------------------------------------------------------------------

def graph_params(scenario: Scenario, mode: str, mcap: Path, topics: dict[str, str],
                 stats_path: Path | None = None) -> dict:
    """The --params-file of a run: the scenario for every node, plus per-node settings."""
    from ..nodes.common import LOCKSTEP_DEPTH, nest, scenario_to_values
    lockstep = mode == 'lockstep'
    shared = scenario_to_values(scenario)
    shared['use_sim_time'] = lockstep
    shared['lockstep'] = lockstep
    # Start only when every endpoint that must see step 0 is matched (see common.ReadyMarker).
    wait_for = ['pub:joint_states:3', 'pub:ground_contact:3', 'pub:imu:1',
                'sub:actuator_command:1', 'node:reference', 'node:impedance_controller',
                'node:gait_phase']
    if 'sim/ground_truth' in topics:
        wait_for.append('pub:sim/ground_truth:1')
    if lockstep:
        wait_for.append('pub:/clock:2')  # reference + recorder (plus the TimeSources)
    ready = {
        'reference': ['pub:reference:2', 'sub:/clock:1' if lockstep else 'sub:joint_states:1'],
        'impedance_controller': ['pub:actuator_command:2', 'pub:controller_state:1',
                                 'sub:joint_states:1', 'sub:reference:1',
                                 'sub:ground_contact:1'],
        'gait_phase': ['pub:gait_phase:1', 'sub:joint_states:1', 'sub:ground_contact:1'],
    }
    # real time: the plant holds the last command through a stall of up to 0.1 s before the
    # safe state (zero torque, brake released: in stance the load would fold the knee); this
    # VM shows 80-170 ms stalls even when idle (the bridge's command watchdog is 0.3 s)
    plant = {'clock_mode': mode, 'use_sim_time': False, 'wait_for': wait_for,
             'command_timeout_s': 0.1,
             'stats_path': str(stats_path or '')}
    meta = {'scenario': scenario.name, 'seed': scenario.seed, 'mode': mode,
            'duration_s': scenario.run_duration_s, 'document': scenario.document}
    recorder = {'output_path': str(mcap), 'topics': list(topics), 'types': list(topics.values()),
                'use_sim_time': lockstep, 'metadata_json': json.dumps(meta, sort_keys=True,
                                                                       default=str),
                'overwrite': True, 'discovery_timeout_s': 3.0,
                'chunk_size': 1024 * 1024,  # fewer flushes; max_chunk_interval_s bounds loss
                'qos_depth': LOCKSTEP_DEPTH if lockstep else 1000}
    # Real time on a loaded machine: a late sample must not drop a stance load (brake held).
    controller = {'fault_brake': 'release' if lockstep else 'hold'}
    # Lockstep: controller, gait_phase and reference work on stamps and /clock messages only
    # (the controller's sim time is the sample's stamp), so no TimeSource (/clock subscription)
    # for them: fewer deliveries per step.
    no_clock = {'use_sim_time': False} if lockstep else {}
    controller.update(no_clock)
    if scenario.plant == 'bridge':
        # The bridge has no start handshake: the runner starts it last, once the other nodes
        # are up; their ready markers then only involve each other and the recorder.
        ready = {'reference': ['pub:reference:2'],
                 'impedance_controller': ['pub:actuator_command:1', 'sub:reference:1'],
                 'gait_phase': ['pub:gait_phase:1']}
    doc = {'/**': {'ros__parameters': nest(shared)},
           '/impedance_controller': {'ros__parameters': {'ready_when': ready.pop(
               'impedance_controller'), **controller}},
           **{f'/{name}': {'ros__parameters': {'ready_when': cond, **no_clock}}
              for name, cond in ready.items()},
           '/recorder': {'ros__parameters': recorder}}
    if scenario.plant == 'bridge':
        from ..nodes.hardware_bridge_node import runner_parameters
        doc['/hardware_bridge'] = {'ros__parameters': nest(runner_parameters(
            scenario, stats_path=str(stats_path or ''),
            # the first SYNC once controller, gait_phase and recorder are matched
            overrides={'start.joint_states_subscribers': 3}))}
    else:
        doc['/sim_plant'] = {'ros__parameters': nest(plant)}
    return doc


# -- processes -------------------------------------------------------------------------------

@dataclass
class Child:
    name: str
    proc: subprocess.Popen
    log_path: Path
    log: IO[bytes] = field(repr=False)

    def tail(self, lines: int = 15) -> str:
        try:
            self.log.flush()
            text = self.log_path.read_text(encoding='utf-8', errors='replace')
        except OSError:
            return ''
        return '\n'.join(text.strip().splitlines()[-lines:])


def start_child(name: str, module: str, params_file: Path, log_dir: Path,
                env: dict[str, str], extra: list[str] | None = None, nice: int = 0) -> Child:
    log_path = log_dir / f'{name}.log'
    log = open(log_path, 'wb')  # noqa: SIM115 - closed in stop_children
    cmd = [sys.executable, '-m', module, '--ros-args', '--params-file', str(params_file),
           *(extra or [])]

    def lower_priority() -> None:  # in the child, before exec
        os.nice(nice)
    proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=env,
                            start_new_session=True,
                            preexec_fn=lower_priority if nice > 0 else None)
    return Child(name, proc, log_path, log)


def stop_children(children: list[Child], grace_s: float = 10.0) -> None:
    """SIGINT each live child (its process group), wait, then SIGKILL what is left."""
    for c in children:
        if c.proc.poll() is None:
            try:
                os.killpg(c.proc.pid, signal.SIGINT)
            except ProcessLookupError:
                pass
    deadline = time.monotonic() + grace_s
    for c in children:
        try:
            c.proc.wait(timeout=max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            try:
                os.killpg(c.proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            c.proc.wait(timeout=5)
    for c in children:
        c.log.close()


_CLK_TCK = os.sysconf('SC_CLK_TCK') if hasattr(os, 'sysconf') else 100


def sample_cpu(children: list[Child], into: dict[str, tuple[float, float]]) -> None:
    """CPU seconds (user + system, from /proc/<pid>/stat) and age of each live child."""
    try:
        uptime = float(Path('/proc/uptime').read_text().split()[0])
    except OSError:
        return
    for c in children:
        try:
            fields = Path(f'/proc/{c.proc.pid}/stat').read_text().rsplit(')', 1)[1].split()
        except (OSError, IndexError):
            continue
        cpu_s = (int(fields[11]) + int(fields[12])) / _CLK_TCK  # utime, stime
        alive = uptime - int(fields[19]) / _CLK_TCK  # starttime
        into[c.name] = (cpu_s, alive)


def wait_log(child: Child, text: str, deadline: float, children: list[Child]) -> None:
    """Wait until ``text`` appears in the child's log (or raise if a child died)."""
    while time.monotonic() < deadline:
        for c in children:
            if c.proc.poll() is not None:
                raise RunError(f'{c.name} exited with status {c.proc.returncode} at start:\n'
                               f'{c.tail()}', EXIT_INPUT)
        if text in child.tail(50):
            return
        time.sleep(0.05)
    raise RunError(f'{child.name} did not start in time:\n{child.tail()}', EXIT_TIMEOUT)


def run_graph(scenario: Scenario, out_dir: Path, mode: str = 'lockstep',
              extra_topics: list[str] | None = None, timeout_s: float | None = None,
              env: dict[str, str] | None = None, quiet: bool = False) -> dict[str, Any]:
    """Run the graph; returns paths and timing.  Children are always stopped."""
    out_dir.mkdir(parents=True, exist_ok=True)
    mcap = out_dir / 'run.mcap'
    if scenario.plant == 'bridge':
        mode = 'realtime'  # the bridge refuses use_sim_time
    topics = dict(RECORD_TOPICS)
    if mode != 'lockstep':
        topics.pop('/clock')
    if scenario.plant == 'bridge':
        topics['/diagnostics'] = 'diagnostic_msgs/msg/DiagnosticArray'
    for t in extra_topics or []:
        topics[t] = ''  # type unknown: the recorder resolves it (or refuses, exit 2)
    if any(v == '' for v in topics.values()):
        known = {k: v for k, v in topics.items() if v}
        topics = {**known, **{k: '' for k, v in topics.items() if not v}}
    stats = out_dir / 'plant_timing.json'
    doc = graph_params(scenario, mode, mcap, topics, stats)
    if any(v == '' for v in topics.values()):
        del doc['/recorder']['ros__parameters']['types']
    params_file = out_dir / 'params.yaml'
    params_file.write_text(yaml.safe_dump(doc, sort_keys=False), encoding='utf-8')
    env = child_env(env)
    duration = scenario.run_duration_s
    if timeout_s is None:
        timeout_s = 60.0 + (40.0 if mode == 'lockstep' else 2.0) * duration
    bridge = scenario.plant == 'bridge'

    def nice(name: str) -> int:
        """Real time: the nodes off the control path (gait_phase at <= 100 Hz, the recorder with
        its deep reliable queues) yield the CPU to plant, controller and reference."""
        return REALTIME_NICE if mode != 'lockstep' and name in ('gait_phase', 'recorder') else 0
    plant_name = 'hardware_bridge' if bridge else 'sim_plant'
    children: list[Child] = []
    t0 = time.monotonic()
    try:
        if bridge:
            # No start handshake in the bridge (its loop runs from construction): everything
            # else first, the recorder subscribed, then the bridge.
            for name in NODES[1:]:
                children.append(start_child(name, f'csea_ros.nodes.{name}_node', params_file,
                                            out_dir, env, nice=nice(name)))
            recorder = start_child('recorder', 'csea_ros.recording.recorder_node',
                                   params_file, out_dir, env, nice=nice('recorder'))
            children.append(recorder)
            wait_log(recorder, 'recording', t0 + 30.0, children)
            for c in children[:-1]:
                wait_log(c, READY_LOG, t0 + 30.0, children)
            time.sleep(BRIDGE_SETTLE_S)  # discovery among the waiting nodes
            plant = start_child(plant_name, 'csea_ros.nodes.hardware_bridge_node',
                                params_file, out_dir, env)
            children.insert(0, plant)
        else:
            plant = start_child('sim_plant', 'csea_ros.nodes.sim_plant_node', params_file,
                                out_dir, env)
            children.append(plant)
            for name in NODES[1:]:
                children.append(start_child(name, f'csea_ros.nodes.{name}_node', params_file,
                                            out_dir, env, nice=nice(name)))
            # Last, once the plant's publishers exist, so that the graph already shows the
            # topics whose type it has to discover; the plant does not start before the
            # recorder has subscribed.
            wait_log(plant, 'steps of', t0 + 30.0, children)
            recorder = start_child('recorder', 'csea_ros.recording.recorder_node',
                                   params_file, out_dir, env, nice=nice('recorder'))
            children.append(recorder)
        deadline = t0 + timeout_s
        cpu: dict[str, tuple[float, float]] = {}
        while plant.proc.poll() is None:
            sample_cpu(children, cpu)
            for c in children[1:]:
                if c.proc.poll() is not None:
                    raise RunError(f'{c.name} exited with status {c.proc.returncode} before the '
                                   f'run ended:\n{c.tail()}', EXIT_INPUT)
            if time.monotonic() > deadline:
                raise RunError(f'timeout: the run did not finish within {timeout_s:.0f} s '
                               f'(wall clock)\n{plant.tail()}', EXIT_TIMEOUT)
            time.sleep(0.05)
        wall = time.monotonic() - t0
        if plant.proc.returncode != 0:
            raise RunError(f'{plant_name} exited with status {plant.proc.returncode}:\n'
                           f'{plant.tail()}', EXIT_INPUT)
        time.sleep(0.3)  # the recorder drains what is in flight
        sample_cpu(children, cpu)
        stop_children([c for c in children if c.name != 'recorder'])
        stop_children([recorder], grace_s=20.0)
        if recorder.proc.returncode != 0:
            raise RunError(f'recorder exited with status {recorder.proc.returncode}:\n'
                           f'{recorder.tail()}', EXIT_INPUT)
    finally:
        stop_children(children)  # no-op for stopped ones; kills whatever is left
    result: dict[str, Any] = {'mcap': mcap, 'params_file': params_file, 'wall_time_s': wall,
                              'real_time_factor': duration / wall if wall > 0 else math.inf,
                              'cpu': {n: {'cpu_s': c, 'alive_s': a,
                                          'cpu_percent': 100.0 * c / a if a > 0 else None}
                                      for n, (c, a) in cpu.items()}}
    if stats is not None and stats.is_file():
        result['plant_timing'] = json.loads(stats.read_text())
    return result


# -- analysis --------------------------------------------------------------------------------

def run_columns(run: Any, scenario: Scenario) -> dict[str, np.ndarray]:
    """Columns of :data:`LOG_COLUMNS` from a recorded run, one row per control step.

    The rows are the ``actuator_command`` samples (one per step, stamped with the sample k T they
    answer); the state, reference, contact and controller figures of the same stamp are joined
    to them (lockstep: exact stamps; real time: the reference sample in use, carried forward by
    its age like the controller does).  Duplicates (a start-up resend) are dropped.
    """
    from ..model.latency import advance_reference
    from ..nodes.impedance_controller_node import reference_from_msg  # noqa: F401
    from ..nodes.sim_plant_node import GROUND_TRUTH_FIELDS

    def stamps(topic: str) -> np.ndarray:
        return run.series(topic, 'header.stamp')[1].astype(np.int64)

    def unique_index(st: np.ndarray) -> dict[int, int]:
        out: dict[int, int] = {}
        for i, s in enumerate(st.tolist()):
            out.setdefault(s, i)
        return out

    period = scenario.params.controller.period_s
    period_ns = int(round(1e9 / scenario.params.controller.rate_hz))
    cmd_st = stamps('actuator_command')
    steps = int(round(scenario.run_duration_s / period))
    idx_cmd = unique_index(cmd_st)
    js_st = stamps('joint_states')
    idx_js = unique_index(js_st)
    rows = sorted(s for s in idx_cmd if s in idx_js)
    realtime = bool(run.series('joint_states', 'header.stamp')[1].size and rows
                    and rows[0] >= 1e15)
    if realtime:  # relative to the plant's first sample
        t_rows = np.array(rows, dtype=np.int64) - min(rows[0], int(js_st.min()))
    else:
        t_rows = np.array(rows, dtype=np.int64)
    k = np.rint(t_rows / period_ns).astype(np.int64)
    keep = k < steps
    rows = [r for r, kp in zip(rows, keep, strict=True) if kp]
    k = k[keep]
    n = len(rows)
    cols: dict[str, np.ndarray] = {c: np.full(n, np.nan) for c in LOG_COLUMNS}
    cols['t_s'] = k * period
    cols['cycle_index'] = np.full(n, -1.0)  # rows before the first reference: no cycle
    row_cycle_period = np.full(n, math.inf)
    ic = np.array([idx_cmd[r] for r in rows], dtype=np.int64)
    ij = np.array([idx_js[r] for r in rows], dtype=np.int64)

    def take(topic: str, fieldname: str, index: np.ndarray) -> np.ndarray:
        return np.asarray(run.series(topic, fieldname)[1], dtype=float)[index]

    cols['actuator_angle_measured'] = np.asarray(run.joint('actuator', 'position')[1])[ij]
    cols['actuator_velocity_measured'] = np.asarray(run.joint('actuator', 'velocity')[1])[ij]
    cols['knee_angle_measured'] = np.asarray(run.joint('knee', 'position')[1])[ij]
    cols['brake_engage'] = take('actuator_command', 'brake_engage', ic)
    cols['torque_command'] = take('actuator_command', 'motor_torque', ic)
    cs_idx = unique_index(stamps('controller_state'))
    isx = np.array([cs_idx.get(r, -1) for r in rows], dtype=np.int64)
    for col, fld in (('fsm_state', 'fsm_state'), ('control_input', 'control_input'),
                     ('torque_impedance', 'torque_impedance'),
                     ('torque_inertia_shaping', 'torque_inertia_shaping'),
                     ('torque_friction', 'torque_friction_compensation'),
                     ('spring_torque_estimate', 'spring_torque_estimate'),
                     ('storage_function', 'storage_function')):
        vals = np.asarray(run.series('controller_state', fld)[1], dtype=float)
        cols[col] = np.where(isx >= 0, vals[np.maximum(isx, 0)], np.nan)
    total = cols['torque_impedance'] + cols['torque_inertia_shaping'] + cols['torque_friction']
    cols['saturated'] = (np.abs(total) > scenario.params.actuator.torque_limit_nm).astype(float)
    gc_idx = unique_index(stamps('ground_contact'))
    contact = np.asarray(run.series('ground_contact', 'contact')[1], dtype=float)
    if realtime and contact.size:
        # real time: contact comes on change plus a heartbeat: the newest at or before the row
        gc_st = stamps('ground_contact')
        order_gc = np.argsort(gc_st, kind='stable')
        j = np.searchsorted(gc_st[order_gc], np.array(rows, dtype=np.int64), side='right') - 1
        cols['ground_contact'] = np.where(j >= 0, contact[order_gc[np.maximum(j, 0)]], np.nan)
    else:
        cols['ground_contact'] = np.array([contact[gc_idx[r]] if r in gc_idx else np.nan
                                           for r in rows])
    # reference: same stamp, else the newest one before, carried forward by its age
    ref_st = stamps('reference')
    ref_fields = ('knee_angle', 'knee_velocity', 'knee_acceleration', 'knee_torque',
                  'knee_torque_rate', 'knee_torque_accel', 'actuator_angle',
                  'actuator_velocity', 'actuator_acceleration', 'progress', 'cycle_period_s')
    ref = {f: np.asarray(run.series('reference', f)[1], dtype=float) for f in ref_fields}
    order = np.argsort(ref_st, kind='stable')
    sorted_st = ref_st[order]
    from ..model.control import ReferencePoint
    for i, r in enumerate(rows):
        j = int(np.searchsorted(sorted_st, r, side='right')) - 1
        if j < 0:
            continue
        m = int(order[j])
        per = ref['cycle_period_s'][m]
        rp = ReferencePoint((ref['knee_angle'][m], ref['knee_velocity'][m],
                             ref['knee_acceleration'][m]),
                            (ref['knee_torque'][m], ref['knee_torque_rate'][m],
                             ref['knee_torque_accel'][m]),
                            (ref['actuator_angle'][m], ref['actuator_velocity'][m],
                             ref['actuator_acceleration'][m]),
                            ref['progress'][m], per if per > 0 else math.inf)
        rp = advance_reference(rp, (r - int(sorted_st[j])) * 1e-9)
        row_cycle_period[i] = rp.cycle_period_s
        cols['knee_angle_d'][i], cols['knee_velocity_d'][i] = rp.knee[0], rp.knee[1]
        (cols['actuator_angle_d'][i], cols['actuator_velocity_d'][i],
         cols['actuator_acceleration_d'][i]) = rp.actuator
        cols['torque_ext_d'][i] = rp.torque[0]
        cols['progress'][i] = rp.progress
        cols['cycle_index'][i] = (np.floor(cols['t_s'][i] / rp.cycle_period_s)
                                  if math.isfinite(rp.cycle_period_s) else 0.0)
    # ground truth (the plant's true state)
    if 'sim/ground_truth' in [t.lstrip('/') for t in run.topics] or \
            '/sim/ground_truth' in run.topics:
        data = [np.asarray(run.series('sim/ground_truth', f'data[{i}]')[1], dtype=float)
                for i in range(len(GROUND_TRUTH_FIELDS))]
        truth = dict(zip(GROUND_TRUTH_FIELDS, data, strict=True))
        if realtime and 'stamp_sec' in truth:
            # real time: the plant's step count is not the row's period index (late ticks,
            # the bridge's SYNC timing); the truth carries the stamp of its joint state
            t_st = (truth['stamp_sec'].astype(np.int64) * 1_000_000_000
                    + truth['stamp_nanosec'].astype(np.int64))
            st_idx = unique_index(t_st)
            ig = np.array([st_idx.get(r, -1) for r in rows], dtype=np.int64)
        else:
            step_idx: dict[int, int] = {}
            for i, s in enumerate(truth['step'].astype(np.int64).tolist()):
                step_idx.setdefault(s, i)
            ig = np.array([step_idx.get(int(kk), -1) for kk in k], dtype=np.int64)
        ok = ig >= 0
        for col, fld in (('actuator_angle', 'actuator_angle'),
                         ('actuator_velocity', 'actuator_velocity'),
                         ('knee_angle', 'knee_angle'), ('knee_velocity', 'knee_velocity'),
                         ('brake_locked', 'brake_locked'),
                         ('brake_activation', 'brake_activation'),
                         ('spring_torque', 'spring_torque'), ('load_torque', 'load_torque'),
                         ('disturbance_torque', 'disturbance_torque')):
            cols[col] = np.where(ok, truth[fld][np.maximum(ig, 0)], np.nan)
    else:  # no ground truth: the measured state stands in
        cols['actuator_angle'] = cols['actuator_angle_measured']
        cols['actuator_velocity'] = cols['actuator_velocity_measured']
        cols['knee_angle'] = cols['knee_angle_measured']
    if realtime:
        return hold_on_grid(cols, k, steps, period, row_cycle_period)
    return cols


def hold_on_grid(cols: dict[str, np.ndarray], k: np.ndarray, steps: int, period_s: float,
                 cycle_period_s: np.ndarray) -> dict[str, np.ndarray]:
    """Real time: the rows on the control-period grid k T (k = 0 .. steps - 1 from the plant's
    first sample), each grid point the newest complete row at or before it (zero-order hold, as
    the plant holds a command until the next one).  A real-time controller answers fewer samples
    than the plant takes (best-effort newest-only input, stalls), so the raw rows have gaps; the
    evaluation expects one row per period.  Complete = every column the evaluation needs is
    finite (rows before the first reference are left out); grid points before the first
    complete row are dropped, none is held past the last row by more than one period (except
    into the last END_HOLD_PERIODS periods or END_HOLD_S of the run, which the plant ends
    without waiting for answers, maybe after a stall).  Every held row keeps its own error
    (truth and reference at its stamp), so holding adds no error; missed periods are in
    ``graph.plant_timing``."""
    from ..model.evaluation import REQUIRED_COLUMNS
    need = [c for c in REQUIRED_COLUMNS if c in cols and c != 'cycle_index']
    ok = np.ones(k.size, dtype=bool)
    for c in need:
        ok &= np.isfinite(np.asarray(cols[c], dtype=float))
    src = np.flatnonzero(ok)
    if src.size == 0:
        return cols
    ks = k[src]
    grid = np.arange(steps, dtype=np.int64)
    j = np.searchsorted(ks, grid, side='right') - 1
    # the plant stops within a period of the end, its last samples unanswered: the last row is
    # held to the end of the run when it is that close (a gap inside the run is not filled)
    end_hold = max(END_HOLD_PERIODS, int(math.ceil(END_HOLD_S / period_s)))
    tail = steps - 1 if ks[-1] >= steps - 1 - end_hold else ks[-1] + 1
    keep = (j >= 0) & (grid <= tail)
    sel = src[j[keep]]
    out = {c: np.asarray(v)[sel] for c, v in cols.items()}
    out['t_s'] = grid[keep] * period_s
    per = np.asarray(cycle_period_s, dtype=float)[sel]
    periodic = np.isfinite(per) & (per > 0)
    out['cycle_index'] = np.where(periodic, np.floor(out['t_s'] / np.where(periodic, per, 1.0)),
                                  0.0)
    return out


def analyse(mcap: Path, scenario: Scenario) -> tuple[dict, RunLog, Any]:
    """Summary (csea-sim keys) and the column log of a recorded run."""
    from ..analysis.bag import read_run
    from ..model.simulation import summarise
    run = read_run(mcap)
    cols = run_columns(run, scenario)
    log = RunLog(cols, scenario.params.controller.period_s, scenario)
    return summarise(log), log, run


# -- command line ----------------------------------------------------------------------------

def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog='csea-run', description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--scenario', default='thesis_sim',
                    help='scenario name in config/scenarios or a path to a YAML file')
    ap.add_argument('--set', dest='sets', action='append', default=[], metavar='KEY=VALUE')
    ap.add_argument('--seed', type=int, default=None)
    ap.add_argument('--out', type=Path, default=None,
                    help='run directory (default runs/<scenario>-<time>/)')
    ap.add_argument('--json', type=Path, default=None, help='also write the summary here')
    ap.add_argument('--mode', choices=('lockstep', 'realtime'), default='lockstep')
    ap.add_argument('--record', action='append', default=[], metavar='TOPIC',
                    help='record this topic too (its type is discovered)')
    ap.add_argument('--timeout', type=float, default=None, help='wall-clock guard (s)')
    ap.add_argument('--no-plot', action='store_true')
    ap.add_argument('--list', action='store_true', help='list the scenarios and exit')
    args = ap.parse_args(argv)
    if args.list:
        print('\n'.join(list_scenarios()))
        return 0
    try:
        scenario = load_scenario(args.scenario, parse_set(args.sets), args.seed)
    except (ParameterError, OSError, ValueError) as exc:
        print(f'csea-run: {exc}', file=sys.stderr)
        return EXIT_INPUT
    out = args.out or Path('runs') / f"{scenario.name}-{time.strftime('%Y%m%d-%H%M%S')}"
    mode = 'realtime' if scenario.plant == 'bridge' else args.mode
    if mode != args.mode:
        print(f'csea-run: plant {scenario.plant}: real time (the bridge has no sim time)')
    try:
        result = run_graph(scenario, out, mode, args.record, args.timeout)
        summary, log, run = analyse(result['mcap'], scenario)
    except RunError as exc:
        print(f'csea-run: {exc}\n  logs: {out}', file=sys.stderr)
        return exc.code
    summary['wall_time_s'] = result['wall_time_s']
    summary['real_time_factor'] = result['real_time_factor']
    summary['graph'] = {'mode': mode, 'plant': scenario.plant, 'message_counts': run.message_counts,
                        'complete': run.complete,
                        'plant_timing': result.get('plant_timing'), 'cpu': result.get('cpu')}
    from .sim import format_summary, write_plot
    print(format_summary(summary))
    print(f'  graph ({mode}, {scenario.plant}): wall time {result["wall_time_s"]:.2f} s, '
          f'real-time factor {result["real_time_factor"]:.2f}')
    paths = [out / 'summary.json'] + ([args.json] if args.json else [])
    for p in paths:
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(json.dumps(summary, indent=2, default=str) + '\n', encoding='utf-8')
        print(f'  summary: {p}')
    if not args.no_plot:
        print(f'  plot: {write_plot(log, out / "plot.png")}')
    print(f'  mcap: {result["mcap"]}')
    print(f'  run directory: {out}')
    return EXIT_STABLE if summary['stable'] else EXIT_UNSTABLE


if __name__ == '__main__':
    sys.exit(main())
