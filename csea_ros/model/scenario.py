"""Scenarios: a parameter set, a reference, disturbances and run settings, from
``config/scenarios/<name>.yaml``.

A scenario file names its parameter set (``params: thesis_sim`` -> ``config/params/
thesis_sim.yaml``) and may override any parameter under ``overrides``.  ``--set key=value`` on the
command line addresses the merged document with dotted keys, e.g. ``reference.cycle_period_s=1.0``
or ``params.actuator.stiffness_nm_per_rad=300``; unknown keys are rejected.
"""
from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import yaml

from ..paths import config_dir
from .experiments import StaircaseTrajectory, VelocityRampTrajectory, staircase_levels
from .gait import GaitModel, load_gait_model
from .params import (
    ParameterError,
    SystemParams,
    from_mapping,
    load_yaml,
    system_from_mapping,
)
from .reference import (
    GaitTorque,
    GaitTrajectory,
    HoldTrajectory,
    KneeTrajectory,
    LockedStanceReference,
    PendulumTorque,
    Reference,
    SineTrajectory,
    TorqueModel,
    ZeroTorque,
)


@dataclass(frozen=True)
class ReferenceSpec:
    trajectory: Literal['gait', 'sine', 'hold', 'staircase', 'velocity_ramp'] = 'gait'
    torque: Literal['gait', 'pendulum', 'zero'] = 'gait'
    cycle_period_s: float = 1.3  # t_gc (Table 6.2)
    subject_mass_kg: float = 75.0  # m_h (Table 6.2)
    max_angle_rad: float | None = None  # gait scaled to this maximum (section 7.1: 30 deg)
    amplitude_rad: float = 0.17453292519943295  # sine, 10 deg (section 7.1)
    frequency_hz: float = 0.5
    hold_angle_rad: float = 0.0
    # Section 4.3's adjusted trajectories: theta_a,d held during stance up to this fraction of
    # the cycle (null: plain Eq 6.24 reference).  Gait trajectory with gait torque only.
    stance_lock_fraction: float | None = None
    # Identification experiments of section 7.3 (csea_ros.model.experiments).  Staircase: the
    # explicit ``levels_rad``, or 0 -> +peak -> -peak -> 0 in ``staircase_step_rad`` increments.
    levels_rad: tuple[float, ...] = ()
    staircase_peak_rad: float = 0.5235987755982988  # 30 deg (Eq 7.6 experiment)
    staircase_step_rad: float = 0.017453292519943295  # 1 deg
    hold_s: float = 4.0
    transition_s: float = 0.5
    ramp_peak_velocity_rad_per_s: float = 2.1  # friction experiment: 0 -> 2.1 -> -2.1 -> 0
    ramp_duration_s: float = 960.0

    def validate(self) -> None:
        if self.trajectory == 'staircase':
            try:
                self.staircase()
            except ValueError as exc:
                raise ParameterError(f'reference: {exc}') from None
        if self.trajectory == 'velocity_ramp':
            try:
                VelocityRampTrajectory(self.ramp_peak_velocity_rad_per_s, self.ramp_duration_s)
            except ValueError as exc:
                raise ParameterError(f'reference: {exc}') from None
        if self.stance_lock_fraction is not None:
            if not 0.0 < self.stance_lock_fraction < 1.0:
                raise ParameterError('reference.stance_lock_fraction: must lie in (0, 1)')
            if self.trajectory != 'gait' or self.torque != 'gait':
                raise ParameterError('reference.stance_lock_fraction: needs trajectory: gait '
                                     'and torque: gait')
        if not (math.isfinite(self.cycle_period_s) and 0.2 <= self.cycle_period_s <= 60.0):
            raise ParameterError('reference.cycle_period_s: must lie in [0.2, 60] s, got '
                                 f'{self.cycle_period_s!r}')
        if not (math.isfinite(self.subject_mass_kg) and 20.0 <= self.subject_mass_kg <= 200.0):
            raise ParameterError('reference.subject_mass_kg: must lie in [20, 200] kg, got '
                                 f'{self.subject_mass_kg!r}')
        if not (math.isfinite(self.frequency_hz) and 0.0 < self.frequency_hz <= 5.0):
            raise ParameterError(f'reference.frequency_hz: must lie in (0, 5], got '
                                 f'{self.frequency_hz!r}')
        if not (math.isfinite(self.amplitude_rad) and abs(self.amplitude_rad) <= 1.2):
            raise ParameterError('reference.amplitude_rad: must be finite and |.| <= 1.2 rad')
        if not (math.isfinite(self.hold_angle_rad) and abs(self.hold_angle_rad) <= 1.2):
            raise ParameterError('reference.hold_angle_rad: must be finite and |.| <= 1.2 rad')
        if self.max_angle_rad is not None and not (0.0 < self.max_angle_rad <= 1.2):
            raise ParameterError('reference.max_angle_rad: must lie in (0, 1.2] rad')

    def staircase(self) -> StaircaseTrajectory:
        """The staircase of section 7.3 this spec describes."""
        levels = self.levels_rad or staircase_levels(self.staircase_peak_rad,
                                                     self.staircase_step_rad)
        return StaircaseTrajectory(tuple(levels), self.hold_s, self.transition_s)


