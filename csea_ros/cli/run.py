"""csea-run: run a scenario through the ROS graph (its nodes in separate or shared processes) and
analyse it.

    csea-run --scenario thesis_sim [--set key=value ...] [--seed N] [--out DIR] [--json PATH]
             [--mode lockstep|realtime] [--compose GROUPS] [--sim-devices process|bridge]
             [--record TOPIC ...] [--timeout S] [--quiet]
    ros2 run csea_ros csea-run --scenario thesis_sim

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

With ``--sim-devices process`` (the default) the bridge's simulated devices run in a
``sim_devices`` process of their own on the loopback CAN bus ``csea_udp`` (a free port per run)
and the bridge opens the IMU's pty through ``DIR/imu_pty``; the devices end the run (their log
line ``simulated run finished``) and the bridge is stopped first.

``--compose GROUPS`` (:mod:`csea_ros.cli.compose`) puts nodes into shared ``knee_container``
processes (:mod:`csea_ros.nodes.container`); the nodes and topics stay the same.  A group is
named ``a+b`` (its log ``a+b.log``, its CPU in the summary); ``--pause NODE`` stops the whole
process the node is in.

Sweep scenarios (``bench_sine``, ``bench_gait``) run the scenario's own single value (the value
in its ``reference`` section, changed with ``--set``); ``csea-sim`` runs the sweeps in process.

While it runs, csea-run shows its progress on stderr (:mod:`csea_ros.cli.progress`): on a
terminal a live line (simulated time of the total, wall time, real-time factor, FSM state, the
worst knee and actuator error so far), otherwise a plain line every 10 s; every node's warnings
and errors (a safe state names its fault) as they happen.  ``--quiet`` turns it off.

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

import yaml

from ..analysis.columns import RECORD_TOPICS, run_columns
from ..model.scenario import Scenario
from ..model.simulation import RunLog
from .compose import DEFAULT as DEFAULT_COMPOSE
from .compose import Group, arrangement, group_of
from .progress import LogFollower, RunProgress
from .scenario_args import add_scenario_arguments, scenario_from_args

NODES = ('sim_plant', 'reference', 'impedance_controller', 'gait_phase')
EXIT_STABLE, EXIT_UNSTABLE, EXIT_INPUT, EXIT_TIMEOUT = 0, 1, 2, 3
# Every node logs this once its ready marker is up (common.ReadyMarker); the bridge is started
# after it plus BRIDGE_SETTLE_S.
READY_LOG = 'ready: '
BRIDGE_SETTLE_S = 1.0
REALTIME_NICE = 5
# SCHED_FIFO priority of plant / bridge and controller (ros2_control's controller manager uses
# 50); 0 = normal scheduling.  Without CAP_SYS_NICE the nodes warn and run normally.
DEFAULT_RT_PRIORITY = 50
LOCKSTEP_CLOCK_PERIOD_S = 0.01  # /clock at 100 Hz of sim time (rosbag2 plays it at 40 Hz)
# where a bridge scenario's simulated devices run (run_graph's sim_devices)
SIM_DEVICES = ('process', 'bridge')
# csea_ros.nodes.sim_devices_node's log lines (not imported: that module imports rclpy)
SIM_UP_LOG, RUN_OVER_LOG = 'simulated devices up', 'simulated run finished'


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
                 stats_path: Path | None = None,
                 realtime_priority: int = DEFAULT_RT_PRIORITY, sim_devices: str = 'bridge',
                 imu_link: Path | None = None, can_port: int | None = None) -> dict:
    """The --params-file of a run: the scenario for every node, plus per-node settings.

    ``realtime_priority`` (SCHED_FIFO, 0 = off) goes to the plant (or the bridge) and the
    controller; in lockstep also to the recorder (the plant waits for the recorder's progress,
    and with the loop at FIFO alone the recorder's DDS threads starved: sustained real-time
    factor 0.59 against 1.0 with the recorder at the same priority, measured); in real time
    one below it to the reference (its segments reach ``reference_horizon_s`` ahead, so a
    starved reference costs nothing until then; the priority keeps it well inside that).
    gait_phase keeps normal priority and takes the CPU the loop leaves."""
    from ..nodes.common import LOCKSTEP_DEPTH, nest, scenario_to_values
    lockstep = mode == 'lockstep'
    shared = scenario_to_values(scenario)
    shared['use_sim_time'] = lockstep
    shared['lockstep'] = lockstep
    shared['clock_period_s'] = LOCKSTEP_CLOCK_PERIOD_S  # sim_plant and reference agree
    # Start only when every endpoint that must see step 0 is matched (see common.ReadyMarker).
    wait_for = ['pub:joint_states:3', 'pub:ground_contact:3', 'pub:imu:1',
                'sub:actuator_command:1', 'node:reference', 'node:impedance_controller',
                'node:gait_phase']
    if 'sim/ground_truth' in topics:
        wait_for.append('pub:sim/ground_truth:1')
    if lockstep:
        wait_for.append('pub:/clock:2')  # reference + recorder (plus the TimeSources)
    if scenario.session is not None:
        wait_for.append('node:example_hlc')
    ready = {
        'reference': ['pub:reference_trajectory:2',
                      'sub:/clock:1' if lockstep else 'sub:joint_states:1'],
        'impedance_controller': ['pub:actuator_command:2', 'pub:controller_state:1',
                                 'pub:reference:1', 'sub:joint_states:1',
                                 'sub:reference_trajectory:1', 'sub:ground_contact:1'],
        'gait_phase': ['pub:gait_phase:1', 'sub:joint_states:1', 'sub:ground_contact:1'],
    }
    # real time: the plant evaluates the command's law until its horizon, then goes passive
    # (csea_ros.model.device_law); this VM shows 80-170 ms stalls even when idle
    plant = {'clock_mode': mode, 'use_sim_time': False, 'wait_for': wait_for,
             'realtime_priority': realtime_priority,
             'stats_path': str(stats_path or '')}
    meta = {'scenario': scenario.name, 'seed': scenario.seed, 'mode': mode,
            'duration_s': scenario.run_duration_s, 'document': scenario.document}
    recorder = {'output_path': str(mcap), 'topics': list(topics), 'types': list(topics.values()),
                'use_sim_time': lockstep, 'metadata_json': json.dumps(meta, sort_keys=True,
                                                                       default=str),
                'overwrite': True, 'discovery_timeout_s': 3.0,
                'chunk_size': 1024 * 1024,  # fewer flushes; max_chunk_interval_s bounds loss
                'qos_depth': LOCKSTEP_DEPTH if lockstep else 1000,
                'realtime_priority': realtime_priority if lockstep else 0}
    # Real time on a loaded machine: a late sample must not drop a stance load (brake held).
    controller = {'fault_brake': 'release' if lockstep else 'hold',
                  'realtime_priority': realtime_priority}
    # Lockstep: controller, gait_phase and reference work on stamps and /clock messages only
    # (the controller's sim time is the sample's stamp), so no TimeSource (/clock subscription)
    # for them: fewer deliveries per step.
    no_clock = {'use_sim_time': False} if lockstep else {}
    controller.update(no_clock)
    if scenario.plant == 'bridge':
        # The bridge has no start handshake: the runner starts it last, once the other nodes
        # are up; their ready markers then only involve each other and the recorder.
        ready = {'reference': ['pub:reference_trajectory:2'],
                 'impedance_controller': ['pub:actuator_command:1',
                                          'sub:reference_trajectory:1'],
                 'gait_phase': ['pub:gait_phase:1']}
    doc = {'/**': {'ros__parameters': nest(shared)},
           '/impedance_controller': {'ros__parameters': {'ready_when': ready.pop(
               'impedance_controller'), **controller}},
           **{f'/{name}': {'ros__parameters': {'ready_when': cond, **no_clock}}
              for name, cond in ready.items()},
           '/recorder': {'ros__parameters': recorder}}
    # one below the loop: the controller preempts the reference, never the other way round
    doc['/reference']['ros__parameters']['realtime_priority'] = (
        0 if lockstep or realtime_priority <= 1 else realtime_priority - 1)
    if scenario.session is not None:
        # the session: the example high-level controller drives the reference's interface, the
        # reference follows the person's heel strikes from gait_phase
        from ..gait.person import session_to_mapping
        ref = doc['/reference']['ros__parameters']
        ref['high_level'] = {'enabled': True,
                             'follow_person': bool(scenario.session.follow_person)}
        ref['ready_when'] = ref['ready_when'] + ['sub:gait_phase:1']
        doc['/example_hlc'] = {'ros__parameters': {
            'ready_when': ['sub:high_level/state:1'], 'use_sim_time': lockstep,
            'plan_yaml': json.dumps(session_to_mapping(scenario.session))}}
    if scenario.plant == 'bridge':
        from ..hardware.can_udp import DEFAULT_GROUP, INTERFACE, free_port
        from ..nodes.hardware_bridge_node import runner_parameters
        # the first SYNC once controller, gait_phase and recorder are matched
        bridge: dict[str, Any] = {'start.joint_states_subscribers': 3,
                                  'realtime_priority': realtime_priority}
        if sim_devices == 'process':
            # the devices in their own process, on a bus of this run's own (a free port)
            link = str(imu_link or 'imu_pty')
            # GROUP:PORT, not a bare port: a params file or -p would read that as an integer
            bus = {'can.interface': INTERFACE,
                   'can.channel': f'{DEFAULT_GROUP}:{can_port or free_port()}'}
            doc['/sim_devices'] = {'ros__parameters': nest(runner_parameters(
                scenario, overrides={**bus, 'imu_link': link,
                                     'realtime_priority': realtime_priority}))}
            # the bridge as on the rig: no simulated world in its process, ground contact
            # from the devices' world
            bridge.update(bus, simulated_devices=False, publish_ground_contact=False)
            bridge['serial.port'] = link
        doc['/hardware_bridge'] = {'ros__parameters': nest(runner_parameters(
            scenario, stats_path=str(stats_path or ''), overrides=bridge))}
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


@dataclass(frozen=True)
class PauseSchedule:
    """Fault injection: stop one node's process (SIGSTOP of its process group) for ``pause_s``,
    ``count`` times, ``every_s`` apart, the first ``start_s`` after the plant starts its loop,
    as the operating system does to any process of a machine without PREEMPT_RT."""

    node: str
    pause_s: float
    count: int = 1
    every_s: float = 1.37
    start_s: float = 1.0

    @staticmethod
    def parse(text: str) -> PauseSchedule:
        """NODE:PAUSE_S[:COUNT[:EVERY_S[:START_S]]], e.g. ``impedance_controller:0.2:6``."""
        parts = text.split(':')
        if not 2 <= len(parts) <= 5:
            raise ValueError(f'--pause {text!r}: expected NODE:PAUSE_S[:COUNT[:EVERY_S[:START_S]]]')
        try:
            nums = [float(x) for x in parts[1:]]
        except ValueError:
            raise ValueError(f'--pause {text!r}: PAUSE_S, COUNT, EVERY_S, START_S are numbers') \
                from None
        sched = PauseSchedule(parts[0], nums[0], *(
            [int(nums[1])] if len(nums) > 1 else []), *nums[2:])
        if not (0 < sched.pause_s <= 10 and 1 <= sched.count <= 1000
                and sched.every_s > sched.pause_s and sched.start_s >= 0):
            raise ValueError(f'--pause {text!r}: need 0 < PAUSE_S <= 10, 1 <= COUNT <= 1000, '
                             f'EVERY_S > PAUSE_S, START_S >= 0')
        return sched

    def due(self, since_start_s: float, done: int) -> bool:
        return done < self.count and since_start_s >= self.start_s + done * self.every_s


def pause_child(child: Child, pause_s: float) -> tuple[float, float]:
    """SIGSTOP the child's process group for ``pause_s``; (start, measured length) in
    monotonic seconds."""
    t0 = time.monotonic()
    os.killpg(child.proc.pid, signal.SIGSTOP)
    try:
        time.sleep(pause_s)
    finally:
        os.killpg(child.proc.pid, signal.SIGCONT)
    return t0, time.monotonic() - t0


_PR_SET_PDEATHSIG = 1  # linux/prctl.h


def _end_with_parent(parent_pid: int) -> None:
    """In the child before exec: SIGTERM when csea-run ends, however it ends (SIGKILL, a closed
    terminal): the node then shuts down in order (motor off, recording closed) instead of
    running on as an orphan on the domain.  Linux only; elsewhere a no-op."""
    try:
        import ctypes
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)
    except (OSError, AttributeError):
        return
    if os.getppid() != parent_pid:  # the parent died before the prctl
        os.kill(os.getpid(), signal.SIGTERM)


def start_child(name: str, module: str, params_file: Path, log_dir: Path,
                env: dict[str, str], extra: list[str] | None = None, nice: int = 0,
                args: list[str] | None = None) -> Child:
    """``python -m module [args] --ros-args --params-file F [extra]`` in its own session,
    logging to ``log_dir/<name>.log``."""
    log_path = log_dir / f'{name}.log'
    log = open(log_path, 'wb')  # noqa: SIM115 - closed in stop_children
    cmd = [sys.executable, '-m', module, *(args or []), '--ros-args', '--params-file',
           str(params_file), *(extra or [])]
    parent = os.getpid()

    def before_exec() -> None:  # in the child
        _end_with_parent(parent)
        if nice > 0:
            os.nice(nice)
    proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=env,
                            start_new_session=True, preexec_fn=before_exec)
    return Child(name, proc, log_path, log)


def start_group(group: Group, params_file: Path, log_dir: Path, env: dict[str, str],
                nice: int = 0) -> Child:
    """One process of the graph: a node's own executable, or ``knee_container`` hosting the
    group's nodes in their order."""
    from ..nodes.container import COMPOSABLE
    if group.composed:
        return start_child(group.name, 'csea_ros.nodes.container', params_file, log_dir, env,
                           nice=nice, args=list(group.nodes))
    name = group.nodes[0]
    return start_child(group.name, COMPOSABLE.get(name, f'csea_ros.nodes.{name}_node'),
                       params_file, log_dir, env, nice=nice)


