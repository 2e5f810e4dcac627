"""Shared plumbing of the csea_ros nodes: parameters from the model's dataclasses, QoS, time
conversion, stamp matching and the process entry point (signals, exit codes).

Parameters
----------
A node declares the fields of the model's parameter dataclasses as ROS parameters with dotted
names (``params.actuator.stiffness_nm_per_rad``, ``reference.cycle_period_s``, ...), so a
``--params-file`` in ROS 2 format (``/**: ros__parameters:`` with nested mappings) sets them.
Every value is validated once, by the model (:func:`csea_ros.model.params.system_from_mapping`
and the scenario builder), at start and on every runtime ``set_parameters``; an invalid value is
rejected with the model's reason and nothing changes.  ROS parameters have no null: an optional
number (``damping_ratio``, ``max_angle_rad``, ``stance_lock_fraction``) is ``0.0`` for null
(every one of them must be > 0 when set, so 0 is unambiguous).  Floats must be written as floats
(``300.0``, not ``300``): ROS parameters are typed.

Exit codes of every node: 0 after SIGINT/SIGTERM or a finished run, 2 for a configuration error
(missing params file, invalid parameter), 1 for a runtime error.
"""
from __future__ import annotations

import dataclasses
import math
import signal
import sys
import types
import typing
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any, Literal

import yaml
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
    SetParametersResult,
)
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from ..model.params import ParameterError, SystemParams
from ..model.scenario import DisturbanceSpec, ReferenceSpec, Scenario, scenario_from_document
from .scheduling import (  # noqa: F401  (re-exported for the nodes)
    REALTIME_PRIORITY_MAX,
    apply_realtime_priority,
    declare_realtime_priority,
    make_executor,
    set_realtime_priority,
)

EXIT_OK = 0
EXIT_RUNTIME_ERROR = 1
EXIT_CONFIG_ERROR = 2

BIG = 1.0e9
# Parameters that may be negative (everything else physical is >= 0).
_SIGNED = {'reference.hold_angle_rad': 1.2, 'reference.amplitude_rad': 1.2,
           'params.load.knee_min_rad': 3.2, 'params.load.knee_max_rad': 3.2}
_UNIT_HINTS = (('_nm_per_rad', 'N m/rad'), ('_nm_s_per_rad', 'N m s/rad'), ('_kg_m2', 'kg m^2'),
               ('_kg_m', 'kg m'), ('_nm', 'N m'), ('_hz', 'Hz'), ('_rad_per_s', 'rad/s'),
               ('_rad', 'rad'), ('_s', 's'), ('_kg', 'kg'), ('_w', 'W'), ('_ohm', 'ohm'),
               ('_a', 'A'), ('_m_per_s2', 'm/s^2'), ('_s_per_rad', 's/rad'))


# -- QoS ---------------------------------------------------------------------------------------

# Publisher history in lockstep: a reliable keep-last writer overwrites samples a slow reader
# (the recorder, stalled by a loaded machine or a chunk flush) has not acknowledged yet; 5000
# samples = 5 s at 1 kHz of slack.  The runner gives the recorder the same reader depth.
LOCKSTEP_DEPTH = 5000
# Real time: the writer history of the 1 kHz streams (joint_states, ground truth, commands,
# controller state) is 1 s deep.  A reliable reader that lags (the recorder at nice 5 on a busy
# machine) then holds no more than a second of samples, and the loop's publish() does not wait
# for it: with 100 (0.1 s) the plant's publish blocked for up to 30 ms at a time (measured).
REALTIME_DEPTH = 1000

def reliable(depth: int = 100) -> QoSProfile:
    """Reliable keep-last: commands, phase events, and every topic in lockstep (nothing may be
    dropped there; keep-last rather than keep-all because RELIABLE+KEEP_ALL raises on overload)."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def latest_only() -> QoSProfile:
    """Best-effort keep-last-1: a real-time consumer of 1 kHz sensor data wants the newest sample,
    never a retransmitted old one.  Matches reliable publishers (which the recorder needs)."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                      reliability=ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.VOLATILE)