@dataclass(frozen=True)
class Pulse:
    """A rectangular external load torque (section 6.4: 10 N m from 3.0 s to 3.7 s)."""

    start_s: float
    end_s: float
    torque_nm: float

    def validate(self, key: str) -> None:
        for name in ('start_s', 'end_s', 'torque_nm'):
            if not math.isfinite(getattr(self, name)):
                raise ParameterError(f'{key}.{name}: must be finite')
        if not self.end_s > self.start_s >= 0.0:
            raise ParameterError(f'{key}: need 0 <= start_s < end_s')


@dataclass(frozen=True)
class Ramp:
    """A load torque ramping linearly to ``peak_nm`` and back (a hand deflecting the leg)."""

    start_s: float
    peak_s: float
    end_s: float
    peak_nm: float

    def validate(self, key: str) -> None:
        if not (0.0 <= self.start_s < self.peak_s < self.end_s):
            raise ParameterError(f'{key}: need 0 <= start_s < peak_s < end_s')
        if not math.isfinite(self.peak_nm):
            raise ParameterError(f'{key}.peak_nm: must be finite')


@dataclass(frozen=True)
class DisturbanceSpec:
    pulses: tuple[Pulse, ...] = ()
    ramps: tuple[Ramp, ...] = ()
    torque_noise_std_nm: float = 0.0  # white load-torque noise, held per control period

    def validate(self) -> None:
        for i, p in enumerate(self.pulses):
            p.validate(f'disturbance.pulses[{i}]')
        for i, r in enumerate(self.ramps):
            r.validate(f'disturbance.ramps[{i}]')
        if not (math.isfinite(self.torque_noise_std_nm) and self.torque_noise_std_nm >= 0):
            raise ParameterError('disturbance.torque_noise_std_nm: must be >= 0')

    def torque(self, t_s: float) -> float:
        """Deterministic part of the load torque at t (N m)."""
        total = 0.0
        for p in self.pulses:
            if p.start_s <= t_s < p.end_s:
                total += p.torque_nm
        for r in self.ramps:
            if r.start_s <= t_s < r.peak_s:
                total += r.peak_nm * (t_s - r.start_s) / (r.peak_s - r.start_s)
            elif r.peak_s <= t_s < r.end_s:
                total += r.peak_nm * (r.end_s - t_s) / (r.end_s - r.peak_s)
        return total


@dataclass(frozen=True)
class Scenario:
    name: str
    description: str
    params: SystemParams
    reference: ReferenceSpec
    disturbance: DisturbanceSpec
    cycles: float | None  # run length in reference periods, or
    duration_s: float | None  # run length in seconds
    seed: int
    substeps: int
    exclude_first_last: bool
    stability_limit_rad: float
    sweep_key: str | None = None
    sweep_values: tuple[float, ...] = ()
    # What stands in for the hardware in csea-run: the ``sim_plant`` node, or ``bridge`` = the
    # hardware_bridge node with simulated devices on the real protocols (real time only).
    plant: str = 'sim_plant'
    # A session (csea_ros.gait.person.SessionPlan): the simulated person walks its own cadence
    # (the plant's load and contact follow it) and the high-level controller drives the graph.
    session: Any = None
    document: dict = field(default_factory=dict, compare=False)  # merged YAML, for metadata

    @property
    def run_duration_s(self) -> float:
        if self.duration_s is not None:
            return self.duration_s
        if self.cycles is None:
            raise ParameterError(f'scenario {self.name}: give cycles or duration_s')
        period = self.build_reference(None).trajectory.period_s()
        return float(self.cycles) * period

    def build_reference(self, gait: GaitModel | None) -> Reference | LockedStanceReference:
        r = self.reference
        p = self.params
        k_model = p.actuator.stiffness_nm_per_rad * p.controller.parameter_error_factor
        loaded = gait

        def gait_model() -> GaitModel:  # the shipped gait data, loaded only where it is used
            nonlocal loaded
            if loaded is None:
                loaded = load_gait_model(config_dir() / 'gait' / 'fukuchi2018_fourier.yaml')
            return loaded

        if r.stance_lock_fraction is not None:
            return LockedStanceReference(gait_model(), r.cycle_period_s, r.subject_mass_kg,
                                         k_model, r.stance_lock_fraction)
        traj: KneeTrajectory
        if r.trajectory == 'gait':
            traj = GaitTrajectory(gait_model(), r.cycle_period_s, r.max_angle_rad)
        elif r.trajectory == 'sine':
            traj = SineTrajectory(r.amplitude_rad, r.frequency_hz)
        elif r.trajectory == 'staircase':
            traj = r.staircase()
        elif r.trajectory == 'velocity_ramp':
            traj = VelocityRampTrajectory(r.ramp_peak_velocity_rad_per_s, r.ramp_duration_s)
        else:
            traj = HoldTrajectory(r.hold_angle_rad)
        torque: TorqueModel
        if r.torque == 'gait':
            torque = GaitTorque(gait_model(), r.cycle_period_s, r.subject_mass_kg)
        elif r.torque == 'pendulum':
            if p.load.kind != 'pendulum':
                raise ParameterError("reference.torque: 'pendulum' needs load.kind: pendulum")
            torque = PendulumTorque(p.load.inertia_kg_m2, p.load.gravity_torque_gain_nm)
        else:
            torque = ZeroTorque()
        return Reference(traj, torque, k_model)