# the node names of a csea-run graph (what a second launch on the same domain would meet)
GRAPH_NODE_NAMES = ('sim_plant', 'hardware_bridge', 'reference', 'impedance_controller',
                    'gait_phase', 'recorder', 'sim_devices')


def running_graph_nodes(env: dict[str, str], discovery_s: float = 0.7) -> list[str]:
    """Nodes of a csea_ros graph already on the children's DDS domain (a probe process: this
    one never initialises rclpy).  Empty when none, or when the probe cannot run."""
    probe = ('import json, time, rclpy\n'
             'rclpy.init()\n'
             'n = rclpy.create_node("csea_run_probe")\n'
             f'end = time.monotonic() + {discovery_s!r}\n'
             'while time.monotonic() < end:\n'
             '    rclpy.spin_once(n, timeout_sec=0.05)\n'
             'print(json.dumps(sorted(set(n.get_node_names()))))\n')
    try:
        r = subprocess.run([sys.executable, '-c', probe], env=env, capture_output=True,
                           text=True, timeout=30)
        names = json.loads(r.stdout.strip().splitlines()[-1]) if r.returncode == 0 else []
    except (OSError, subprocess.TimeoutExpired, ValueError, IndexError):
        return []
    return [n for n in names if n in GRAPH_NODE_NAMES]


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


