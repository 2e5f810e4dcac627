"""``hardware_bridge``: EPOS 24/5 (torque as current, encoder), Razor IMU (knee angle) and the KEB
brake behind the same topics as ``sim_plant``, with watchdogs and device faults; a thin node
around the drivers of :mod:`csea_ros.hardware` (facts and sources: ``docs/hardware.md``).

    ros2 run csea_ros hardware_bridge --ros-args --params-file config/nodes/hardware_bridge.yaml

Topics and QoS, the knee angle from the 50 Hz IMU, safe state and recovery, simulated devices and
fault injection (``~/sim/inject``), parameters: ``docs/nodes/hardware_bridge.md``.
"""
from __future__ import annotations

import dataclasses
import json
import math
import sys
import threading
import time
from collections import deque
from pathlib import Path
from typing import Any

import can
from csea_msgs.msg import ActuatorCommand, GroundContact
from csea_msgs.srv import InjectFault, ResetFault
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
)
from rclpy.node import Node
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Bool, Float64MultiArray

from ..hardware.brake import OUTPUT_BITS, BrakeDriver
from ..hardware.epos import EposConfig, EposDriver, EposError, EposFaultError
from ..hardware.plant_shaft import PlantShaft
from ..hardware.razor_imu import RazorConfig, RazorImu, ShankEstimate
from ..hardware.sim_epos import SimEpos
from ..hardware.sim_imu import SimRazor
from ..hardware.units import DriveScaling
from ..model.device_law import DeviceLawConfig, LawEvaluator
from ..model.params import ParameterError, SystemParams
from ..model.plant_io import axis_angle_quaternion, measured_efforts
from ..model.scenario import Scenario, load_scenario, parse_set
from ..model.simulation import RunSetup, prepare_run
from ..safety.supervisor import Supervisor, SupervisorInput
from .common import (
    Component,
    ModelParameters,
    declare_realtime_priority,
    reference_specs,
    reliable,
    run_specs,
    scenario_from_values,
    set_stamp,
    stamp_ns,
    system_specs,
)
from .law_msgs import law_from_command
from .sim_plant_node import ground_truth_message
from .timing import InputAge, timing_stats

NODE_NAME = 'hardware_bridge'
#: ground_contact is published on change and at least this often (s)
CONTACT_HEARTBEAT_S = 0.02
#: CAN bit rates a CANopen device supports (CiA 301 bit timing table).
CAN_BITRATES = (10_000, 20_000, 50_000, 125_000, 250_000, 500_000, 800_000, 1_000_000)
#: CAN error-frame flag of a bus-off controller (linux/can/error.h CAN_ERR_BUSOFF).
CAN_ERR_BUSOFF = 0x40
SAFE_STATE_POLICIES = ('release', 'engage')
#: The faults ``~/sim/inject`` takes: the name constants of csea_msgs/srv/InjectFault.
SIM_FAULTS = (InjectFault.Request.OVERCURRENT, InjectFault.Request.EMCY,
              InjectFault.Request.HEARTBEAT_LOSS, InjectFault.Request.IMU_GARBAGE,
              InjectFault.Request.IMU_UNPLUG, InjectFault.Request.IMU_HANG,
              InjectFault.Request.BUS_OFF, InjectFault.Request.CLEAR)
#: buses the simulated EPOS can run on: this process's virtual bus, or the loopback bus between
#: processes (csea_ros.hardware.can_udp; the simulated devices then may run in a process of
#: their own, the sim_devices node)
SIMULATED_INTERFACES = ('virtual', 'csea_udp')

_S, _D, _I, _B, _SA = (ParameterType.PARAMETER_STRING, ParameterType.PARAMETER_DOUBLE,
                       ParameterType.PARAMETER_INTEGER, ParameterType.PARAMETER_BOOL,
                       ParameterType.PARAMETER_STRING_ARRAY)


class DeviceStartError(RuntimeError):
    """A device could not be opened or brought up (exit 1, nothing enabled)."""


# -- parameters ------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class Param:
    """One row of the bridge's parameter table: name, default, type, description, bounds."""
    name: str
    default: Any
    kind: int
    description: str
    low: float | None = None
    high: float | None = None
    choices: tuple[str, ...] = ()


def _p(name: str, default: Any, description: str, low: float | None = None,
       high: float | None = None, choices: tuple[str, ...] = ()) -> Param:
    kind = {bool: _B, int: _I, float: _D, str: _S, list: _SA}[type(default)]
    return Param(name, default, kind, description, low, high, choices)