_SCENARIO_KEYS = {'name', 'description', 'params', 'overrides', 'reference', 'disturbance', 'plant',
                  'cycles', 'duration_s', 'seed', 'simulation', 'evaluation', 'sweep', 'session'}


def scenario_path(name_or_path: str) -> Path:
    p = Path(name_or_path)
    if p.suffix in ('.yaml', '.yml'):
        return p
    return config_dir() / 'scenarios' / f'{name_or_path}.yaml'


def list_scenarios() -> list[str]:
    return sorted(p.stem for p in (config_dir() / 'scenarios').glob('*.yaml'))


def _deep_merge(base: dict, extra: dict) -> dict:
    out = copy.deepcopy(base)
    for k, v in (extra or {}).items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = _deep_merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


def parse_set(items: list[str]) -> list[tuple[str, Any]]:
    """``key=value`` strings; the value is parsed as YAML (numbers, booleans, lists)."""
    out = []
    for item in items:
        key, sep, raw = item.partition('=')
        if not sep or not key.strip():
            raise ParameterError(f'--set {item!r}: expected key=value')
        try:
            value = yaml.safe_load(raw)
        except yaml.YAMLError:
            raise ParameterError(f'--set {item!r}: value is not valid YAML') from None
        out.append((key.strip(), value))
    return out


def apply_set(doc: dict, key: str, value: Any) -> None:
    """Set the dotted ``key`` (``reference.cycle_period_s``) of a scenario document to ``value``
    in place, creating missing sections; a key through a non-section is a ParameterError."""
    parts = key.split('.')
    node = doc
    for i, part in enumerate(parts[:-1]):
        nxt = node.get(part)
        if nxt is None:
            nxt = node[part] = {}
        if not isinstance(nxt, dict):
            raise ParameterError(f'--set {key}: {".".join(parts[:i + 1])} is not a section')
        node = nxt
    node[parts[-1]] = value


def load_scenario(name_or_path: str, sets: list[tuple[str, Any]] | None = None,
                  seed: int | None = None) -> Scenario:
    """Load, merge (params file + overrides + --set) and validate a scenario."""
    path = scenario_path(name_or_path)
    if not path.is_file():
        known = ', '.join(list_scenarios())
        raise ParameterError(f'scenario not found: {name_or_path} (known: {known})')
    doc = load_yaml(path)
    if not isinstance(doc, dict):
        raise ParameterError(f'{path}: expected a mapping')
    unknown = sorted(set(doc) - _SCENARIO_KEYS)
    if unknown:
        raise ParameterError(f'{path}: unknown key(s) {", ".join(unknown)}')
    params_name = doc.get('params')
    if not isinstance(params_name, str):
        raise ParameterError(f'{path}: params: name of a file in config/params is required')
    params_path = config_dir() / 'params' / f'{params_name}.yaml'
    base = load_yaml(params_path)
    merged = {k: v for k, v in doc.items() if k not in ('params', 'overrides')}
    merged['params'] = _deep_merge(base or {}, doc.get('overrides') or {})
    for key, value in sets or []:
        apply_set(merged, key, value)
    if seed is not None:
        merged['seed'] = seed
    try:
        return scenario_from_document(merged, path)
    except ParameterError as exc:
        raise ParameterError(f'scenario {doc.get("name", path.stem)}: {exc}') from None