def wait_log(child: Child, text: str, deadline: float, children: list[Child],
             count: int = 1) -> None:
    """Wait until ``text`` appears ``count`` times in the child's log (a container logs one
    ready line per node), or raise if a child died."""
    while time.monotonic() < deadline:
        for c in children:
            if c.proc.poll() is not None:
                raise RunError(f'{c.name} exited with status {c.proc.returncode} at start:\n'
                               f'{c.tail()}', EXIT_INPUT)
        try:
            child.log.flush()
            found = child.log_path.read_text(encoding='utf-8', errors='replace').count(text)
        except OSError:
            found = 0
        if found >= count:
            return
        time.sleep(0.05)
    raise RunError(f'{child.name} did not start in time:\n{child.tail()}', EXIT_TIMEOUT)


def run_graph(scenario: Scenario, out_dir: Path, mode: str = 'lockstep',
              extra_topics: list[str] | None = None, timeout_s: float | None = None,
              env: dict[str, str] | None = None, quiet: bool = False,
              realtime_priority: int = DEFAULT_RT_PRIORITY,
              pauses: list[PauseSchedule] | None = None,
              progress: RunProgress | None = None,
              compose: str | None = None,
              sim_devices: str = 'process') -> dict[str, Any]:
    """Run the graph; returns paths and timing.  Children are always stopped.  ``pauses``
    stop nodes for a while during the run (fault injection; the measured pauses are in the
    result's ``pauses``).  ``progress`` is fed the nodes' new log lines while the run runs.
    ``compose``: which nodes share a process (:mod:`csea_ros.cli.compose`; None = the default
    of the mode); ValueError for a bad one, before anything starts.  ``sim_devices`` (bridge
    scenarios): ``process`` = the simulated EPOS and IMU in a ``sim_devices`` process of their
    own on the loopback CAN bus ``csea_udp`` (the bridge's CPU and timing are its own, as on
    the rig), ``bridge`` = inside the bridge's process on python-can's virtual bus."""
    if sim_devices not in SIM_DEVICES:
        raise ValueError(f'sim_devices: one of {SIM_DEVICES}, got {sim_devices!r}')
    out_dir.mkdir(parents=True, exist_ok=True)
    mcap = out_dir / 'run.mcap'
    if scenario.plant == 'bridge':
        mode = 'realtime'  # the bridge refuses use_sim_time
    topics = dict(RECORD_TOPICS)
    if scenario.session is not None:
        topics['high_level/state'] = 'csea_msgs/msg/HighLevelState'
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
    doc = graph_params(scenario, mode, mcap, topics, stats, realtime_priority,
                       sim_devices=sim_devices, imu_link=out_dir / 'imu_pty')
    if any(v == '' for v in topics.values()):
        del doc['/recorder']['ros__parameters']['types']
    params_file = out_dir / 'params.yaml'
    params_file.write_text(yaml.safe_dump(doc, sort_keys=False), encoding='utf-8')
    env = child_env(env)
    busy = running_graph_nodes(env)
    if busy:
        raise RunError(f'ROS_DOMAIN_ID {env["ROS_DOMAIN_ID"]} already has a graph running '
                       f'(nodes {", ".join(busy)}): stop it or use another ROS_DOMAIN_ID',
                       EXIT_INPUT)
    duration = scenario.run_duration_s
    if timeout_s is None:
        timeout_s = 60.0 + (40.0 if mode == 'lockstep' else 2.0) * duration
    bridge = scenario.plant == 'bridge'

    plant_name = 'hardware_bridge' if bridge else 'sim_plant'
    extra = ('example_hlc',) if scenario.session is not None else ()
    groups = arrangement(compose or DEFAULT_COMPOSE[mode], plant_name, extra)
    plant_group, recorder_group = group_of(groups, plant_name), group_of(groups, 'recorder')

    def nice(group: Group) -> int:
        """Real time: the nodes off the control path (gait_phase at <= 100 Hz, the recorder with
        its deep reliable queues) yield the CPU to plant, controller and reference."""
        off_path = all(n in ('gait_phase', 'recorder') for n in group.nodes)
        return REALTIME_NICE if mode != 'lockstep' and off_path else 0

    def start(group: Group) -> Child:
        return start_group(group, params_file, out_dir, env, nice=nice(group))

    def ready_lines(group: Group) -> int:
        """Ready lines to wait for before the bridge starts: one per node with a ready marker,
        except the reference's when the controller it waits for starts with the bridge."""
        waits = {'reference', 'impedance_controller', 'gait_phase'}
        if 'impedance_controller' in plant_group.nodes:
            waits.discard('reference')
        return sum(n in waits for n in group.nodes)
    children: list[Child] = []
    devices: Child | None = None  # the bridge's simulated devices in a process of their own
    injected: list[dict[str, Any]] = []
    t0 = time.monotonic()
    try:
        if bridge:
            # No start handshake in the bridge (its loop runs from construction): everything
            # else first, the recorder subscribed, then the bridge (in a group, the bridge
            # waits for its joint_states subscribers: start.joint_states_subscribers).
            for g in groups:
                if g is not plant_group:
                    children.append(start(g))
            by_group = dict(zip([g for g in groups if g is not plant_group], children,
                                strict=True))
            if recorder_group is not plant_group:
                wait_log(by_group[recorder_group], 'recording', t0 + 30.0, children)
            for g, c in by_group.items():
                wait_log(c, READY_LOG, t0 + 30.0, children, count=ready_lines(g))
            if sim_devices == 'process':
                devices = start_child('sim_devices', 'csea_ros.nodes.sim_devices_node',
                                      params_file, out_dir, env)
                children.append(devices)
                wait_log(devices, SIM_UP_LOG, t0 + 30.0, children)
            time.sleep(BRIDGE_SETTLE_S)  # discovery among the waiting nodes
            plant = start(plant_group)
            children.insert(0, plant)
        else:
            plant = start(plant_group)
            children.append(plant)
            for g in groups:
                if g is not plant_group and g is not recorder_group:
                    children.append(start(g))
            # Last, once the plant's publishers exist, so that the graph already shows the
            # topics whose type it has to discover; the plant does not start before the
            # recorder has subscribed.
            if recorder_group is not plant_group:
                wait_log(plant, 'steps of', t0 + 30.0, children)
                children.append(start(recorder_group))
        recorder = next(c for c in children if 'recorder' in c.name.split('+'))
        deadline = t0 + timeout_s
        cpu: dict[str, tuple[float, float]] = {}
        # a pause stops a node's process: every node composed with it stops too
        by_name = {n: c for c in children for n in c.name.split('+')}
        pauses = list(pauses or [])
        for p in pauses:
            if p.node not in by_name:
                raise RunError(f'--pause: no node {p.node!r} in this graph (one of '
                               f'{", ".join(sorted(by_name))})', EXIT_INPUT)
        done = [0] * len(pauses)
        loop_start: float | None = None
        follow = {c.name: LogFollower(c.log_path) for c in children} if progress else {}
        def running() -> bool:
            if devices is None:
                return plant.proc.poll() is None
            if devices.proc.poll() is not None:
                raise RunError(f'sim_devices exited with status {devices.proc.returncode} '
                               f'before the run ended:\n{devices.tail()}', EXIT_INPUT)
            return RUN_OVER_LOG not in devices.tail(20)
        while running():
            for name, f in follow.items():
                progress.feed(name, f.lines())  # type: ignore[union-attr]
            if pauses and loop_start is None and any(
                    t in plant.tail(40) for t in ('starting', 'loop started')):
                loop_start = time.monotonic()
            if loop_start is not None:
                for i, p in enumerate(pauses):
                    if p.due(time.monotonic() - loop_start, done[i]):
                        t_p, length = pause_child(by_name[p.node], p.pause_s)
                        injected.append({'node': p.node, 'process': by_name[p.node].name,
                                         'start_s': t_p - loop_start,
                                         'start_unix_ns': time.time_ns() - int(length * 1e9),
                                         'pause_s': length})
                        done[i] += 1
            sample_cpu(children, cpu)
            for c in children[1:] if devices is None else children:
                if c.proc.poll() is not None:
                    raise RunError(f'{c.name} exited with status {c.proc.returncode} before the '
                                   f'run ended:\n{c.tail()}', EXIT_INPUT)
            if time.monotonic() > deadline:
                raise RunError(f'timeout: the run did not finish within {timeout_s:.0f} s '
                               f'(wall clock)\n{plant.tail()}', EXIT_TIMEOUT)
            time.sleep(0.05)
        wall = time.monotonic() - t0
        for name, f in follow.items():
            progress.feed(name, f.lines())  # type: ignore[union-attr]
        if devices is not None:  # the bridge first: its orderly shutdown talks to the drive
            sample_cpu(children, cpu)
            stop_children([plant])
        if plant.proc.returncode != 0:
            raise RunError(f'{plant.name} exited with status {plant.proc.returncode}:\n'
                           f'{plant.tail()}', EXIT_INPUT)
        if progress is not None:
            progress.finished()
        time.sleep(0.3)  # the recorder drains what is in flight
        sample_cpu(children, cpu)
        stop_children([c for c in children if c is not recorder])
        stop_children([recorder], grace_s=20.0)
        if recorder.proc.returncode != 0:
            raise RunError(f'recorder exited with status {recorder.proc.returncode}:\n'
                           f'{recorder.tail()}', EXIT_INPUT)
    finally:
        stop_children(children)  # no-op for stopped ones; kills whatever is left
        split_group_logs(out_dir, groups)
    result: dict[str, Any] = {'mcap': mcap, 'params_file': params_file, 'wall_time_s': wall,
                              'real_time_factor': duration / wall if wall > 0 else math.inf,
                              'cpu': {n: {'cpu_s': c, 'alive_s': a,
                                          'cpu_percent': 100.0 * c / a if a > 0 else None}
                                      for n, (c, a) in cpu.items()},
                              'pauses': injected,
                              'processes': [g.name for g in groups]
                              + (['sim_devices'] if devices is not None else [])}
    if stats is not None and stats.is_file():
        result['plant_timing'] = json.loads(stats.read_text())
    return result