#: Every parameter of the node (read-only), with its range; the rig's values and their sources
#: are in config/nodes/hardware_bridge.yaml.
PARAMS: tuple[Param, ...] = (
    _p('can.interface', 'socketcan', 'python-can interface: socketcan on the rig, virtual in '
       'tests (a python-can interface name)'),
    _p('can.channel', 'can0', 'python-can channel (can0; any name on the virtual bus)'),
    _p('can.bitrate', 1_000_000, 'CAN bit rate (bit/s), one of the CiA 301 rates; ignored by '
       'the virtual bus', 10_000, 1_000_000),
    _p('can.node_id', 1, 'CANopen node id of the EPOS (DIP switches)', 1, 127),
    _p('can.master_node_id', 127, 'node id of our heartbeat (COB-ID 0x700 + id)', 1, 127),
    _p('can.heartbeat_period_s', 0.02, 'drive producer heartbeat 0x1017 and master heartbeat '
       'period (s)', 0.001, 65.535),
    _p('can.feedback_timeout_s', 0.005, 'wait for the TPDOs answering a SYNC (s)', 1e-4, 1.0),
    _p('can.max_missed_feedback', 3, 'consecutive periods without TPDOs before a drive fault',
       1, 1000),
    _p('can.sdo_timeout_s', 0.3, 'SDO response timeout (s)', 0.001, 10.0),
    _p('can.state_timeout_s', 0.3, 'timeout of each DSP-402 state transition (s)', 0.001, 10.0),
    _p('drive.encoder_lines_per_rev', 1000, 'encoder lines per motor turn (0x2210 sub 1; MR '
       'Type L: 4000 quadcounts = 1000 lines)', 16, 7500),
    _p('drive.gear_ratio', 160.0, 'harmonic drive ratio i_G (SHD-20-160)', 1.0, 1000.0),
    _p('drive.torque_constant_nm_per_a', 0.0369, 'motor torque constant k_tau (N m/A)',
       1e-4, 10.0),
    _p('drive.continuous_current_limit_ma', 3470, '0x6410 sub 1 (mA)', 1, 32767),
    _p('drive.output_current_limit_ma', 6940, '0x6410 sub 2, peak (mA)', 1, 32767),
    _p('serial.port', '/dev/ttyUSB0', 'serial device of the Razor IMU'),
    _p('serial.baudrate', 57600, 'serial baud rate (Razor AHRS firmware: 57600)', 2, 4_000_000),
    _p('imu.mode', 'text', 'Razor output format', choices=('text', 'binary')),
    _p('imu.axis', 'pitch', 'Razor angle used as the shank angle',
       choices=('yaw', 'pitch', 'roll')),
    _p('imu.sign', 1, 'calibration: shank angle = sign * radians(axis) + offset_rad; +1 or -1',
       -1, 1),
    _p('imu.offset_rad', 0.0, 'calibration offset (rad), leg in a known pose', -math.pi,
       math.pi),
    _p('imu.gap_fill', 'hold', 'knee angle between the 50 Hz samples',
       choices=('hold', 'extrapolate')),
    _p('imu.max_extrapolation_s', 0.04, 'extrapolation horizon with gap_fill extrapolate (s)',
       1e-3, 1.0),
    _p('watchdog.command_timeout_s', 0.5, 'an actuator_command older than this (s) latches '
       'the safe state (the device goes passive by itself past the law\'s horizon, 0.5 s by '
       'default: this is the latch of a dead controller)', 1e-3, 10.0),
    _p('law.velocity_filter_cutoff_rad_per_s', 0.0, 'low-pass on the drive velocity for the '
       'law (rad/s; 0 = off; section 6.5 uses 100)', 0.0, 1e5),
    _p('law.spring_torque_filter_cutoff_rad_per_s', 0.0, 'low-pass on the spring-torque '
       'estimate (rad/s; 0 = off)', 0.0, 1e5),
    _p('law.fallback_ramp_s', 0.1, 'past the law\'s horizon or in a latched fault: stiffness and '
       'feed-forward ramp to zero over this, the damping stays (s)', 0.0, 10.0),
    _p('law.recovery_ramp_s', 0.05, 'a fresh law after a fallback is blended in over this (s)',
       0.0, 10.0),
    _p('law.brake_engage_tolerance_rad', 0.035, 'the brake locks only this near the setpoint '
       '(rad)', 0.0, 1.0),
    _p('law.brake_engage_max_speed_rad_per_s', 0.5, '... and only this slow (rad/s)', 0.0, 100.0),
    _p('law.passive_damping_nm_s_per_rad', 10.0, 'damping before any law has come '
       '(N m s/rad)', 0.0, 1e4),
    _p('law.torque_limit_nm', 30.0, 'the bridge\'s own torque limit at the gear output (N m; '
       'motor heating on the bench, section 7.4)', 0.0, 1e3),
    _p('watchdog.imu_stale_s', 0.1, 'an IMU sample older than this (s) latches the safe state '
       '(5 frame periods)', 0.025, 10.0),
    _p('watchdog.heartbeat_timeout_s', 0.1, 'drive heartbeat loss time, both directions '
       '(0x1016 consumer and master monitor) (s)', 0.002, 65.0),
    _p('brake.output', 'A', 'EPOS digital output wired to the brake MOSFET',
       choices=tuple(OUTPUT_BITS)),
    _p('brake.safe_state_policy', 'release', 'brake in the safe state: release (= power loss, '
       'the KEB COMBINORM is NOT fail-safe) or engage', choices=SAFE_STATE_POLICIES),
    _p('brake.engage_delay_s', 0.02, 'brake torque rise time t_12 (Eq 5.1; not public) (s)',
       0.0, 5.0),
    _p('control_rate_hz', 1000.0, 'rate of the loop: one RPDO + SYNC per period (Hz)',
       1.0, 5000.0),
    _p('spring_stiffness_nm_per_rad', 269.95, 'k_s for the knee effort k_s (th_a - th_knee) '
       '(N m/rad, measured, section 7.3)', 1.0, 1e5),
    _p('safety.enabled', True, 'the last line: the safety supervisor\'s range, velocity and '
       'spring limits on the bridge\'s own feedback latch the safe state (cause supervisor)'),
    _p('safety.knee_min_rad', -1.5708, 'knee range, low end (rad; the rig: the pendulum\'s '
       'stops; simulated devices: the scenario\'s)', -3.2, 3.2),
    _p('safety.knee_max_rad', 1.5708, 'knee range, high end (rad)', -3.2, 3.2),
    _p('publish_ground_contact', False, 'publish ground_contact (simulated: the scenario, '
       'else false)'),
    _p('diagnostics_rate_hz', 10.0, '/diagnostics rate (Hz), plus at once on every change of '
       'the safe state; 0 = every control period', 0.0, 5000.0),
    _p('stats_path', '', 'write timing statistics (JSON) here at exit; empty: none'),
    _p('start.joint_states_subscribers', 0, 'start the loop (the first SYNC) only once '
       'joint_states has this many matched subscriptions (csea-run: controller, gait_phase, '
       'recorder), so nothing of the run is lost to discovery; 0 = at once', 0, 100),
    _p('start.timeout_s', 30.0, 'start the loop anyway after this long (s), with a warning',
       0.0, 3600.0),
    _p('simulated_devices', False, 'start SimEpos (plant model shaft) and SimRazor in this '
       'process, on the virtual CAN channel and a pty'),
    _p('sim.scenario', '', 'simulated devices: scenario name or YAML path; empty: the dotted '
       'params./reference./scenario. parameters (as csea-run writes them)'),
    _p('sim.set', [''], 'simulated devices: key=value overrides of sim.scenario'),
    _p('sim.duration_s', 0.0, 'simulated devices: stop (exit 0) after this simulated time (s); '
       '0 = run until stopped', 0.0, 36000.0),
    _p('sim.inject_at_start', '', 'simulated devices, tests: a ~/sim/inject fault name injected '
       'as the loop starts (a drive fault at start-up); empty: none'),
)


def _descriptor(p: Param) -> ParameterDescriptor:
    d = ParameterDescriptor(name=p.name, type=p.kind, description=p.description, read_only=True)
    if p.kind == _D and p.low is not None and p.high is not None:
        d.floating_point_range = [FloatingPointRange(from_value=float(p.low),
                                                     to_value=float(p.high), step=0.0)]
    if p.kind == _I and p.low is not None and p.high is not None:
        d.integer_range = [IntegerRange(from_value=int(p.low), to_value=int(p.high), step=1)]
    if p.choices:
        d.additional_constraints = 'one of: ' + ', '.join(p.choices)
    return d


@dataclasses.dataclass(frozen=True)
class BridgeConfig:
    """Validated parameters; :meth:`from_values` raises ParameterError naming the parameter."""

    values: dict[str, Any]
    epos: EposConfig
    razor: RazorConfig
    scaling: DriveScaling

    @staticmethod
    def from_values(values: dict[str, Any]) -> BridgeConfig:
        """Validate the parameter values (bounds, choices, finiteness) and build the
        configuration; raises ParameterError naming the parameter."""
        v = values
        for p in PARAMS:
            x = v[p.name]
            if p.kind == _D and not math.isfinite(x):
                raise ParameterError(f'{p.name}: must be finite, got {x!r}')
            if p.low is not None and p.kind in (_D, _I) and not p.low <= x <= p.high:
                raise ParameterError(f'{p.name}: must lie in [{p.low}, {p.high}], got {x!r}')
            if p.choices and x not in p.choices:
                raise ParameterError(f'{p.name}: expected one of {p.choices}, got {x!r}')
        for name in ('can.interface', 'can.channel', 'serial.port'):
            if not str(v[name]).strip():
                raise ParameterError(f'{name}: must not be empty')
        if v['can.interface'] not in can.interfaces.VALID_INTERFACES:
            raise ParameterError(f"can.interface: unknown python-can interface "
                                 f"{v['can.interface']!r} (socketcan on the rig, virtual in "
                                 'tests)')
        if v['can.bitrate'] not in CAN_BITRATES:
            raise ParameterError(f'can.bitrate: expected one of {CAN_BITRATES}, got '
                                 f"{v['can.bitrate']!r}")
        if v['imu.sign'] not in (1, -1):
            raise ParameterError(f"imu.sign: must be +1 or -1, got {v['imu.sign']!r}")
        if v['watchdog.heartbeat_timeout_s'] <= v['can.heartbeat_period_s']:
            raise ParameterError('watchdog.heartbeat_timeout_s: must exceed '
                                 'can.heartbeat_period_s')
        if v['simulated_devices'] and v['can.interface'] not in SIMULATED_INTERFACES:
            raise ParameterError(f'simulated_devices: needs can.interface one of '
                                 f'{SIMULATED_INTERFACES} (the simulated EPOS runs on a '
                                 "python-can virtual bus or on csea_udp's loopback bus)")
        if not v['simulated_devices'] and v['can.interface'] == 'virtual':
            raise ParameterError("can.interface 'virtual' without simulated_devices: nothing "
                                 'would answer on the bus')
        try:
            scaling = DriveScaling(
                encoder_lines_per_rev=v['drive.encoder_lines_per_rev'],
                gear_ratio=v['drive.gear_ratio'],
                torque_constant_nm_per_a=v['drive.torque_constant_nm_per_a'],
                continuous_current_limit_ma=v['drive.continuous_current_limit_ma'],
                output_current_limit_ma=v['drive.output_current_limit_ma'])
            epos = EposConfig(
                channel=v['can.channel'], interface=v['can.interface'],
                bitrate=v['can.bitrate'], node_id=v['can.node_id'],
                master_node_id=v['can.master_node_id'], scaling=scaling,
                heartbeat_period_s=v['can.heartbeat_period_s'],
                heartbeat_consumer_time_s=v['watchdog.heartbeat_timeout_s'],
                sdo_timeout_s=v['can.sdo_timeout_s'], state_timeout_s=v['can.state_timeout_s'],
                feedback_timeout_s=v['can.feedback_timeout_s'],
                max_missed_feedback=v['can.max_missed_feedback'])
            razor = RazorConfig(
                port=v['serial.port'], baudrate=v['serial.baudrate'],
                binary=v['imu.mode'] == 'binary', axis=v['imu.axis'], sign=v['imu.sign'],
                offset_rad=v['imu.offset_rad'], stale_after_s=v['watchdog.imu_stale_s'],
                gap_fill=v['imu.gap_fill'], max_extrapolation_s=v['imu.max_extrapolation_s'])
        except ValueError as exc:
            raise ParameterError(str(exc)) from None
        return BridgeConfig(dict(v), epos, razor, scaling)