def scenario_from_document(doc: dict, path: Path) -> Scenario:
    """Validate a merged scenario document (the scenario keys plus ``params`` as a mapping) and
    build the Scenario; ``path`` names it in messages.  Raises ParameterError naming the key."""
    unknown = sorted(set(doc) - _SCENARIO_KEYS)
    if unknown:
        raise ParameterError(f'unknown key(s) {", ".join(unknown)}')
    params = system_from_mapping(doc['params'], name=doc.get('name', path.stem))
    reference = from_mapping(ReferenceSpec, doc.get('reference') or {}, 'reference')
    reference.validate()
    dist = doc.get('disturbance') or {}
    if not isinstance(dist, dict):
        raise ParameterError('disturbance: expected a mapping')
    extra = sorted(set(dist) - {'pulses', 'ramps', 'torque_noise_std_nm'})
    if extra:
        raise ParameterError(f'unknown key(s) {", ".join("disturbance." + k for k in extra)}')
    pulses = tuple(from_mapping(Pulse, p, f'disturbance.pulses[{i}]')
                   for i, p in enumerate(dist.get('pulses') or []))
    ramps = tuple(from_mapping(Ramp, r, f'disturbance.ramps[{i}]')
                  for i, r in enumerate(dist.get('ramps') or []))
    noise = dist.get('torque_noise_std_nm', 0.0)
    if isinstance(noise, bool) or not isinstance(noise, (int, float)):
        raise ParameterError('disturbance.torque_noise_std_nm: expected a number')
    disturbance = DisturbanceSpec(pulses, ramps, float(noise))
    disturbance.validate()
    sim = doc.get('simulation') or {}
    ev = doc.get('evaluation') or {}
    for sec, allowed, d in (('simulation', {'substeps'}, sim),
                            ('evaluation', {'exclude_first_last', 'stability_limit_rad'}, ev)):
        if not isinstance(d, dict):
            raise ParameterError(f'{sec}: expected a mapping')
        bad = sorted(set(d) - allowed)
        if bad:
            raise ParameterError(f'unknown key(s) {", ".join(sec + "." + k for k in bad)}')
    cycles = doc.get('cycles')
    duration = doc.get('duration_s')
    if (cycles is None) == (duration is None):
        raise ParameterError('give exactly one of cycles and duration_s')
    for key, v in (('cycles', cycles), ('duration_s', duration)):
        if v is not None and (isinstance(v, bool) or not isinstance(v, (int, float))
                              or not math.isfinite(v) or v <= 0 or v > 36000):
            raise ParameterError(f'{key}: must be a number in (0, 36000], got {v!r}')
    seed = doc.get('seed', 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ParameterError(f'seed: must be a non-negative integer, got {seed!r}')
    substeps = sim.get('substeps', 4)
    if isinstance(substeps, bool) or not isinstance(substeps, int) or not 1 <= substeps <= 100:
        raise ParameterError(f'simulation.substeps: an integer in [1, 100], got {substeps!r}')
    excl = ev.get('exclude_first_last', True)
    if not isinstance(excl, bool):
        raise ParameterError('evaluation.exclude_first_last: expected true/false')
    limit = ev.get('stability_limit_rad', 0.35)
    if isinstance(limit, bool) or not isinstance(limit, (int, float)) or not limit > 0:
        raise ParameterError('evaluation.stability_limit_rad: must be > 0')
    sweep = doc.get('sweep') or {}
    sweep_key = sweep.get('key') if isinstance(sweep, dict) else None
    sweep_values = tuple(float(v) for v in (sweep.get('values') or [])) if sweep_key else ()
    if params.load.kind == 'gait' and reference.torque == 'pendulum':
        raise ParameterError("reference.torque: 'pendulum' needs load.kind: pendulum")
    plant = doc.get('plant', 'sim_plant')
    if plant not in ('sim_plant', 'bridge'):
        raise ParameterError(f"plant: expected 'sim_plant' or 'bridge', got {plant!r}")
    session = None
    if doc.get('session'):
        from ..gait.person import session_from_mapping  # local: the model does not need gait/
        session = session_from_mapping(doc['session'])
        if reference.trajectory != 'gait' or reference.torque != 'gait':
            raise ParameterError('session: needs reference trajectory: gait and torque: gait')
    return Scenario(
        name=str(doc.get('name', path.stem)), description=str(doc.get('description', '')),
        params=params, reference=reference, disturbance=disturbance,
        cycles=None if cycles is None else float(cycles),
        duration_s=None if duration is None else float(duration), seed=seed, substeps=substeps,
        exclude_first_last=excl, stability_limit_rad=float(limit), sweep_key=sweep_key,
        sweep_values=sweep_values, plant=plant, session=session, document=doc)