def split_group_logs(log_dir: Path, groups: list[Group]) -> None:
    """One log per node also for composed nodes: ``<node>.log`` gets the lines of
    ``<group>.log`` that name the node (ROS log lines ``[LEVEL] [time] [node]: ...``, our
    ``[node] error: ...``); lines that name no node (a traceback) stay in the group's log only."""
    for g in groups:
        if not g.composed:
            continue
        try:
            text = (log_dir / f'{g.name}.log').read_text(encoding='utf-8', errors='replace')
        except OSError:
            continue
        lines = text.splitlines(keepends=True)
        for node in g.nodes:
            tags = (f'] [{node}]: ', f'[{node}] ')
            mine = [ln for ln in lines if tags[0] in ln or ln.startswith(tags[1])]
            (log_dir / f'{node}.log').write_text(''.join(mine), encoding='utf-8')


def analyse(mcap: Path, scenario: Scenario) -> tuple[dict, RunLog, Any]:
    """Summary (csea-sim keys) and the column log of a recorded run."""
    from ..analysis.bag import read_run
    from ..model.simulation import summarise
    run = read_run(mcap)
    cols = run_columns(run, scenario)
    log = RunLog(cols, scenario.params.controller.period_s, scenario)
    if scenario.session is not None:
        # a session: cycles from the reference's progress (the cadence changes), per segment
        from ..gait.session_analysis import session_summary
        summary = session_summary(cols, scenario.params, scenario.session,
                                  scenario.stability_limit_rad, scenario.run_duration_s)
        meta = {'scenario': scenario.name, 'seed': scenario.seed,
                'duration_s': scenario.run_duration_s,
                'control_rate_hz': scenario.params.controller.rate_hz, 'samples': len(log)}
        return {**meta, **summary}, log, run
    return summarise(log), log, run