# -- scenarios for the simulated devices ---------------------------------------------------------

def scenario_plant(name_or_path: str) -> str:
    """The ``plant`` of a scenario (:attr:`~csea_ros.model.scenario.Scenario.plant`): which
    node stands in for the hardware in ``csea-run`` ('bridge' = this node with simulated
    devices, 'sim_plant' otherwise)."""
    return load_scenario(name_or_path).plant


def _law_values(scenario: Scenario) -> dict[str, float]:
    """The bridge's ``law.*`` settings from the scenario's parameter set."""
    c = DeviceLawConfig.from_params(scenario.params)
    return {'velocity_filter_cutoff_rad_per_s': c.velocity_filter_cutoff_rad_per_s,
            'spring_torque_filter_cutoff_rad_per_s': c.spring_torque_filter_cutoff_rad_per_s,
            'fallback_ramp_s': c.fallback_ramp_s, 'recovery_ramp_s': c.recovery_ramp_s,
            'brake_engage_tolerance_rad': c.brake_engage_tolerance_rad,
            'brake_engage_max_speed_rad_per_s': c.brake_engage_max_speed_rad_per_s,
            'passive_damping_nm_s_per_rad': c.passive_damping_nm_s_per_rad,
            'torque_limit_nm': c.torque_limit_nm}


def runner_parameters(scenario: Scenario, stats_path: str = '',
                      overrides: dict[str, Any] | None = None) -> dict[str, Any]:
    """Dotted parameters of ``/hardware_bridge`` for ``csea-run`` to run ``scenario`` with the
    bridge and simulated devices instead of ``sim_plant`` (real time only).

    The scenario itself comes from the dotted ``params.* / reference.* / scenario.*`` values
    the runner already writes for every node (``/**``, :func:`~.common.scenario_to_values`);
    these are the bridge's own settings on top (``nest()`` them into the params file).
    """
    rate = float(scenario.params.controller.rate_hz)
    out: dict[str, Any] = {
        'use_sim_time': False,
        'simulated_devices': True,
        'sim.scenario': '',
        'sim.duration_s': float(scenario.run_duration_s),
        'can.interface': 'virtual',
        'can.channel': f'csea-bridge-{scenario.name}',
        'control_rate_hz': rate,
        'spring_stiffness_nm_per_rad': float(scenario.params.actuator.stiffness_nm_per_rad),
        'drive.gear_ratio': float(scenario.params.actuator.gear_ratio),
        'drive.torque_constant_nm_per_a': float(scenario.params.motor.torque_constant_nm_per_a),
        'drive.encoder_lines_per_rev': _encoder_lines(scenario),
        'publish_ground_contact': True,
        # generous times: a shared 2-core machine shows ~80 ms scheduling stalls
        'can.feedback_timeout_s': 0.1,
        'watchdog.command_timeout_s': 0.5,
        **{f'law.{k}': v for k, v in _law_values(scenario).items()},
        'watchdog.heartbeat_timeout_s': 0.4,
        'watchdog.imu_stale_s': 0.3,
        'diagnostics_rate_hz': 10.0,
        'stats_path': stats_path,
    }
    out.update(overrides or {})
    return out


def _encoder_lines(scenario: Scenario) -> int:
    counts = scenario.params.sensors.encoder_counts_per_output_rev
    gear = scenario.params.actuator.gear_ratio
    lines = int(round(counts / (4.0 * gear))) if counts else 1000
    return min(max(lines, 16), 7500)


def scenario_setup(node: Node, values: dict[str, Any]) -> tuple[RunSetup, Any]:
    """The simulated devices' run: ``sim.scenario`` (+ ``sim.set``) or, when that is empty,
    the dotted ``params.* / reference.* / scenario.*`` parameters declared on ``node``
    (read-only; validated by the model).  (setup, the ModelParameters or None)."""
    name = str(values['sim.scenario']).strip()
    if name:
        try:
            scenario = load_scenario(name, parse_set(values['sim.set']))
        except (OSError, ValueError) as exc:
            raise ParameterError(f'sim.scenario: {exc}') from None
        return prepare_run(scenario), None
    specs = system_specs() + reference_specs() + run_specs()
    params = ModelParameters(node, specs, lambda _n: True,
                             lambda v: prepare_run(scenario_from_values(v, specs)))
    return params.model, params


def truth_data(setup: RunSetup, shaft: PlantShaft, sampled: tuple[int, Any], period_s: float,
               stamp: int) -> list[float]:
    """``sim/ground_truth`` (sim_plant's ``GROUND_TRUTH_FIELDS``): ``sampled`` (the shaft's
    ``sampled()``, the plant state the simulated drive sampled at its latest SYNC), with
    ``stamp`` (ns)."""
    k, s = sampled
    j = min(k, setup.disturbance.size - 1)
    sec, nsec = divmod(stamp, 1_000_000_000)
    return [k * period_s, s.actuator_angle, s.actuator_velocity, s.knee_angle,
            s.knee_velocity, s.spring_torque, s.load_torque, float(setup.disturbance[j]),
            s.brake_activation, float(s.locked), shaft.applied_torque_nm, float(k), float(sec),
            float(nsec)]


# -- simulated devices ---------------------------------------------------------------------------