# -- time --------------------------------------------------------------------------------------

def stamp_ns(stamp: Any) -> int:
    """builtin_interfaces/Time -> int ns."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def set_stamp(stamp: Any, ns: int) -> None:
    """Set a builtin_interfaces/Time ``stamp`` to ``ns`` nanoseconds."""
    stamp.sec, stamp.nanosec = divmod(int(ns), 1_000_000_000)


def period_ns(rate_hz: float) -> int:
    """Control period in integer ns (sim time advances in exact integer steps)."""
    return int(round(1e9 / rate_hz))


def require_nonnegative(name: str, value: float) -> float:
    """``value`` as a float when it is finite and >= 0, else ParameterError naming ``name``."""
    v = float(value)
    if not (math.isfinite(v) and v >= 0.0):
        raise ParameterError(f'{name}: must be a finite number >= 0, got {value!r}')
    return v


def clock_period_steps(clock_period_s: float, control_period_ns: int) -> int:
    """Lockstep ``clock_period_s`` as the whole control periods in it (at least 1: 0 means a
    tick per sample; 0.01 s at 250 Hz is every 2nd sample).

    ``/clock`` ticks on every n-th sample only (each tick is a message to every
    ``use_sim_time`` node: at 1 kHz that was a fifth of the graph's traffic), and the
    ``reference`` publishes 2 n samples ahead of the tick it has seen, so the controller never
    waits for a tick."""
    period_s = require_nonnegative('clock_period_s', clock_period_s)
    return max(1, int(math.floor(period_s * 1e9 / control_period_ns + 1e-6)))


class StampMatcher:
    """Collects the latest messages of several inputs by stamp and says when all inputs of one
    stamp are present (lockstep: the controller steps only on joint_states, ground_contact and
    reference of the same sample time, whatever order DDS delivers them in)."""

    def __init__(self, names: Iterable[str], keep: int = LOCKSTEP_DEPTH) -> None:
        self.names = tuple(names)
        self.keep = keep
        self.data: dict[str, dict[int, Any]] = {n: {} for n in self.names}

    def add(self, name: str, ns: int, msg: Any) -> None:
        """Keep ``msg`` of input ``name`` under its stamp ``ns`` (the newest ``keep`` per input)."""
        d = self.data[name]
        d[ns] = msg
        if len(d) > self.keep:
            for old in sorted(d)[:len(d) - self.keep]:
                del d[old]

    def complete(self, ns: int) -> dict[str, Any] | None:
        """The messages of every input stamped ``ns``, or None while one is missing."""
        if all(ns in self.data[n] for n in self.names):
            return {n: self.data[n][ns] for n in self.names}
        return None

    def drop_through(self, ns: int) -> None:
        """Forget every message stamped ``ns`` or earlier."""
        for d in self.data.values():
            for old in [k for k in d if k <= ns]:
                del d[old]


# -- parameters from dataclasses --------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class ParamSpec:
    """One ROS parameter derived from a model dataclass field: name, default, type, description."""
    name: str
    default: Any
    kind: int
    description: str
    optional: bool = False  # 0.0 stands for None
    choices: tuple[str, ...] = ()
    sequence: bool = False  # a tuple field, given as a YAML list in a string ('[0.1, 0.2]')


def _yaml_list(value: Any) -> str:
    return yaml.safe_dump(list(value), default_flow_style=True, width=10_000).strip()


def _describe(name: str, cls: type) -> str:
    leaf = name.rsplit('.', 1)[-1]
    unit = next((u for suffix, u in _UNIT_HINTS if leaf.endswith(suffix)), '')
    return (f'{name}{f" ({unit})" if unit else ""}: field {leaf} of csea_ros.model '
            f'{cls.__name__}; validated by the model, source of the number in config/params')


def dataclass_specs(obj: Any, prefix: str) -> list[ParamSpec]:
    """One :class:`ParamSpec` per leaf field of the dataclass instance ``obj``."""
    out: list[ParamSpec] = []
    hints = typing.get_type_hints(type(obj))
    for f in dataclasses.fields(obj):
        name = f'{prefix}.{f.name}'
        value = getattr(obj, f.name)
        tp = hints[f.name]
        if dataclasses.is_dataclass(tp):
            out += dataclass_specs(value, name)
            continue
        origin = typing.get_origin(tp)
        optional = False
        if origin in (typing.Union, types.UnionType):
            args = [a for a in typing.get_args(tp) if a is not type(None)]
            tp, optional = args[0], True
            origin = typing.get_origin(tp)
        desc = _describe(name, type(obj))
        if origin is Literal:
            choices = tuple(str(c) for c in typing.get_args(tp))
            out.append(ParamSpec(name, value, ParameterType.PARAMETER_STRING,
                                 desc + f'; one of {", ".join(choices)}', choices=choices))
        elif tp is bool:
            out.append(ParamSpec(name, bool(value), ParameterType.PARAMETER_BOOL, desc))
        elif tp is float:
            default = 0.0 if value is None else float(value)
            if optional:
                desc += '; 0.0 = not set (null)'
            out.append(ParamSpec(name, default, ParameterType.PARAMETER_DOUBLE, desc, optional))
        elif tp is str:
            out.append(ParamSpec(name, str(value), ParameterType.PARAMETER_STRING, desc))
        elif origin is tuple:
            # ROS parameters cannot hold an empty typed array: a YAML list in a string.
            out.append(ParamSpec(name, _yaml_list(value), ParameterType.PARAMETER_STRING,
                                 desc + '; a YAML list in a string, e.g. "[0.1, 0.2]"',
                                 sequence=True))
        else:
            raise TypeError(f'{name}: unsupported field type {tp!r}')
    return out


def _descriptor(spec: ParamSpec, read_only: bool) -> ParameterDescriptor:
    d = ParameterDescriptor(name=spec.name, type=spec.kind, description=spec.description,
                            read_only=read_only)
    if spec.kind == ParameterType.PARAMETER_DOUBLE:
        leaf = spec.name.rsplit('.', 1)[-1]
        if spec.name in _SIGNED:
            lim = _SIGNED[spec.name]
            d.floating_point_range = [FloatingPointRange(from_value=-lim, to_value=lim, step=0.0)]
        elif leaf.endswith(('fraction', 'efficiency')):
            d.floating_point_range = [FloatingPointRange(from_value=0.0, to_value=1.0, step=0.0)]
        else:
            d.floating_point_range = [FloatingPointRange(from_value=0.0, to_value=BIG, step=0.0)]
    if spec.kind == ParameterType.PARAMETER_INTEGER:
        lo, hi = (1, 100) if spec.name.endswith('substeps') else (0, 2 ** 31 - 1)
        d.integer_range = [IntegerRange(from_value=lo, to_value=hi, step=1)]
    if spec.choices:
        d.additional_constraints = 'one of: ' + ', '.join(spec.choices)
    return d


def unflatten(values: Mapping[str, Any], specs: Iterable[ParamSpec], prefix: str) -> dict:
    """Nested mapping of the dataclass below ``prefix`` from dotted parameter values."""
    out: dict = {}
    for spec in specs:
        if not spec.name.startswith(prefix + '.'):
            continue
        value = values[spec.name]
        if spec.optional and value == 0.0:
            value = None
        if spec.sequence:
            try:
                value = yaml.safe_load(value) if value.strip() else []
            except yaml.YAMLError as exc:
                raise ParameterError(f'{spec.name}: not a YAML list: {exc}') from None
        node = out
        parts = spec.name[len(prefix) + 1:].split('.')
        for p in parts[:-1]:
            node = node.setdefault(p, {})
        node[parts[-1]] = value
    return out


def system_specs() -> list[ParamSpec]:
    """The ROS parameters of :class:`~csea_ros.model.params.SystemParams`, under ``params.``."""
    return dataclass_specs(SystemParams(), 'params')


def reference_specs() -> list[ParamSpec]:
    """The ROS parameters of the scenario's ReferenceSpec, under ``reference.``."""
    return dataclass_specs(ReferenceSpec(), 'reference')


def run_specs() -> list[ParamSpec]:
    """Run-level scenario settings (everything a node needs besides the parameter set)."""
    return [
        ParamSpec('scenario.name', 'unnamed', ParameterType.PARAMETER_STRING,
                  'scenario name (metadata only)'),
        ParamSpec('scenario.duration_s', 10.0, ParameterType.PARAMETER_DOUBLE,
                  'run length (s); the runner writes the scenario\'s cycles x period'),
        ParamSpec('scenario.seed', 0, ParameterType.PARAMETER_INTEGER,
                  'seed of the random generator (load noise, then sensor noise)'),
        ParamSpec('scenario.substeps', 4, ParameterType.PARAMETER_INTEGER,
                  'RK4 sub-steps of the plant per control period, 1..100'),
        ParamSpec('scenario.disturbance_yaml', '{}', ParameterType.PARAMETER_STRING,
                  'the scenario\'s disturbance section as YAML/JSON (pulses, ramps, '
                  'torque_noise_std_nm), validated by csea_ros.model.scenario'),
        ParamSpec('scenario.session_yaml', '{}', ParameterType.PARAMETER_STRING,
                  'the scenario\'s session section as YAML/JSON (the simulated person\'s '
                  'events, mass, transition_cycles; {} = none), validated by '
                  'csea_ros.gait.person'),
    ]


def scenario_document(values: Mapping[str, Any], specs: list[ParamSpec]) -> dict:
    """The merged scenario document (as :func:`csea_ros.model.scenario.load_scenario` builds it)
    from parameter values."""
    doc: dict = {'params': unflatten(values, specs, 'params')}
    if any(s.name.startswith('reference.') for s in specs):
        doc['reference'] = unflatten(values, specs, 'reference')
    if 'scenario.name' in values:
        doc['name'] = values['scenario.name']
        doc['duration_s'] = values['scenario.duration_s']
        doc['seed'] = values['scenario.seed']
        doc['simulation'] = {'substeps': values['scenario.substeps']}
        try:
            dist = yaml.safe_load(values['scenario.disturbance_yaml'] or '{}')
        except yaml.YAMLError as exc:
            raise ParameterError(f'scenario.disturbance_yaml: not valid YAML: {exc}') from None
        doc['disturbance'] = dist or {}
        if 'scenario.session_yaml' in values:
            try:
                session = yaml.safe_load(values['scenario.session_yaml'] or '{}')
            except yaml.YAMLError as exc:
                raise ParameterError(f'scenario.session_yaml: not valid YAML: {exc}') from None
            if session:
                doc['session'] = session
    else:
        doc['duration_s'] = 1.0
    return doc


def scenario_from_values(values: Mapping[str, Any], specs: list[ParamSpec]) -> Scenario:
    """Validate (once, by the model) and build the scenario the node runs."""
    doc = scenario_document(values, specs)
    return scenario_from_document(doc, Path(str(doc.get('name', 'node'))))


def scenario_to_values(scenario: Scenario) -> dict[str, Any]:
    """Dotted parameter values of a scenario (what the runner writes into params files)."""
    from ..model.params import to_mapping
    out: dict[str, Any] = {}

    def walk(prefix: str, m: Any) -> None:
        if isinstance(m, dict):
            for k, v in m.items():
                walk(f'{prefix}.{k}', v)
        elif isinstance(m, (tuple, list)):
            out[prefix] = _yaml_list(float(x) for x in m)
        else:
            out[prefix] = 0.0 if m is None else (float(m) if isinstance(m, int)
                                                  and not isinstance(m, bool) else m)
    walk('params', to_mapping(scenario.params))
    walk('reference', to_mapping(scenario.reference))
    dist = {'pulses': [dataclasses.asdict(p) for p in scenario.disturbance.pulses],
            'ramps': [dataclasses.asdict(r) for r in scenario.disturbance.ramps],
            'torque_noise_std_nm': scenario.disturbance.torque_noise_std_nm}
    out.update({'scenario.name': scenario.name,
                'scenario.duration_s': float(scenario.run_duration_s),
                'scenario.seed': int(scenario.seed), 'scenario.substeps': int(scenario.substeps),
                'scenario.disturbance_yaml': yaml.safe_dump(dist, default_flow_style=True,
                                                            width=10_000).strip()})
    if scenario.session is not None:
        from ..gait.person import session_to_mapping
        out['scenario.session_yaml'] = yaml.safe_dump(session_to_mapping(scenario.session),
                                                      default_flow_style=True,
                                                      width=10_000).strip()
    return out


def nest(values: Mapping[str, Any]) -> dict:
    """Dotted names -> nested mapping (the layout of a --params-file)."""
    out: dict = {}
    for key, value in values.items():
        node = out
        parts = key.split('.')
        for p in parts[:-1]:
            node = node.setdefault(p, {})
        node[parts[-1]] = value
    return out


_ = DisturbanceSpec  # re-exported for node modules


class ModelParameters:
    """Declares parameter specs on a node, validates every change through ``build`` (a model
    constructor that raises :class:`ParameterError`) and calls ``apply`` with the new model
    object after a successful runtime change."""

    def __init__(self, node: Any, specs: list[ParamSpec],
                 read_only: Callable[[str], bool],
                 build: Callable[[dict[str, Any]], Any],
                 apply: Callable[[Any, dict[str, Any]], None] | None = None) -> None:
        self.node = node
        self.specs = specs
        self.build = build
        self.apply = apply
        for spec in specs:
            node.declare_parameter(spec.name, spec.default, _descriptor(spec, read_only(spec.name)))
        self.values: dict[str, Any] = {s.name: node.get_parameter(s.name).value for s in specs}
        for spec in specs:  # choices are checked here too, with the model's message below
            if spec.choices and self.values[spec.name] not in spec.choices:
                raise ParameterError(f'{spec.name}: expected one of {spec.choices}, got '
                                     f'{self.values[spec.name]!r}')
        self.model = build(dict(self.values))  # raises ParameterError: the node does not start
        node.add_on_set_parameters_callback(self._on_set)

    def _on_set(self, params: list[Any]) -> SetParametersResult:
        known = {s.name for s in self.specs}
        candidate = dict(self.values)
        for p in params:
            if p.name in known:
                candidate[p.name] = p.value
        if candidate == self.values:
            return SetParametersResult(successful=True)
        for p in params:
            v = p.value
            if isinstance(v, float) and not math.isfinite(v):
                return SetParametersResult(successful=False,
                                           reason=f'{p.name}: expected a finite number, got {v}')
        try:
            model = self.build(candidate)
        except (ParameterError, ValueError) as exc:
            self.node.get_logger().warning(f'rejected parameter change: {exc}')
            return SetParametersResult(successful=False, reason=str(exc))
        changed = {k: v for k, v in candidate.items() if self.values.get(k) != v}
        self.values = candidate
        self.model = model
        if self.apply is not None:
            self.apply(model, changed)
        self.node.get_logger().info(f'parameters changed: {changed}')
        return SetParametersResult(successful=True)


# -- process entry point -----------------------------------------------------------------------

def _ros_args(argv: list[str]) -> list[str]:
    return argv[argv.index('--ros-args') + 1:] if '--ros-args' in argv else []


def missing_params_files(argv: list[str]) -> list[str]:
    """The ``--params-file`` arguments of ``argv`` that name no file."""
    args = _ros_args(argv)
    return [args[i + 1] for i, a in enumerate(args[:-1])
            if a == '--params-file' and not Path(args[i + 1]).is_file()]


@dataclasses.dataclass(frozen=True)
class Component:
    """How to run one node, alone (its executable) or beside others (``knee_container``).

    ``factory`` builds the node (after ``rclpy.init``); ``config_errors``: its exceptions that
    mean "cannot start with this configuration" (exit 2 with their message, like
    ParameterError); ``start_errors``: "a device did not come up" (exit 1); ``after_spin(node)``
    runs after every executor turn (the recorder's flush tick); ``before_close(executor,
    node)`` once the loop ends, before ``node.close()`` (the recorder drains its queues
    there)."""

    factory: Callable[[], Any]
    name: str
    doc: str = ''
    config_errors: tuple[type[Exception], ...] = ()
    start_errors: tuple[type[Exception], ...] = ()
    after_spin: Callable[[Any], None] | None = None
    before_close: Callable[[Any, Any], None] | None = None

    def main(self, argv: list[str] | None = None) -> int:
        """The node's executable: this node alone in its process."""
        return run_components(self.name, self.doc, [self], argv)


def main_for(node_factory: Callable[[], Any], name: str, doc: str,
             argv: list[str] | None = None, *,
             config_errors: tuple[type[Exception], ...] = (),
             after_spin: Callable[[Any], None] | None = None,
             before_close: Callable[[Any, Any], None] | None = None) -> int:
    """Run one node until SIGINT/SIGTERM or until it sets ``node.finished``: see
    :func:`run_components` (the same entry point with one component)."""
    return run_components(name, doc, [Component(node_factory, name, doc, config_errors, (),
                                                after_spin, before_close)], argv)


def run_components(name: str, doc: str, components: list[Component],
                   argv: list[str] | None = None) -> int:
    """Run the nodes of ``components`` in this process (each its own rclpy node with its own
    name, parameters and topics) on one executor until SIGINT/SIGTERM or until one of them sets
    ``node.finished``; clean shutdown of all of them.

    One node is what every node executable runs; several is ``knee_container``.  The nodes are
    built in the given order (a failure closes the ones already built, in reverse order) and
    closed in the given order once the loop ends.  The process takes the highest
    ``realtime_priority`` any of its nodes asks for (SCHED_FIFO applies to every thread of a
    process).  The exit status is the first nonzero ``exit_status`` of a node (a finished run:
    0), 2 for a configuration error of any node, 1 for a runtime error.  An exception in the
    loop or in a hook is reported and exits 1; ``close()`` still runs for every node, so a
    recorder keeps what it has written."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    argv = list(sys.argv if argv is None else argv)
    own = argv[1:argv.index('--ros-args')] if '--ros-args' in argv else argv[1:]
    if '-h' in own or '--help' in own:
        print(f'usage: {name} [--ros-args --params-file FILE -p name:=value -r from:=to]\n\n'
              + (doc or '').strip())
        return EXIT_OK
    missing = missing_params_files(argv)
    if missing:
        print(f'[{name}] error: params file not found: {", ".join(missing)}', file=sys.stderr,
              flush=True)
        return EXIT_CONFIG_ERROR
    stop: dict[str, int | None] = {'signal': None}

    def on_signal(signum: int, _frame: Any) -> None:
        stop['signal'] = signum

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    except Exception as err:  # malformed --ros-args or params file: rcl reports RCLError
        print(f'[{name}] error: cannot initialise ROS: {err}', file=sys.stderr, flush=True)
        return EXIT_CONFIG_ERROR
    nodes: list[tuple[Component, Any]] = []
    try:
        for comp in components:
            node, status = _build_node(comp)
            if node is None:
                for built_comp, built in reversed(nodes):
                    _close_node(built_comp, built)
                return status
            nodes.append((comp, node))
        return _spin(nodes, stop)
    finally:
        for _comp, node in nodes:
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def _build_node(comp: Component) -> tuple[Any, int]:
    """(node, 0), or (None, exit status) after reporting why the node cannot start."""
    name = comp.name
    try:
        return comp.factory(), EXIT_OK
    except ParameterError as err:
        print(f'[{name}] error: invalid parameter: {err}', file=sys.stderr, flush=True)
        return None, EXIT_CONFIG_ERROR
    except comp.config_errors as err:
        print(f'[{name}] error: {err}', file=sys.stderr, flush=True)
        return None, EXIT_CONFIG_ERROR
    except comp.start_errors as err:
        print(f'[{name}] error: device start failed: {err}', file=sys.stderr, flush=True)
        return None, EXIT_RUNTIME_ERROR
    except Exception as err:  # rclpy parameter type/range exceptions
        kind = type(err).__name__
        if 'Parameter' in kind:
            print(f'[{name}] error: invalid parameter ({kind}): {err}', file=sys.stderr,
                  flush=True)
            return None, EXIT_CONFIG_ERROR
        raise


def _close_node(comp: Component, node: Any) -> None:
    close = getattr(node, 'close', None)
    if close is None:
        return
    try:
        close()
    except Exception as err:  # one node's failing close must not skip the others'
        print(f'[{comp.name}] error in close: {err!r}', file=sys.stderr, flush=True)


def _spin(nodes: list[tuple[Component, Any]], stop: dict[str, int | None]) -> int:
    import time

    import rclpy
    executor = make_executor()
    for _comp, node in nodes:
        executor.add_node(node)
    # SCHED_FIFO is per thread and applies to the whole process: the highest any node asks for
    top = max(nodes, key=lambda cn: int(getattr(cn[1], 'realtime_priority', 0)))[1]
    apply_realtime_priority(top)
    quiet_gc()
    status = EXIT_OK

    def finished() -> bool:
        return any(getattr(node, 'finished', False) for _c, node in nodes)
    try:
        while stop['signal'] is None and rclpy.ok() and not finished():
            executor.spin_once(timeout_sec=0.05)
            for comp, node in nodes:
                if comp.after_spin is not None:
                    comp.after_spin(node)
        for comp, node in nodes:
            if comp.before_close is not None:
                comp.before_close(executor, node)
        linger = (max(float(getattr(node, 'linger_s', 0.0)) for _c, node in nodes)
                  if stop['signal'] is None else 0.0)
        if linger > 0:  # let reliable retransmissions of the last samples complete
            end = time.monotonic() + linger
            while time.monotonic() < end and stop['signal'] is None:
                executor.spin_once(timeout_sec=0.02)
        status = next((int(getattr(node, 'exit_status', EXIT_OK)) for _c, node in nodes
                       if int(getattr(node, 'exit_status', EXIT_OK)) != EXIT_OK), EXIT_OK)
    except Exception as err:
        print(f'[{nodes[0][0].name}] error: {err!r}', file=sys.stderr, flush=True)
        status = EXIT_RUNTIME_ERROR
    finally:
        end = time.monotonic() + ACK_TIMEOUT_S
        for comp, node in nodes:
            _close_node(comp, node)
            wait_for_acks(node, max(0.0, end - time.monotonic()))
        for _comp, node in nodes:
            executor.remove_node(node)
        executor.shutdown()
    return status


def quiet_gc() -> None:
    """After start-up: collect once and move every object alive now (modules, the node, the
    model, numpy) into the permanent generation, so later collections scan only what the loop
    allocates (a full collection of the start-up heap is a pause of milliseconds in a 1 kHz
    loop)."""
    import gc
    gc.collect()
    gc.freeze()


# Longest wait at exit for the reliable readers (the recorder) to acknowledge every sample.
ACK_TIMEOUT_S = 5.0


def wait_for_acks(node: Any, timeout_s: float) -> bool:
    """Before a node exits: wait until every reliable reader of each of its publishers has
    acknowledged every sample (a recorder that lags behind a fast lockstep loop still gets the
    tail: a sample not yet delivered is lost once its writer is gone).  Bounded by ``timeout_s``
    in total; True when all were acknowledged."""
    import time

    from rclpy.duration import Duration
    end = time.monotonic() + timeout_s
    ok = True
    for pub in list(getattr(node, 'publishers', [])):
        left = end - time.monotonic()
        if left <= 0:
            return False
        try:
            ok = bool(pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9)))) and ok
        except Exception:  # a publisher already destroyed, an rmw without the call
            continue
    return ok


# -- start-up handshake ------------------------------------------------------------------------

READY_PREFIX = '_ready/'


class ReadyMarker:
    """Start-up handshake of a lockstep graph without a launch system.

    ``ready_when`` entries ``pub:TOPIC:N`` (this node's publisher on TOPIC is matched with at
    least N subscriptions) and ``sub:TOPIC:N`` (this node's subscription is matched with at least
    N publishers) are checked every 50 ms; once all hold, the node creates a subscription on the
    hidden topic ``_ready/<node name>``, which ``sim_plant`` waits for (``node:NAME`` in its
    ``wait_for``).  Matching is what the endpoints themselves report, not the graph cache, so
    step 0 is not published before every publisher of the graph reaches the recorder.
    """

    def __init__(self, node: Any, publishers: Mapping[str, Any],
                 subscriptions: Mapping[str, Any]) -> None:
        from rclpy.clock import Clock, ClockType
        node.declare_parameter('ready_when', [''], ParameterDescriptor(
            description='start-up handshake: pub:TOPIC:N / sub:TOPIC:N matched endpoints',
            type=ParameterType.PARAMETER_STRING_ARRAY, read_only=True))
        self.node = node
        self.publishers = publishers
        self.subscriptions = subscriptions
        self.conditions = parse_conditions(list(node.get_parameter('ready_when').value or []),
                                           ('pub', 'sub'))
        for kind, topic, _n in self.conditions:
            table = publishers if kind == 'pub' else subscriptions
            if topic not in table:
                raise ParameterError(f'ready_when: this node has no {kind} on {topic!r}')
        self.marker = None
        self.timer = node.create_timer(0.05, self._check,
                                       clock=Clock(clock_type=ClockType.STEADY_TIME))

    def holds(self) -> bool:
        """True when every publisher and subscription has its required number of matches."""
        for kind, topic, n in self.conditions:
            if kind == 'pub' and self.publishers[topic].get_subscription_count() < n:
                return False
            if kind == 'sub' and self.subscriptions[topic].get_publisher_count() < n:
                return False
        return True

    def _check(self) -> None:
        if self.marker is None and self.holds():
            from std_msgs.msg import Empty
            self.marker = self.node.create_subscription(
                Empty, READY_PREFIX + self.node.get_name(), lambda _m: None, 1)
            self.timer.cancel()
            # csea-run waits for this line before it starts the hardware bridge
            self.node.get_logger().info(
                'ready: ' + (', '.join(f'{k}:{t}:{n}' for k, t, n in self.conditions)
                             or 'no conditions'))


def parse_conditions(items: list[str], kinds: tuple[str, ...]) -> list[tuple[str, str, int]]:
    """``KIND:TOPIC:N`` strings -> (kind, topic, n); empty strings are ignored."""
    out = []
    for item in items:
        if not item:
            continue
        parts = item.split(':')
        if len(parts) == 2 and 'node' in kinds and parts[0] == 'node':
            out.append(('node', parts[1], 1))
            continue
        if len(parts) != 3 or parts[0] not in kinds or not parts[2].isdigit():
            raise ParameterError(f'expected {"/".join(kinds)}:TOPIC:N, got {item!r}')
        out.append((parts[0], parts[1], int(parts[2])))
    return out