# -- command line ----------------------------------------------------------------------------

def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog='csea-run', description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    add_scenario_arguments(ap)
    ap.add_argument('--out', type=Path, default=None,
                    help='run directory (default runs/<scenario>-<time>/)')
    ap.add_argument('--json', type=Path, default=None, help='also write the summary here')
    ap.add_argument('--mode', choices=('lockstep', 'realtime'), default='lockstep')
    ap.add_argument('--record', action='append', default=[], metavar='TOPIC',
                    help='record this topic too (its type is discovered)')
    ap.add_argument('--timeout', type=float, default=None, help='wall-clock guard (s)')
    ap.add_argument('--rt-priority', type=int, default=DEFAULT_RT_PRIORITY, metavar='N',
                    help='SCHED_FIFO priority of plant/bridge and controller (lockstep: and the '
                    'recorder), 1..98; 0 = normal '
                    f'scheduling (default {DEFAULT_RT_PRIORITY}; without CAP_SYS_NICE the nodes '
                    'warn and run normally)')
    ap.add_argument('--pause', action='append', default=[], metavar='NODE:S[:N[:EVERY[:START]]]',
                    help='fault injection: stop NODE (SIGSTOP) for S seconds, N times (1), '
                    'EVERY seconds apart (1.37), the first START seconds after the loop starts '
                    '(1.0); may be repeated')
    ap.add_argument('--compose', default=None, metavar='GROUPS',
                    help='which nodes share a process (knee_container): none (every node its '
                    'own), rt (plant + impedance_controller), all, or groups such as '
                    '"plant+impedance_controller,reference+gait_phase" ("," between processes, '
                    f'"+" within one); default per mode: {DEFAULT_COMPOSE}')
    ap.add_argument('--sim-devices', choices=SIM_DEVICES, default='process',
                    help='bridge scenarios: the simulated EPOS and IMU in a process of their own '
                    'on the loopback CAN bus csea_udp (process, default: the bridge as on the '
                    'rig) or inside the bridge on the virtual bus (bridge)')
    ap.add_argument('--no-plot', action='store_true')
    ap.add_argument('--quiet', action='store_true',
                    help='no progress while the run runs (a live line on a terminal, a plain '
                    'line every 10 s otherwise, node warnings as they happen; on stderr)')
    args = ap.parse_args(argv)
    try:
        pauses = [PauseSchedule.parse(p) for p in args.pause]
    except ValueError as exc:
        print(f'csea-run: {exc}', file=sys.stderr)
        return EXIT_INPUT
    scenario = scenario_from_args('csea-run', args)
    if isinstance(scenario, int):
        return scenario
    out = args.out or Path('runs') / f"{scenario.name}-{time.strftime('%Y%m%d-%H%M%S')}"
    mode = 'realtime' if scenario.plant == 'bridge' else args.mode
    try:
        groups = arrangement(args.compose or DEFAULT_COMPOSE[mode],
                             'hardware_bridge' if scenario.plant == 'bridge' else 'sim_plant',
                             ('example_hlc',) if scenario.session is not None else ())
    except ValueError as exc:
        print(f'csea-run: {exc}', file=sys.stderr)
        return EXIT_INPUT
    if mode != args.mode:
        print(f'csea-run: plant {scenario.plant}: real time (the bridge has no sim time)')
    progress = RunProgress(scenario.run_duration_s, quiet=args.quiet,
                           limit_deg=math.degrees(scenario.stability_limit_rad))
    try:
        try:
            result = run_graph(scenario, out, mode, args.record, args.timeout,
                               realtime_priority=args.rt_priority, pauses=pauses,
                               progress=progress, compose=args.compose,
                               sim_devices=args.sim_devices)
        finally:
            progress.close()
        summary, log, run = analyse(result['mcap'], scenario)
    except RunError as exc:
        print(f'csea-run: {exc}\n  logs: {out}', file=sys.stderr)
        return exc.code
    summary['wall_time_s'] = result['wall_time_s']
    summary['real_time_factor'] = result['real_time_factor']
    summary['graph'] = {'mode': mode, 'plant': scenario.plant, 'message_counts': run.message_counts,
                        'complete': run.complete,
                        'plant_timing': result.get('plant_timing'), 'cpu': result.get('cpu'),
                        'pauses': result.get('pauses'), 'processes': result.get('processes')}
    if mode == 'realtime' and scenario.plant == 'sim_plant' and 'reference_trajectory' in \
            {t.lstrip('/') for t in run.topics}:
        # every plant sample against the recorded reference: a controller stall shows here
        from ..analysis.realtime import plant_time_figures
        period = scenario.build_reference(None).trajectory.period_s()
        # the first cycle left out, as the summary leaves it out (the start-up transient)
        rt = plant_time_figures(run, result.get('pauses'),
                                settle_s=period if math.isfinite(period) else 0.2)
        summary['plant_time'] = rt
        limit = math.degrees(scenario.stability_limit_rad)
        if rt['knee_error_max_deg'] is None or rt['knee_error_max_deg'] >= limit or \
                rt['actuator_error_max_deg'] >= limit:
            summary['stable'] = False
    from ..analysis.faults import acts, recorded_faults
    faults = recorded_faults(run)
    if faults:
        summary['faults'] = faults
        if any(acts(f) for f in faults):  # degraded or passive: not the scenario's run
            summary['stable'] = False
    from ..analysis.plots import plot_log
    from ..analysis.report import format_summary
    print(format_summary(summary))
    for f in faults:
        print(f'  FAULT at {f["t_s"]:.3f} s ({f["source"]}): {f["name"]}'
              + (f': {f["reason"]}' if f['reason'] else ''))
    if 'session' in summary:
        ses = summary['session']
        print(f'  session: {ses["cycles_complete"]} of {ses["cycles_walked"]} cycles complete, '
              f'FSM consistent {ses["fsm_consistent"]}, torque step max '
              f'{ses["torque_step_max_nm"]:.2f} N m ({ses["torque_step_max_after_events_nm"]:.2f} '
              'within 0.5 s of an event)')
        for g in ses['segments']:
            k = g['knee_error_max_deg']['all']
            period = g['person_cycle_period_s'] or 0.0
            print(f'    {g["start_s"]:6.1f} s {g["event"]:8s} {period:4.1f} s '
                  f'{g["cycles"]:2d} cycles, knee error max '
                  + ('-' if k is None else f'{k:.2f} deg'))
    if 'plant_time' in summary:
        rt = summary['plant_time']
        print(f'  every plant sample: knee error max {rt["knee_error_max_deg"]:.3f} deg, '
              f'knee {rt["knee_angle_range_deg"][0]:.1f}..{rt["knee_angle_range_deg"][1]:.1f} '
              f'deg, torque step max {rt["torque_step_max_outside_brake_switch_nm"]:.2f} N m '
              f'({rt["torque_step_max_nm"]:.2f} at brake switches), brake engaged '
              f'{rt["brake_engagements"]} times (actuator error then at most '
              f'{rt["brake_engage_actuator_error_max_deg"] or 0.0:.2f} deg)')
    print(f'  graph ({mode}, {scenario.plant}): wall time {result["wall_time_s"]:.2f} s, '
          f'real-time factor {result["real_time_factor"]:.2f}; processes: '
          + ', '.join(g.name for g in groups))
    paths = [out / 'summary.json'] + ([args.json] if args.json else [])
    for p in paths:
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(json.dumps(summary, indent=2, default=str) + '\n', encoding='utf-8')
        print(f'  summary: {p}')
    if not args.no_plot:
        print(f'  plot: {plot_log(log, out / "plot.png")}')
        if scenario.session is not None:
            from ..gait.session_analysis import session_figure
            session_figure(log.columns, scenario.session, out / 'session.png')
            print(f'  session: {out / "session.png"}')
    print(f'  mcap: {result["mcap"]}')
    print(f'  run directory: {out}')
    return EXIT_STABLE if summary['stable'] else EXIT_UNSTABLE


if __name__ == '__main__':
    sys.exit(main())