class SimulatedDevices:
    """SimEpos (shaft = the model's plant) + SimRazor (the plant's knee angle) in this process,
    plus the fault injection of ``~/sim/inject``."""

    def __init__(self, setup: RunSetup, cfg: BridgeConfig) -> None:
        self.setup = setup
        self.cfg = cfg
        sc = setup.scenario
        # real time: the plant integrates the wall time between SYNCs (a late period holds the
        # torque longer, as on the bench) and so keeps time with the reference node
        self.shaft = PlantShaft.from_setup(setup, clock=time.monotonic)
        period = 1.0 / float(cfg.values['control_rate_hz'])
        # the physical truth of the axis: the scenario's gear and encoder (the bridge's own
        # drive.* parameters should match; a mismatch shows as wrong SI values, as on a rig)
        truth = DriveScaling(encoder_lines_per_rev=_encoder_lines(sc),
                             gear_ratio=sc.params.actuator.gear_ratio,
                             torque_constant_nm_per_a=sc.params.motor.torque_constant_nm_per_a,
                             continuous_current_limit_ma=cfg.scaling.continuous_current_limit_ma,
                             output_current_limit_ma=cfg.scaling.output_current_limit_ma)
        self.epos = SimEpos(cfg.epos.channel, self.shaft, node_id=cfg.epos.node_id,
                            scaling=truth, cycle_period_s=period,
                            brake_output_bit=OUTPUT_BITS[cfg.values['brake.output']],
                            interface=cfg.epos.interface)
        self.noise_deg = math.degrees(sc.params.sensors.imu_noise_std_rad)
        self.seed = sc.seed
        self.razor: SimRazor | None = None
        self._bus_off: threading.Event | None = None
        self._bus: can.BusABC | None = None
        self.unplugged = False

    def _angles(self, _t_s: float) -> tuple[float, float, float]:
        """A perfectly calibrated mounting: the configured axis shows the knee angle such that
        the bridge's sign and offset recover it."""
        rc = self.cfg.razor
        deg = math.degrees((self.shaft.knee_angle_rad - rc.offset_rad) * rc.sign)
        deg = max(-89.0, min(89.0, deg)) if rc.axis == 'pitch' else deg
        return tuple(deg if a == rc.axis else 0.0 for a in ('yaw', 'pitch', 'roll'))  # type: ignore[return-value]

    def _start_razor(self) -> None:
        self.razor = SimRazor(self._angles, noise_deg=self.noise_deg, seed=self.seed,
                              binary=False).start()
        self.unplugged = False

    def start(self) -> None:
        """Start the simulated EPOS and Razor."""
        self.epos.start()
        self._start_razor()

    @property
    def razor_port(self) -> str:
        """The pseudo-terminal the simulated Razor streams on."""
        assert self.razor is not None
        return self.razor.port

    def stop(self) -> None:
        """Stop the bus-off generator, the simulated Razor and the simulated EPOS."""
        self._stop_bus_off()
        if self.razor is not None:
            self.razor.stop()
        self.epos.stop()

    def _stop_bus_off(self) -> None:
        if self._bus_off is not None:
            self._bus_off.set()
            self._bus_off = None
        if self._bus is not None:
            time.sleep(0.06)
            self._bus.shutdown()
            self._bus = None

    def _start_bus_off(self) -> None:
        if self._bus_off is not None:
            return
        stop = threading.Event()
        self._bus_off = stop
        self._bus = bus = can.Bus(interface=self.cfg.epos.interface,
                                  channel=self.cfg.epos.channel)

        def run() -> None:  # the CAN controller reporting bus-off, as error frames
            frame = can.Message(arbitration_id=CAN_ERR_BUSOFF, is_error_frame=True,
                                is_extended_id=False, dlc=8, data=bytes(8))
            while not stop.is_set():
                try:
                    bus.send(frame)
                except can.CanError:
                    return
                stop.wait(0.05)

        threading.Thread(target=run, daemon=True, name='sim-bus-off').start()

    def inject(self, what: str, emcy_code: int = 0) -> str:
        """Inject the fault ``what`` (one of :data:`SIM_FAULTS`; ``emcy_code`` for ``emcy``);
        returns what was done, raises ValueError for an unknown name or code."""
        what = what.strip()
        assert self.razor is not None
        if what != 'emcy' and emcy_code != 0:
            raise ValueError(f'emcy_code is for fault emcy only, got {emcy_code:#06x} with '
                             f'{what!r}')
        if what == 'overcurrent':
            self.epos.persistent_fault = 0x2310
            self.epos.inject_fault(0x2310)
        elif what == 'emcy':
            if not 0x1000 <= emcy_code <= 0xFFFF:
                raise ValueError('emcy: emcy_code must be an error code 0x1000..0xFFFF, got '
                                 f'{emcy_code:#06x}')
            self.epos.inject_fault(emcy_code)
            return f'injected emcy {emcy_code:#06x}'
        elif what == 'heartbeat_loss':
            self.epos.stop_heartbeat()
        elif what == 'imu_garbage':
            self.razor.wrong_baud = True
        elif what == 'imu_hang':
            self.razor.hang = True
        elif what == 'imu_unplug':
            self.razor.unplug()
            self.unplugged = True
        elif what == 'bus_off':
            self._start_bus_off()
        elif what == 'clear':
            self.epos.persistent_fault = None
            self.epos.resume_heartbeat()
            self.razor.wrong_baud = False
            self.razor.hang = False
            if self.unplugged:
                self.razor.stop()
                self._start_razor()
            self._stop_bus_off()
        else:
            raise ValueError(f'unknown fault {what!r}; known: {", ".join(SIM_FAULTS)}')
        return f'injected {what}'


# -- bus statistics --------------------------------------------------------------------------

# a simulated run ends by the wall clock at most this long after the scenario's length
RUN_END_GRACE_S = 2.0


def frame_bits(dlc: int) -> int:
    """Worst-case bits of a standard (11-bit) CAN data frame with ``dlc`` bytes including bit
    stuffing and the 3-bit interframe space: 47 + 8 n + floor((34 + 8 n - 1) / 4) (Davis, Burns,
    Bril, Lukkien 2007, "Controller Area Network (CAN) schedulability analysis: refuted,
    revisited and revised", Eq 2 with g = 34)."""
    n = max(0, min(8, int(dlc)))
    return 47 + 8 * n + (34 + 8 * n - 1) // 4


