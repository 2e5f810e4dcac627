"""In-process closed-loop simulation (no ROS): reference -> controller (ZOH at its rate) -> plant.

The same classes (:class:`~csea_ros.model.control.ImpedanceController`,
:class:`~csea_ros.model.plant.Plant`, :class:`~csea_ros.model.plant.Sensors`, the reference)
drive the ROS nodes; this loop only wires them together without middleware, so a test can show
that the graph reproduces it.
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

# the supervisor is part of the model layer (pure; csea_ros.safety imports only model code)
from ..safety.faults import REACTION, Fault, Reaction
from ..safety.supervised import SupervisedController
from ..safety.supervisor import Supervisor
from .control import ControlOutput, ImpedanceController, Measurement, ReferencePoint
from .device_law import DeviceLawConfig, DeviceOutput, LawEvaluator
from .fsm import FsmState
from .gait import GaitModel
from .plant import Plant, PlantState, Sensors
from .reference import LockedStanceReference, Reference, ReferenceSamples
from .scenario import Scenario
from .trajectory import ReferenceBuffer, segment_from_samples

# Columns of the run log, one row per control period (values at the start of the period; the
# command is the one held during the period).
LOG_COLUMNS = (
    't_s', 'actuator_angle', 'actuator_velocity', 'knee_angle', 'knee_velocity',
    'actuator_angle_measured', 'actuator_velocity_measured', 'knee_angle_measured',
    'knee_angle_d', 'knee_velocity_d', 'actuator_angle_d', 'actuator_velocity_d',
    'actuator_acceleration_d', 'torque_ext_d', 'progress', 'cycle_index',
    'ground_contact', 'fsm_state', 'brake_engage', 'brake_locked', 'brake_activation',
    'torque_command', 'control_input', 'torque_impedance', 'torque_inertia_shaping',
    'torque_friction', 'spring_torque', 'spring_torque_estimate', 'load_torque',
    'disturbance_torque', 'storage_function', 'saturated',
)


@dataclass
class RunLog:
    """Arrays of :data:`LOG_COLUMNS` plus the period and the scenario."""

    columns: dict[str, np.ndarray]
    period_s: float
    scenario: Scenario
    faults: list[dict] = field(default_factory=list)  # latched faults: code, name, reason, t_s

    def __getitem__(self, key: str) -> np.ndarray:
        return self.columns[key]

    def __len__(self) -> int:
        return len(self.columns['t_s'])


def ground_contact_signal(scenario: Scenario, gait: GaitModel | None, ref: ReferenceSamples,
                          t: np.ndarray) -> np.ndarray:
    """Heel strike/stance signal: the gait data's GRF for a gait reference, else the stance
    fraction of the cycle (a periodic test trajectory), else never; a reference that knows its
    own contact (phase-driven, :mod:`csea_ros.gait`) gives it."""
    if ref.contact is not None:
        return np.asarray(ref.contact, dtype=bool)
    if scenario.reference.trajectory == 'gait' and gait is not None:
        return gait.ground_contact(t, scenario.reference.cycle_period_s)
    if math.isfinite(ref.cycle_period_s):
        return ref.progress < scenario.params.controller.fsm.stance_end_fraction
    return np.zeros(t.shape, dtype=bool)


def reference_point(ref: ReferenceSamples, k: int) -> ReferencePoint:
    return ReferencePoint((float(ref.knee[0, k]), float(ref.knee[1, k]), float(ref.knee[2, k])),
                          (float(ref.torque[0, k]), float(ref.torque[1, k]),
                           float(ref.torque[2, k])),
                          (float(ref.actuator[0, k]), float(ref.actuator[1, k]),
                           float(ref.actuator[2, k])),
                          float(ref.progress[k]), ref.cycle_period_s)


def initial_plant_state(plant: Plant, scenario: Scenario, ref: ReferenceSamples,
                        locked: bool) -> None:
    """Start on the reference: actuator at theta_a,d(0), knee at theta_ext,d(0)."""
    load0 = float(ref.torque[0, 0]) if scenario.params.load.kind == 'gait' else 0.0
    plant.reset(float(ref.actuator[0, 0]), float(ref.actuator[1, 0]), float(ref.knee[0, 0]),
                float(ref.knee[1, 0]), load_torque=load0 + scenario.disturbance.torque(0.0),
                locked=locked, brake_activation=1.0 if locked else 0.0)


def load_torques(scenario: Scenario, ref: ReferenceSamples, t: np.ndarray,
                 rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """(load torque on the plant per sample, its disturbance part).

    Gait load: tau_ext = tau_ext,d (gait data; the TRUE one, not the controller's model) +
    tau_dev.  Pendulum: tau_dev only (gravity and inertia are the plant's own).
    """
    dist = np.array([scenario.disturbance.torque(float(x)) for x in t])
    if scenario.disturbance.torque_noise_std_nm:
        dist = dist + rng.normal(0.0, scenario.disturbance.torque_noise_std_nm, t.shape)
    if scenario.params.load.kind == 'gait':
        return ref.torque[0] + dist, dist
    return dist, dist


@dataclass
class RunSetup:
    """Everything a closed-loop run needs, built once from the scenario (see :func:`prepare_run`).

    The in-process loop (:func:`simulate`) and the ROS nodes (``sim_plant``, ``reference``,
    ``impedance_controller``) all build their objects through this one function, so the graph
    reproduces the loop: the same sample times, the same reference samples, the same random
    stream (the load-torque noise is drawn first, then the sensors draw from the same
    generator), the same ground-contact signal and the same initial state.
    """

    scenario: Scenario
    period_s: float
    steps: int
    t: np.ndarray  # sample times k T, k = 0..steps
    reference: Reference | LockedStanceReference
    gait: GaitModel | None
    ref: ReferenceSamples
    rng: np.random.Generator
    load: np.ndarray  # load torque on the plant per sample
    disturbance: np.ndarray  # its disturbance part
    contact: np.ndarray  # ground contact per sample (bool)
    starts_locked: bool

    def make_controller(self) -> ImpedanceController:
        return ImpedanceController(self.scenario.params)

    def make_plant(self) -> Plant:
        """The plant, reset to the initial state of the run."""
        plant = Plant(self.scenario.params, self.scenario.substeps)
        initial_plant_state(plant, self.scenario, self.ref, self.starts_locked)
        return plant

    def make_device(self) -> LawEvaluator:
        """The device's law evaluator (its brake already holding when the run starts locked)."""
        device = LawEvaluator(DeviceLawConfig.from_params(self.scenario.params))
        if self.starts_locked:
            device.start_locked()
        return device

    def make_sensors(self) -> Sensors:
        """The sensors, drawing from the run's generator (after the load noise)."""
        return Sensors(self.scenario.params, self.rng, self.period_s)


def prepare_run(scenario: Scenario, gait: GaitModel | None = None,
                duration_s: float | None = None) -> RunSetup:
    """Sample times, reference, loads, contact and the initial brake state of a run."""
    params = scenario.params
    period = params.controller.period_s
    duration = scenario.run_duration_s if duration_s is None else duration_s
    steps = int(round(duration / period))
    t = np.arange(steps + 1) * period
    reference = scenario.build_reference(gait)
    if scenario.reference.trajectory == 'gait' or scenario.reference.torque == 'gait':
        # the gait model build_reference used (loaded there when none was given)
        holder: Any = reference.trajectory if hasattr(reference.trajectory, 'model') else \
            reference.torque_model
        gait = holder.model
    ref = reference.evaluate(t)
    rng = np.random.default_rng(scenario.seed)
    load, dist = load_torques(scenario, ref, t, rng)
    contact = ground_contact_signal(scenario, gait, ref, t)
    if scenario.session is not None and gait is not None:
        # the person walks its own cadence: load and contact follow it, not the reference
        from ..gait.person import SimulatedPerson
        plan = scenario.session
        person = SimulatedPerson(gait, plan.subject_mass_kg, plan.profile())
        load = person.load_torque(t) + dist
        contact = person.contact(t)
    starts_locked = params.controller.fsm.trigger != 'off' and bool(contact[0]) or (
        params.controller.fsm.trigger == 'cycle_time'
        and ref.progress[0] < params.controller.fsm.stance_end_fraction)
    return RunSetup(scenario, period, steps, t, reference, gait, ref, rng, load, dist, contact,
                    bool(starts_locked))


def log_row(setup: RunSetup, k: int, s: PlantState, measured: tuple[float, float, float],
            rp: ReferencePoint, out: ControlOutput, applied: DeviceOutput) -> tuple[float, ...]:
    """One row of :data:`LOG_COLUMNS`: state at the start of period k and the command held
    (torque and brake as the device applied them)."""
    a, v, knee = measured
    return (float(setup.t[k]), s.actuator_angle, s.actuator_velocity, s.knee_angle,
            s.knee_velocity, a, v, knee, rp.knee[0], rp.knee[1], rp.actuator[0],
            rp.actuator[1], rp.actuator[2], rp.torque[0], rp.progress,
            float(setup.ref.cycle_index[k]), float(setup.contact[k]), float(out.fsm_state),
            float(applied.brake_engage), float(s.locked), s.brake_activation, applied.torque_nm,
            out.control_input, out.torque_impedance, out.torque_inertia_shaping,
            out.torque_friction, s.spring_torque, out.spring_torque_estimate,
            s.load_torque, float(setup.disturbance[k]), out.storage_function,
            float(out.saturated))


def diverged(s: PlantState) -> bool:
    """The run has left any sensible range (the loop stops; the evaluation says unstable)."""
    return not (math.isfinite(s.actuator_angle) and abs(s.actuator_angle) < 1e3)


class Injection:
    """Fault injection into :func:`simulate` (the fault suite): override what is needed."""

    def measurement(self, k: int, measured: tuple[float, float, float]
                    ) -> tuple[float, float, float]:
        """(actuator angle, actuator velocity, knee angle) as the controller receives them in
        period k (its input topic; the device keeps its own measurement)."""
        return measured

    def applied(self, k: int, applied: DeviceOutput) -> DeviceOutput:
        """What the device applies to the plant in period k (a stuck brake, ...)."""
        return applied

    def before_step(self, k: int, supervised: SupervisedController) -> None:
        """Before the controller's step k (an estop, a parameter change, ...)."""


def simulate(scenario: Scenario, gait: GaitModel | None = None,
             duration_s: float | None = None,
             outages: Sequence[tuple[float, float]] = (),
             inject: Injection | None = None) -> RunLog:
    """Run the scenario in process and return the log (deterministic for a given seed).

    ``outages``: (start, length) in s of controller stalls: the controller does not step and
    the device evaluates the last law it got (:mod:`~csea_ros.model.device_law`).  With
    outages the controller plans over ``command_horizon_s`` on the reference's samples (as the
    real-time node does); without, its law has knot 0 only (as in lockstep)."""
    setup = prepare_run(scenario, gait, duration_s)
    period = setup.period_s
    period_ns = int(round(period * 1e9))
    controller = setup.make_controller()
    supervised = SupervisedController(controller, Supervisor(scenario.params))
    device = setup.make_device()
    plant = setup.make_plant()
    sensors = setup.make_sensors()
    ref, contact, load = setup.ref, setup.contact, setup.load
    buffer, knots = None, 0
    if outages:
        c = scenario.params.controller
        spacing_ns = int(round(c.reference_knot_spacing_s * 1e9))
        t_knots = np.arange(0, setup.steps * period_ns + spacing_ns, spacing_ns) * 1e-9
        r = setup.reference.evaluate(t_knots)
        buffer = ReferenceBuffer()
        buffer.insert(segment_from_samples(0, spacing_ns, r, ground_contact_signal(
            scenario, setup.gait, r, t_knots)))
        knots = c.command_knots_ahead
    stalled = [(int(round(a / period)), int(round((a + b) / period))) for a, b in outages]

    rows: list[tuple[float, ...]] = []
    meas = Measurement(0.0, 0.0, 0.0)
    s = plant.state
    out = None
    for k in range(setup.steps):
        measured = sensors.measure(s)
        seen = measured  # what the controller receives (an injection changes only this)
        if inject is not None:
            seen = inject.measurement(k, measured)
            inject.before_step(k, supervised)
        meas.actuator_angle, meas.actuator_velocity, meas.knee_angle = seen
        rp = reference_point(ref, k)
        t_ns = k * period_ns
        if out is None or not any(a <= k < b for a, b in stalled):
            ahead = buffer.knots_after(t_ns, knots) if buffer is not None else None
            so = supervised.step(float(setup.t[k]), meas, rp, bool(contact[k]), ahead, t_ns)
            if so.out is None:
                raise ValueError('simulate: the first measurement must be finite')
            out = so.out
            # the device evaluates the command's law on the same measurement, at age 0
            device.command(None if so.passive else out.law, t_ns)
        applied = device.step(t_ns, *measured)
        if inject is not None:
            applied = inject.applied(k, applied)
        rows.append(log_row(setup, k, s, measured, rp, out, applied))
        plant.advance(period, applied.torque_nm, applied.brake_engage, float(load[k]),
                      float(load[k + 1]))
        if diverged(s):
            break  # diverged: keep what was logged so far (the evaluation reports unstable)
    table = np.asarray(rows, dtype=float).reshape(-1, len(LOG_COLUMNS))
    cols = {name: table[:, i] for i, name in enumerate(LOG_COLUMNS)}
    sup = supervised.supervisor
    faults = [{'code': int(f), 'name': f.name.lower(), 'reason': r,
               't_s': sup.first_latched_s[f]} for f, r in sup.latched.items()]
    return RunLog(cols, period, scenario, faults)


__all__ = ['LOG_COLUMNS', 'Injection', 'RunLog', 'RunSetup',
           'diverged', 'log_row', 'prepare_run', 'simulate', 'FsmState']


def summarise(log: RunLog) -> dict:
    """The run summary (keys of :mod:`csea_ros.model.evaluation`) plus run metadata."""
    from .evaluation import evaluate
    sc = log.scenario
    period = sc.build_reference(None).trajectory.period_s()
    summary = evaluate(log.columns, sc.params, cycle_period_s=period,
                       exclude_first_last=sc.exclude_first_last,
                       stability_limit_rad=sc.stability_limit_rad,
                       expected_duration_s=sc.run_duration_s)
    meta = {'scenario': sc.name, 'seed': sc.seed, 'duration_s': sc.run_duration_s,
            'control_rate_hz': sc.params.controller.rate_hz, 'samples': len(log)}
    out = {**meta, **summary}
    if log.faults:
        out['faults'] = log.faults
        # degraded or passive: not the scenario's run (a refused lock is only recorded)
        if any(REACTION[Fault(f['code'])] > Reaction.NONE for f in log.faults):
            out['stable'] = False
    return out


def combine_sweep(key: str, values: list[float], summaries: list[dict]) -> dict:
    """One summary over the runs of a sweep: the same top-level keys, taken over every analysed
    cycle of every run (maxima for errors and peaks, the mean per cycle for energies), plus
    ``sweep`` with each run's own summary."""
    cycles = [dict(c, sweep_value=v) for v, s in zip(values, summaries, strict=True)
              for c in s['per_cycle']]

    def worst(field: str, part: str) -> float | None:
        vals = [s[field][part] for s in summaries if s[field][part] is not None]
        return max(vals) if vals else None

    energy_keys = summaries[0]['energy_per_cycle_j'].keys()
    energy = {k: (float(np.mean([c['energy_j'][k] for c in cycles])) if cycles else None)
              for k in energy_keys}
    total = sum(s['analysed_duration_s'] for s in summaries)
    fractions = {k: sum(s['fsm_time_fraction'][k] * s['analysed_duration_s']
                        for s in summaries) / total for k in summaries[0]['fsm_time_fraction']}
    return {
        'scenario': summaries[0]['scenario'], 'seed': summaries[0]['seed'],
        'duration_s': sum(s['duration_s'] for s in summaries),
        'control_rate_hz': summaries[0]['control_rate_hz'],
        'cycles': len(cycles),
        'stable': all(s['stable'] for s in summaries),
        'knee_error_max_deg': {p: worst('knee_error_max_deg', p)
                               for p in ('stance', 'swing', 'all')},
        'actuator_error_max_deg': {p: worst('actuator_error_max_deg', p)
                                   for p in ('stance', 'swing', 'all')},
        'energy_per_cycle_j': energy,
        'peak_motor_torque_nm': max(s['peak_motor_torque_nm'] for s in summaries),
        'peak_electrical_power_w': max(s['peak_electrical_power_w'] for s in summaries),
        'peak_mechanical_power_w': max(s['peak_mechanical_power_w'] for s in summaries),
        'fsm_time_fraction': fractions,
        'saturation_fraction': max((s['saturation_fraction'] or 0.0) for s in summaries),
        'analysed_duration_s': total,
        'per_cycle': cycles,
        'sweep': {'key': key, 'runs': [{'value': v, **{k: s[k] for k in s if k != 'per_cycle'}}
                                       for v, s in zip(values, summaries, strict=True)]},
    }