class BusMonitor(can.Listener):
    """Counts the frames seen on the master's bus (received ones; our own are added by the
    bridge) and watches for bus-off error frames."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.frames = 0
        self.bits = 0
        self.busoff_frames = 0
        self.last_busoff_s: float | None = None
        self.error_frames = 0

    def on_message_received(self, msg: can.Message) -> None:
        """Count a received frame (python-can listener); note bus-off error frames."""
        with self.lock:
            if msg.is_error_frame:
                self.error_frames += 1
                if msg.arbitration_id & CAN_ERR_BUSOFF:
                    self.busoff_frames += 1
                    self.last_busoff_s = time.monotonic()
                return
            self.frames += 1
            self.bits += frame_bits(msg.dlc)

    def add_own(self, dlcs: tuple[int, ...]) -> None:
        """Count the frames the bridge sent itself, by their data lengths."""
        with self.lock:
            self.frames += len(dlcs)
            self.bits += sum(frame_bits(d) for d in dlcs)

    def totals(self) -> tuple[int, int]:
        """(frames, bits) counted so far, for the bus load estimate."""
        with self.lock:
            return self.frames, self.bits


# -- the node --------------------------------------------------------------------------------

class HardwareBridgeNode(Node):
    """The ``hardware_bridge`` node (``docs/nodes/hardware_bridge.md``)."""
    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self.realtime_priority = declare_realtime_priority(self)
        for p in PARAMS:
            self.declare_parameter(p.name, p.default, _descriptor(p))
        values = {p.name: self.get_parameter(p.name).value for p in PARAMS}
        values['sim.set'] = [s for s in (values['sim.set'] or []) if s]
        if self.get_parameter('use_sim_time').value:
            raise ParameterError('use_sim_time: the hardware bridge runs in real time only')
        self.cfg = BridgeConfig.from_values(values)
        self.values = self.cfg.values
        self.period_s = 1.0 / float(self.values['control_rate_hz'])
        self.stiffness = float(self.values['spring_stiffness_nm_per_rad'])
        self.simulated = bool(self.values['simulated_devices'])
        self.setup: RunSetup | None = None
        self.sim: SimulatedDevices | None = None
        self.finished = False
        self.exit_status = 0
        self.linger_s = 0.3
        if self.simulated:
            self.setup = self._scenario_setup()  # raises ParameterError: nothing started
            rate = self.setup.scenario.params.controller.rate_hz
            if abs(rate - float(self.values['control_rate_hz'])) > 1e-9:
                self.get_logger().warning(f'control_rate_hz {self.values["control_rate_hz"]} '
                                          f'differs from the scenario rate {rate}')
        self.supervisor = self._make_supervisor() if self.values['safety.enabled'] else None
        self.duration_limit_s = (float(self.values['sim.duration_s'])
                                 if self.simulated and self.values['sim.duration_s'] > 0 else 0.0)

        # -- state shared between the loop thread, the executor and the services
        self._io = threading.RLock()
        self._stop = threading.Event()
        self._cmd: ActuatorCommand | None = None
        # the device side of the command (csea_ros.model.device_law), evaluated in the loop
        v = self.values
        self.device = LawEvaluator(DeviceLawConfig(
            self.period_s, float(v['law.velocity_filter_cutoff_rad_per_s']),
            float(v['law.spring_torque_filter_cutoff_rad_per_s']),
            float(v['law.fallback_ramp_s']), float(v['law.recovery_ramp_s']),
            float(v['law.brake_engage_tolerance_rad']),
            float(v['law.brake_engage_max_speed_rad_per_s']),
            float(v['law.passive_damping_nm_s_per_rad']), float(v['law.torque_limit_nm']),
            self.stiffness))
        self._pending: tuple | None = None  # (law or None, stamp) for the loop thread
        self._bad_command: str | None = None
        self._sup_in = SupervisorInput(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, False)
        # the command's age in the loop's running time (a stall of the bridge itself is not the
        # controller's silence: its commands are queued in DDS until the bridge wakes)
        self._cmd_age = InputAge(self.period_s,
                                 max_credit_s=float(self.values['watchdog.command_timeout_s']))
        self._estop = False
        self.faults: dict[str, str] = {}  # cause -> reason (latched)
        self._faults_changed = False
        self.command_log: deque[tuple[float, float]] | None = None  # (time.time(), torque)
        self._tick_wall: list[int] = []
        self._missed = 0
        self._ticks = 0
        self._last_fb: Any = None
        self._last_est: ShankEstimate | None = None
        self._diag_next = 0.0
        self._diag_period = (0.0 if self.values['diagnostics_rate_hz'] == 0 else
                             1.0 / float(self.values['diagnostics_rate_hz']))
        self._t_start = time.monotonic()
        self._bus_t0 = (time.monotonic(), 0, 0)
        self._bus_rate = (0.0, 0.0)  # frames/s, bits/s

        # -- devices: IMU first, the drive's power stage last
        self.bus = BusMonitor()
        self.drive: EposDriver | None = None
        self.brake: BrakeDriver | None = None
        self.imu: RazorImu | None = None
        try:
            self._start_devices()
        except Exception as exc:
            self._close_devices()
            if isinstance(exc, DeviceStartError):
                raise
            raise DeviceStartError(f'{type(exc).__name__}: {exc}') from exc

        qos = reliable(100)
        self.pub_js = self.create_publisher(JointState, 'joint_states', qos)
        self.pub_imu = self.create_publisher(Imu, 'imu', qos)
        self.pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics', reliable(10))
        self.pub_contact = (self.create_publisher(GroundContact, 'ground_contact', qos)
                            if self.values['publish_ground_contact'] else None)
        self.pub_truth = (self.create_publisher(Float64MultiArray, 'sim/ground_truth', qos)
                          if self.simulated else None)
        self.create_subscription(ActuatorCommand, 'actuator_command', self._on_command,
                                 reliable(100))
        self.create_subscription(Bool, 'estop', self._on_estop, reliable(10))
        self.create_service(ResetFault, '~/reset_fault', self._on_reset)
        if self.simulated:
            self.create_service(InjectFault, '~/sim/inject', self._on_inject)
        self._js = JointState()
        self._js.name = ['knee', 'actuator']
        self._imu_msg = Imu()
        self._imu_msg.header.frame_id = 'knee'
        self._imu_msg.linear_acceleration_covariance[0] = -1.0
        self._imu_seq = -1
        self._gc = GroundContact()
        self._contact_last: bool | None = None
        self._contact_next_ns = 0
        self._gt = ground_truth_message()
        self._thread = threading.Thread(target=self._loop, daemon=True, name='bridge-loop')
        self._start_subs = int(self.values['start.joint_states_subscribers'])
        self._start_deadline = time.monotonic() + float(self.values['start.timeout_s'])
        self._start_timer = None
        if self._start_subs > 0:
            from rclpy.clock import Clock, ClockType
            self._start_timer = self.create_timer(0.05, self._maybe_start,
                                                  clock=Clock(clock_type=ClockType.STEADY_TIME))
        else:
            self._start_loop()
        self.get_logger().info(
            f'hardware bridge at {self.values["control_rate_hz"]:g} Hz on '
            f'{self.cfg.epos.interface}:{self.cfg.epos.channel} (node {self.cfg.epos.node_id}), '
            f'IMU {self.cfg.razor.port}, brake safe state {self.values["brake.safe_state_policy"]}'
            + (f', simulated devices: scenario {self.setup.scenario.name}' if self.setup else ''))

    # -- set-up ---------------------------------------------------------------------------------
    def _maybe_start(self) -> None:
        if self.drive is not None:
            self.drive.keep_alive()  # this timer is the loop until the loop starts
        n = self.pub_js.get_subscription_count()
        late = time.monotonic() > self._start_deadline
        if n >= self._start_subs or late:
            if late:
                self.get_logger().warning(f'starting with {n} of {self._start_subs} joint_states '
                                          'subscriptions (start.timeout_s)')
            if self._start_timer is not None:
                self._start_timer.cancel()
            self._start_loop()

    def _start_loop(self) -> None:
        if self._thread.is_alive() or self._stop.is_set():
            return
        self._t_start = time.monotonic()  # the IMU's start-up grace counts from here
        self.get_logger().info('loop started')
        fault = str(self.values['sim.inject_at_start']).strip()
        if fault and self.sim is not None:
            self.get_logger().warning(f'sim.inject_at_start: {self.sim.inject(fault)}')
        self._thread.start()

    def _scenario_setup(self) -> RunSetup:
        setup, self.model_params = scenario_setup(self, self.values)
        return setup

    def _start_devices(self) -> None:
        cfg = self.cfg
        razor_cfg = cfg.razor
        if self.simulated:
            assert self.setup is not None
            self.sim = SimulatedDevices(self.setup, cfg)
            self.sim.start()
            razor_cfg = dataclasses.replace(razor_cfg, port=self.sim.razor_port)
        self.imu = RazorImu(razor_cfg)
        if not self.imu.open():
            raise DeviceStartError(f'IMU on {razor_cfg.port} did not answer: '
                                   f'{self.imu.last_error}')
        self.drive = EposDriver(cfg.epos)
        self.brake = BrakeDriver(self.drive, output=self.values['brake.output'],
                                 safe_state_policy=self.values['brake.safe_state_policy'],
                                 engage_delay_s=self.values['brake.engage_delay_s'])
        self.drive.connect()
        assert self.drive.network is not None and self.drive.network.notifier is not None
        self.drive.network.notifier.add_listener(self.bus)
        self.brake.apply_safe_state()  # outputs written during bring-up: brake per policy
        try:
            self.drive.bring_up()
        except EposError as exc:
            raise DeviceStartError(f'EPOS bring-up on {cfg.epos.interface}:'
                                   f'{cfg.epos.channel} failed: {exc}') from exc

    def _close_devices(self) -> None:
        if self.drive is not None:
            try:
                self.drive.close()  # safe state, consumer off, NMT pre-operational
            except Exception as exc:
                self.get_logger().error(f'drive close: {exc}')
            for line in self.drive.safe_state_log[-8:]:
                self.get_logger().info(f'drive: {line}')
        if self.imu is not None:
            self.imu.close()
        if self.sim is not None:
            self.sim.stop()

    # -- inputs -----------------------------------------------------------------------------------
    def _on_command(self, msg: ActuatorCommand) -> None:
        self._cmd = msg
        self._cmd_age.arrived(time.monotonic())
        try:
            law = law_from_command(msg)
        except ValueError as exc:
            self._bad_command = str(exc)
            law = None
        self._pending = (law, stamp_ns(msg.header.stamp))
        if self.command_log is not None:
            self.command_log.append((time.time(), float(msg.motor_torque)))

    def _on_estop(self, msg: Bool) -> None:
        self._estop = bool(msg.data)

    # -- fault bookkeeping ------------------------------------------------------------------------
    def _latch(self, cause: str, reason: str) -> None:
        if cause not in self.faults:
            self.faults[cause] = reason
            self._faults_changed = True
            self.get_logger().error(f'SAFE STATE ({cause}): {reason}')

    def _imu_problem(self, now: float) -> tuple[str, str] | None:
        imu = self.imu
        assert imu is not None
        if not imu.connected:
            return 'imu_unplugged', f'IMU disconnected: {imu.last_error}'
        est = imu.estimate(now)
        age = math.inf if est is None else est.age_s
        if est is None and now - self._t_start < max(1.0, 5 * self.cfg.razor.stale_after_s):
            return None  # start-up: the first frame is on its way
        if est is None or est.stale:
            c = imu.counters
            bad = c.garbage + c.partial + c.nan + c.out_of_range + c.jump
            if bad > self._imu_bad_seen:
                return 'imu_garbage', (f'IMU sends no valid frame ({bad} rejected: garbage '
                                       f'{c.garbage}, partial {c.partial}, NaN {c.nan}, range '
                                       f'{c.out_of_range}, jump {c.jump}); last sample '
                                       f'{age * 1e3:.0f} ms old')
            return 'imu_stale', (f'IMU stale: last sample {age * 1e3:.0f} ms old (limit '
                                 f'{self.cfg.razor.stale_after_s * 1e3:.0f} ms)')
        return None

    _imu_bad_seen = 0

    def _make_supervisor(self) -> Supervisor:
        """The model's supervisor on the bridge's own feedback: simulated, the scenario's
        parameters; on the rig, the defaults with this drive's gear and the knee range
        ``safety.*`` (no tracking, current or stance checks: the controller's)."""
        if self.setup is not None:
            params = self.setup.scenario.params
        else:
            v = self.values
            base = SystemParams()
            params = dataclasses.replace(
                base,
                actuator=dataclasses.replace(base.actuator, gear_ratio=v['drive.gear_ratio'],
                                             stiffness_nm_per_rad=self.stiffness),
                motor=dataclasses.replace(
                    base.motor, torque_constant_nm_per_a=v['drive.torque_constant_nm_per_a']),
                load=dataclasses.replace(base.load, knee_min_rad=v['safety.knee_min_rad'],
                                         knee_max_rad=v['safety.knee_max_rad']),
                controller=dataclasses.replace(base.controller, rate_hz=1.0 / self.period_s))
            params.validate()
        sup = Supervisor(params)
        sup.check_brake_slip = False  # the brake's state is the drive output, not measured
        return sup

    def _check_limits(self, now: float, fb: Any, est: ShankEstimate, torque: float) -> None:
        """The supervisor's limits on this period's feedback (the last line behind the
        controller's own supervisor): a new violation latches the cause ``supervisor``."""
        sup = self.supervisor
        if sup is None:
            return
        x = self._sup_in
        x.t_s = now
        x.knee_angle = est.angle_rad
        x.actuator_angle = fb.actuator_angle_rad
        x.actuator_velocity = fb.actuator_velocity_rad_s
        x.spring_torque = self.stiffness * (fb.actuator_angle_rad - est.angle_rad)
        x.torque_command = 0.0  # the drive limits its current itself
        x.brake_holding = bool(self.brake is not None and self.brake.commanded_engaged)
        sup.check(x)
        if sup.latched and 'supervisor' not in self.faults:
            self._latch('supervisor', '; '.join(f'{f.name.lower()}: {r}'
                                                for f, r in sup.latched.items()))

    def _check_causes(self, now: float) -> None:
        """Latch every present cause (called each period under the io lock)."""
        if self._estop:
            self._latch('estop', 'estop received')
        age = self._cmd_age.age(now)
        timeout = float(self.values['watchdog.command_timeout_s'])
        if age is not None and age > timeout:
            self._latch('command_watchdog', f'no actuator_command for '
                        f'{age * 1e3:.0f} ms (watchdog {timeout * 1e3:.0f} ms)')
        if self._bad_command is not None:
            self._latch('bad_command', f'actuator_command rejected: {self._bad_command}')
            self._bad_command = None
        problem = self._imu_problem(now)
        if problem is not None:
            self._latch(*problem)
        else:
            c = self.imu.counters  # type: ignore[union-attr]
            self._imu_bad_seen = c.garbage + c.partial + c.nan + c.out_of_range + c.jump
        with self.bus.lock:
            last = self.bus.last_busoff_s
        drive = self.drive
        assert drive is not None
        if last is not None and now - last < 0.25:
            self._latch('bus_off', 'CAN bus-off (error frames from the CAN controller)')
            if drive.fault is None:
                drive.report_fault('bus', 'CAN bus-off', 0x81FD)
        if drive.fault is not None:
            f = drive.fault
            self._latch('drive', f'drive fault ({f.source}): {f.description}')

    # -- the loop ---------------------------------------------------------------------------------
    def _loop(self) -> None:
        period = self.period_s
        next_t = time.monotonic()
        while not self._stop.is_set():
            next_t += period
            try:
                with self._io:
                    self._tick()
            except Exception as exc:  # never let the loop die silently: safe state, exit 1
                self.get_logger().error(f'bridge loop failed: {exc!r}')
                self.exit_status = 1
                self.finished = True
                return
            if self.finished:
                return
            delay = next_t - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            elif delay < -period:
                self._missed += int(-delay / period)
                next_t = time.monotonic()

    def _tick(self) -> None:
        drive, imu, brake = self.drive, self.imu, self.brake
        assert drive is not None and imu is not None and brake is not None
        self._tick_wall.append(time.monotonic_ns())
        self._ticks += 1
        drive.keep_alive()  # master heartbeat from this loop: a hung loop lets the drive time out
        imu.poll()
        now = time.monotonic()
        self._cmd_age.loop_tick(now)
        self._check_causes(now)
        safe = bool(self.faults)
        cmd = self._cmd
        stamp = time.time_ns()  # the node clock: ROS time without sim time = system clock
        fb = None
        pending, self._pending = self._pending, None
        if pending is not None:
            self.device.command(*pending)
        if safe:  # latched: passive (damping kept, stiffness and feed-forward ramp out)
            self.device.command(None, 0)
        if drive.fault is None and drive.enabled:
            fb0, est0 = self._last_fb, self._last_est
            if cmd is None or fb0 is None or est0 is None:
                torque = 0.0
                want_brake = brake.policy.value == 'engage'
            else:  # the law on the freshest feedback (the previous SYNC's) and IMU estimate
                out = self.device.step(stamp, fb0.actuator_angle_rad,
                                       fb0.actuator_velocity_rad_s, est0.angle_rad)
                torque, want_brake = out.torque_nm, out.brake_engage
            if brake.commanded_engaged is not want_brake:
                brake.command(want_brake)
            try:
                fb = drive.cycle(torque)
                self.bus.add_own((6, 0))  # RPDO1 (6 bytes) + SYNC (0 bytes)
            except EposFaultError:
                fb = None  # latched: reported next period
            except can.CanError as exc:
                drive.report_fault('bus', f'CAN send failed (bus-off?): {exc}')
                fb = None
            except EposError as exc:
                self.get_logger().warning(f'cycle: {exc}', throttle_duration_sec=1.0)
        elif drive.fault is not None:
            # the encoder is still readable in a drive fault: joint_states go on (torque 0)
            fb = drive.sample_feedback()
        est = imu.estimate(now)
        self._last_est = est
        if fb is not None:
            self._last_fb = fb
        if fb is not None and fb.fresh and est is not None:
            self._check_limits(now, fb, est, 0.0)
            self._publish_state(stamp, fb, est)
        if est is not None and est.sample_seq != self._imu_seq:  # each IMU sample once (50 Hz)
            self._imu_seq = est.sample_seq
            self._publish_imu(stamp, est)
        if self.sim is not None:
            self._publish_sim(stamp)
        elif self.pub_contact is not None:
            self._publish_contact(stamp, False)
        if self._faults_changed or now >= self._diag_next:
            self._faults_changed = False
            self._diag_next = now + self._diag_period
            self._publish_diagnostics(stamp, now)
        if self.duration_limit_s and self.sim is not None:
            if self.sim.shaft.time_s >= self.duration_limit_s - 0.5 * self.period_s:
                self.get_logger().info(f'simulated run finished after '
                                       f'{self.sim.shaft.time_s:.3f} s '
                                       f'({self.sim.shaft.steps} SYNCs)')
                self.finished = True
            elif now - self._t_start >= self.duration_limit_s + RUN_END_GRACE_S:
                # a drive fault stops the simulated shaft's time: the run still ends on time
                self.get_logger().error(
                    f'run ended by the wall clock after {now - self._t_start:.1f} s with the '
                    f'simulated shaft at {self.sim.shaft.time_s:.3f} s'
                    + (f'; latched: {"; ".join(self.faults.values())}' if self.faults else ''))
                self.finished = True

    # -- publishing -------------------------------------------------------------------------------
    def _publish_state(self, stamp: int, fb: Any, est: ShankEstimate) -> None:
        knee_effort, act_effort = measured_efforts(self.stiffness, fb.actuator_angle_rad,
                                                   est.angle_rad, fb.motor_torque_nm)
        js = self._js
        set_stamp(js.header.stamp, stamp)
        js.position = [est.angle_rad, fb.actuator_angle_rad]
        js.velocity = [est.rate_rad_s, fb.actuator_velocity_rad_s]
        js.effort = [knee_effort, act_effort]
        self.pub_js.publish(js)

    def _publish_imu(self, stamp: int, est: ShankEstimate) -> None:
        imu = self._imu_msg
        set_stamp(imu.header.stamp, stamp)
        o = imu.orientation
        o.x, o.y, o.z, o.w = axis_angle_quaternion(est.angle_rad)
        imu.angular_velocity.y = est.rate_rad_s
        self.pub_imu.publish(imu)

    def _publish_contact(self, stamp: int, contact: bool) -> None:
        """On change, else every CONTACT_HEARTBEAT_S (the controller bounds its age by its
        ``max_contact_age_s``)."""
        if self.pub_contact is None:
            return
        if contact is self._contact_last and stamp < self._contact_next_ns:
            return
        gc = self._gc
        set_stamp(gc.header.stamp, stamp)
        gc.contact = contact
        self.pub_contact.publish(gc)
        self._contact_last = contact
        self._contact_next_ns = stamp + int(CONTACT_HEARTBEAT_S * 1e9)

    def _publish_sim(self, stamp: int) -> None:
        sim, setup = self.sim, self.setup
        assert sim is not None and setup is not None
        sampled = sim.shaft.sampled()
        k = sampled[0]
        self._publish_contact(stamp, bool(setup.contact[min(k, setup.contact.size - 1)]))
        if self.pub_truth is None:
            return
        self._gt.data = truth_data(setup, sim.shaft, sampled, self.period_s, stamp)
        self.pub_truth.publish(self._gt)

    def _bus_rates(self, now: float) -> tuple[float, float]:
        t0, f0, b0 = self._bus_t0
        if now - t0 >= 0.5:
            frames, bits = self.bus.totals()
            self._bus_rate = ((frames - f0) / (now - t0), (bits - b0) / (now - t0))
            self._bus_t0 = (now, frames, bits)
        return self._bus_rate

    def _publish_diagnostics(self, stamp: int, now: float) -> None:
        drive, imu, brake = self.drive, self.imu, self.brake
        assert drive is not None and imu is not None and brake is not None

        def status(name: str, level: bytes, message: str, hw: str,
                   values: dict[str, Any]) -> DiagnosticStatus:
            return DiagnosticStatus(level=level, name=f'{NODE_NAME}: {name}', message=message,
                                    hardware_id=hw, values=[KeyValue(key=k, value=str(v))
                                                            for k, v in values.items()])

        ok, warn, err = DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR
        faults = dict(self.faults)
        summary = status('safe state', err if faults else ok,
                         ('SAFE STATE: ' + '; '.join(f'{k}: {v}' for k, v in faults.items()))
                         if faults else ('waiting for the first actuator_command'
                                         if self._cmd is None else 'running'), NODE_NAME,
                         {'causes': ','.join(faults) or 'none', 'ticks': self._ticks,
                          'missed_periods': self._missed})
        fb = self._last_fb
        hb = drive.last_heartbeat_age_s
        frames_s, bits_s = self._bus_rates(now)
        emcys = [f.description for f in drive.fault_history if f.source == 'emcy']
        fault = drive.fault
        drive_level = err if fault is not None or 'bus_off' in faults else ok
        d = status('drive', drive_level,
                   f'fault ({fault.source}): {fault.description}' if fault is not None else
                   ('CAN bus-off' if 'bus_off' in faults else
                    (fb.state.value if fb is not None else 'no feedback yet')),
                   f'EPOS node {self.cfg.epos.node_id} on {self.cfg.epos.channel}',
                   {'state': fb.state.value if fb is not None else 'unknown',
                    'enabled': drive.enabled,
                    'fault': fault.description if fault is not None else 'none',
                    'fault_source': fault.source if fault is not None else 'none',
                    'emcy_history': '; '.join(emcys[-5:]) or 'none',
                    'heartbeat_age_s': f'{hb:.4f}' if hb is not None else 'none',
                    'bus_frames_per_s': f'{frames_s:.0f}',
                    'bus_load_estimate': f'{bits_s / self.cfg.epos.bitrate:.4f}',
                    'bus_off_frames': self.bus.busoff_frames,
                    'current_ma': fb.current_ma if fb is not None else 'none',
                    'current_limit_active': fb.current_limit_active if fb else 'unknown'})
        est = self._last_est
        rate = imu.measured_rate_hz()
        imu_faults = [k for k in faults if k.startswith('imu')]
        c = imu.counters
        i = status('imu', err if imu_faults else (warn if not imu.rate_ok(now) else ok),
                   faults[imu_faults[0]] if imu_faults else
                   (f'{rate:.1f} Hz' if rate else 'no rate yet'), imu.config.port,
                   {'connected': imu.connected, 'rate_hz': f'{rate:.2f}' if rate else 'none',
                    'sample_age_s': f'{est.age_s:.4f}' if est else 'none',
                    'stale': est.stale if est else True, 'gap_fill': imu.config.gap_fill,
                    'frames_ok': c.frames_ok, 'garbage': c.garbage, 'partial': c.partial,
                    'nan': c.nan, 'out_of_range': c.out_of_range, 'jump': c.jump,
                    'resyncs': c.resyncs, 'serial_errors': c.serial_errors})
        b = status('brake', ok, 'engaged' if brake.commanded_engaged else 'released',
                   f'output {brake.output}',
                   {'policy': brake.policy.value, 'commanded_engaged': brake.commanded_engaged,
                    'output_confirmed': brake.output_confirmed,
                    'reported_engaged': brake.reported_engaged, 'holding': brake.holding})
        age = self._cmd_age.age(now)
        w = status('watchdog', err if 'command_watchdog' in faults else ok,
                   faults.get('command_watchdog', 'ok' if age is not None else 'not armed'),
                   NODE_NAME,
                   {'command_age_s': f'{age:.4f}' if age is not None else 'none',
                    'loop_stalled_s': f'{self._cmd_age.stalled_s:.3f}',
                    'command_timeout_s': self.values['watchdog.command_timeout_s'],
                    'estop': self._estop})
        msg = DiagnosticArray()
        set_stamp(msg.header.stamp, stamp)
        msg.status = [summary, d, i, b, w]
        self.pub_diag.publish(msg)

    # -- services ---------------------------------------------------------------------------------
    def _persisting(self, cause: str, now: float) -> str | None:
        """Why ``cause`` is still present (None when it is gone)."""
        drive, imu = self.drive, self.imu
        assert drive is not None and imu is not None
        if cause == 'estop':
            return 'estop is still true' if self._estop else None
        if cause == 'command_watchdog':
            age = self._cmd_age.age(now)
            timeout = float(self.values['watchdog.command_timeout_s'])
            if age is None or age > timeout:
                return 'actuator_command still stale'
            return None
        if cause == 'bad_command':
            cmd = self._cmd
            return ('the latest actuator_command is still non-finite'
                    if cmd is not None and not math.isfinite(cmd.motor_torque) else None)
        if cause == 'bus_off':
            last = self.bus.last_busoff_s
            return 'bus-off error frames still arriving' if last is not None and \
                now - last < 0.25 else None
        if cause.startswith('imu'):
            problem = self._imu_problem(now)
            return problem[1] if problem is not None else None
        if cause == 'supervisor' and self.supervisor is not None:
            still = self.supervisor.persisting()
            return '; '.join(f'{f.name.lower()}: {r}' for f, r in still.items()) or None
        if cause == 'drive':
            hb = drive.last_heartbeat_age_s
            if hb is None or hb > self.cfg.epos.heartbeat_consumer_time_s:
                return 'no heartbeat from the drive' + (f' for {hb:.3f} s' if hb else '')
            return None
        return None

    def _reopen_imu(self) -> None:
        imu = self.imu
        assert imu is not None
        port = self.sim.razor_port if self.sim is not None else imu.config.port
        imu.close()
        self.imu = RazorImu(dataclasses.replace(imu.config, port=port))
        self.imu.open()
        deadline = time.monotonic() + 3 * self.cfg.razor.stale_after_s + 0.2
        while time.monotonic() < deadline:
            if self.imu.poll():
                return
            time.sleep(0.002)

    def _on_reset(self, request: ResetFault.Request, response: ResetFault.Response
                  ) -> ResetFault.Response:
        reason = request.reason or '(no reason given)'
        with self._io:
            now = time.monotonic()
            if not self.faults:
                response.success, response.message = True, 'no fault latched'
                return response
            imu = self.imu
            assert imu is not None and self.drive is not None
            if any(k.startswith('imu') for k in self.faults) and not imu.connected:
                self._reopen_imu()
                now = time.monotonic()
            self._check_causes(now)
            persisting = {c: self._persisting(c, now) for c in self.faults}
            persisting = {c: why for c, why in persisting.items() if why}
            if persisting:
                response.success = False
                response.message = 'refused: cause persists: ' + '; '.join(
                    f'{c}: {why}' for c, why in persisting.items())
                self.get_logger().warning(f'reset_fault ({reason}) {response.message}')
                return response
            drive = self.drive
            if drive.fault is not None or not drive.enabled:
                try:
                    drive.fault_reset()
                    drive.enable()
                except EposError as exc:
                    response.success = False
                    response.message = f'refused: drive reset failed: {exc}'
                    self.get_logger().warning(f'reset_fault ({reason}) {response.message}')
                    return response
            cleared = ', '.join(self.faults)
            if self.supervisor is not None:
                self.supervisor.reset()
            self.faults.clear()
            self._faults_changed = True
            self._imu_bad_seen = 0
            c = self.imu.counters  # type: ignore[union-attr]
            self._imu_bad_seen = c.garbage + c.partial + c.nan + c.out_of_range + c.jump
            response.success, response.message = True, f'cleared: {cleared}'
            self.get_logger().info(f'reset_fault ({reason}): {response.message}')
            return response

    def _on_inject(self, request: InjectFault.Request, response: InjectFault.Response
                   ) -> InjectFault.Response:
        assert self.sim is not None
        try:
            response.message = self.sim.inject(request.fault, request.emcy_code)
            response.success = True
        except ValueError as exc:
            response.success, response.message = False, str(exc)
        self.get_logger().warning(f'sim/inject {request.fault!r}: {response.message}')
        return response

    # -- shutdown ---------------------------------------------------------------------------------
    def close(self) -> None:
        """Stop the loop, then the orderly disable: current 0, brake per policy, Shutdown,
        heartbeat consumer off, NMT pre-operational; IMU and simulated devices closed."""
        self._stop.set()
        if self._start_timer is not None:
            self._start_timer.cancel()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)
        with self._io:
            self._close_devices()
        self.get_logger().info('orderly shutdown: drive disabled, brake '
                               f'{self.values["brake.safe_state_policy"]}d')
        path = str(self.values['stats_path'])
        if path:
            stats = timing_stats(self._tick_wall, [], int(round(self.period_s * 1e9)))
            stats['loop_missed_periods'] = self._missed
            stats['faults'] = dict(self.faults)
            Path(path).parent.mkdir(parents=True, exist_ok=True)
            Path(path).write_text(json.dumps(stats, indent=2))


# how this node runs, alone (main) or composed (knee_container)
COMPONENT = Component(HardwareBridgeNode, NODE_NAME, __doc__, start_errors=(DeviceStartError,))


def main(args: list[str] | None = None) -> int:
    # The loop waits on CAN notifier threads every period: a shorter GIL switch interval than
    # the default 5 ms cuts the hand-over time (measured: 490 -> 680 SYNC/s on a loaded 2-core
    # machine, benchmarks/bench_bridge.py).
    """Entry point of the ``hardware_bridge`` executable; returns the exit status."""
    sys.setswitchinterval(0.0005)
    return COMPONENT.main(args)



if __name__ == '__main__':
    sys.exit(main())
