"""hardware_bridge as a real process over DDS (loopback, a domain of its own) with its simulated
devices (SimEpos with the plant model as shaft, SimRazor on a pty) in the same process.

A test-side rclpy node (own context and domain) publishes ``actuator_command`` / ``estop``,
subscribes ``joint_states`` / ``imu`` / ``/diagnostics`` and calls ``~/reset_fault`` and
``~/sim/inject``.  Timeouts are generous (the machine shows ~80 ms stalls and is shared) but
bounded.  One bridge process serves the closed-loop, watchdog and fault tests (in file order);
the invalid-parameter tests start their own short-lived processes.
"""
from __future__ import annotations

import contextlib
import math
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from typing import Any

import pytest
from helpers_nodes import REPO, domain_id, node_env, stop

pytestmark = [pytest.mark.ros]

rclpy = pytest.importorskip('rclpy')
from csea_msgs.srv import InjectFault, ResetFault  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus  # noqa: E402
from helpers_command_source import CommandSource  # noqa: E402
from sensor_msgs.msg import Imu, JointState  # noqa: E402
from std_msgs.msg import Bool  # noqa: E402

from csea_ros.hardware.units import DriveScaling  # noqa: E402
from csea_ros.model.plant_io import quaternion_angle  # noqa: E402
from csea_ros.nodes.common import reliable  # noqa: E402

MODULE = 'csea_ros.nodes.hardware_bridge_node'
K_S = 269.95
COMMAND_TIMEOUT_S = 0.3
BRIDGE_ARGS = {
    'simulated_devices': 'true', 'can.interface': 'virtual', 'sim.scenario': 'bench_hold',
    'publish_ground_contact': 'true', 'spring_stiffness_nm_per_rad': str(K_S),
    'watchdog.command_timeout_s': str(COMMAND_TIMEOUT_S), 'watchdog.imu_stale_s': '0.3',
    'watchdog.heartbeat_timeout_s': '0.5', 'can.feedback_timeout_s': '0.1',
    'can.max_missed_feedback': '20', 'diagnostics_rate_hz': '20.0',
}


def bridge_cmd(args: dict[str, str]) -> list[str]:
    out = [sys.executable, '-m', MODULE, '--ros-args']
    for k, v in args.items():
        out += ['-p', f'{k}:={v}']
    return out


def wait_for(cond: Callable[[], Any], timeout: float, what: str) -> Any:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = cond()
        if value:
            return value
        time.sleep(0.01)
    raise AssertionError(f'timeout ({timeout} s) waiting for {what}')


class Probe(CommandSource):
    """Test-side node: publishes commands at ~200 Hz while ``sending``, records the outputs."""

    def __init__(self, domain: int) -> None:
        super().__init__(domain, 'bridge_probe')
        self.js: list[JointState] = []
        self.imu: list[Imu] = []
        self.diag: list[tuple[float, DiagnosticArray]] = []
        self.node.create_subscription(JointState, 'joint_states', self._on_js, reliable(100))
        self.node.create_subscription(Imu, 'imu', self._on_imu, reliable(100))
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag,
                                      reliable(10))
        self.pub_estop = self.node.create_publisher(Bool, 'estop', reliable(10))
        self.reset = self.node.create_client(ResetFault, '/hardware_bridge/reset_fault')
        self.inject_client = self.node.create_client(InjectFault, '/hardware_bridge/sim/inject')
        self.start()

    def setpoint_angle(self) -> float:
        """The brake's setpoint: where the actuator is now (the bridge locks only near it)."""
        with self.lock:
            return float(self.js[-1].position[1]) if self.js else 0.0

    def _on_js(self, msg: JointState) -> None:
        with self.lock:
            self.js.append(msg)
            del self.js[:-2000]

    def _on_imu(self, msg: Imu) -> None:
        with self.lock:
            self.imu.append(msg)
            del self.imu[:-200]

    def _on_diag(self, msg: DiagnosticArray) -> None:
        with self.lock:
            self.diag.append((time.monotonic(), msg))
            del self.diag[:-500]

    def latest_js(self) -> JointState | None:
        with self.lock:
            return self.js[-1] if self.js else None

    def status(self, name: str, since: float = 0.0) -> DiagnosticStatus | None:
        with self.lock:
            for t, arr in reversed(self.diag):
                if t < since:
                    return None
                for st in arr.status:
                    if st.name == f'hardware_bridge: {name}':
                        return st
        return None

    def call(self, client: Any, text: str, timeout: float = 10.0) -> ResetFault.Response:
        """``~/reset_fault`` with the reason ``text``."""
        return self._call(client, ResetFault.Request(reason=text), timeout)

    def inject(self, fault: str, emcy_code: int = 0,
               timeout: float = 10.0) -> InjectFault.Response:
        """``~/sim/inject`` of the fault named ``fault``."""
        return self._call(self.inject_client,
                          InjectFault.Request(fault=fault, emcy_code=emcy_code), timeout)

    def _call(self, client: Any, req: Any, timeout: float) -> Any:
        assert client.wait_for_service(timeout_sec=timeout), 'service not available'
        fut = client.call_async(req)
        wait_for(fut.done, timeout, f'service answer to {req}')
        return fut.result()


@contextlib.contextmanager
def bridge_process(args: dict[str, str]) -> Iterator[tuple[subprocess.Popen, Probe]]:
    """A bridge process and a probe in a domain of their own, up to its first joint_states."""
    domain = domain_id()
    proc = subprocess.Popen(bridge_cmd(args), env=node_env(domain), stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, start_new_session=True,
                            cwd=REPO)
    probe = Probe(domain)
    try:
        wait_for(lambda: proc.poll() is not None or probe.latest_js() is not None, 30.0,
                 'the first joint_states of the bridge')
        assert proc.poll() is None, proc.communicate(timeout=5)[0]
        yield proc, probe
    finally:
        probe.sending = False
        probe.close()
        if proc.poll() is None:
            stop(proc, timeout=15)


@pytest.fixture(scope='module')
def bridge() -> Iterator[tuple[subprocess.Popen, Probe]]:
    with bridge_process(dict(BRIDGE_ARGS, **{'can.channel': f'bridge-test-{os.getpid()}'})) as b:
        yield b


def _running(probe: Probe, torque: float = 0.0) -> None:
    """Commands flowing and no fault latched (resetting what earlier tests left)."""
    probe.torque, probe.brake, probe.sending = torque, False, True
    time.sleep(0.2)
    st = probe.status('safe state')
    if st is not None and st.level == DiagnosticStatus.ERROR:
        resp = probe.call(probe.reset, 'test set-up')
        assert resp.success, resp.message
    wait_for(lambda: (s := probe.status('safe state', time.monotonic() - 0.2)) is not None
             and s.level == DiagnosticStatus.OK, 5.0, 'an OK safe-state status')


@pytest.mark.flaky(reruns=2)  # a VM freeze of the whole machine: see requirements
def test_closed_loop_commands_to_can_to_plant_to_joint_states(bridge) -> None:
    proc, probe = bridge
    _running(probe, torque=3.0)
    time.sleep(0.5)
    scaling = DriveScaling()
    applied = scaling.current_ma_to_output_torque_nm(scaling.output_torque_nm_to_setpoint_ma(3.0))
    js = wait_for(lambda: (m := probe.latest_js()) is not None and m.effort[1] != 0.0 and m,
                  5.0, 'joint_states with the commanded torque')
    assert list(js.name) == ['knee', 'actuator']
    knee, act = js.position
    # actuator effort = the drive's current actual (mA) in N m at the gear output
    assert js.effort[1] == pytest.approx(applied, abs=1e-12)
    # actuator angle = integer quadcounts x 2 pi / (4 x 1000 x 160)
    counts = act / scaling.output_rad_per_quadcount
    assert abs(counts - round(counts)) < 1e-6
    # knee effort = k_s (theta_a - theta_knee) from the published angles
    assert js.effort[0] == pytest.approx(K_S * (act - knee), rel=1e-9, abs=1e-9)
    # the pendulum on the spring moves with a positive torque (bench_hold starts at rest)
    first = probe.js[0].position[1]
    assert act > first + 100 * scaling.output_rad_per_quadcount
    # IMU: rotation about +y by the knee angle, like sim_plant
    with probe.lock:
        imu = probe.imu[-1]
    q = (imu.orientation.x, imu.orientation.y, imu.orientation.z, imu.orientation.w)
    assert abs(quaternion_angle(q) - knee) < 0.05
    assert imu.header.frame_id == 'knee' and imu.linear_acceleration_covariance[0] == -1.0
    # about the control rate (1 kHz), generous for a loaded machine
    with probe.lock:
        stamps = [m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for m in probe.js[-400:]]
    rate = (len(stamps) - 1) / (stamps[-1] - stamps[0])
    assert rate > 300, rate
    # brake command reaches the drive's digital output (read back in TPDO2)
    probe.torque, probe.brake = 0.0, True
    wait_for(lambda: (s := probe.status('brake', time.monotonic() - 0.1)) is not None
             and dict((kv.key, kv.value) for kv in s.values)['reported_engaged'] == 'True',
             5.0, 'brake reported engaged')
    probe.brake = False
    drive = probe.status('drive')
    values = {kv.key: kv.value for kv in drive.values}
    assert values['state'] == 'operation enabled' or 'enabled' in values['state'].lower()
    assert float(values['bus_load_estimate']) > 0.0


@pytest.mark.fault
def test_watchdog_safe_state_then_reset(bridge) -> None:
    proc, probe = bridge
    _running(probe, torque=2.0)
    probe.sending = False
    t0 = time.monotonic()
    st = wait_for(lambda: (s := probe.status('safe state', t0)) is not None
                  and s.level == DiagnosticStatus.ERROR and s, COMMAND_TIMEOUT_S + 1.5,
                  'the watchdog ERROR')
    assert 'command_watchdog' in st.message and 'no actuator_command' in st.message
    elapsed = time.monotonic() - t0
    assert elapsed >= COMMAND_TIMEOUT_S * 0.9
    # current zero in the safe state
    wait_for(lambda: (m := probe.latest_js()) is not None and m.effort[1] == 0.0, 2.0,
             'zero actuator effort')
    resp = probe.call(probe.reset, 'test: still no commands')
    assert not resp.success and 'command_watchdog' in resp.message and 'persists' in resp.message
    probe.sending = True
    time.sleep(0.2)
    resp = probe.call(probe.reset, 'test: commands are back')
    assert resp.success, resp.message
    wait_for(lambda: (m := probe.latest_js()) is not None and m.effort[1] != 0.0, 3.0,
             'torque applied again after the reset')


def test_inject_refuses_what_it_does_not_know(bridge) -> None:
    """A request the simulated devices cannot carry out is refused with the reason and changes
    nothing: the bridge keeps applying torque, no safe state."""
    proc, probe = bridge
    _running(probe, torque=1.0)
    t0 = time.monotonic()
    for fault, code, reason in (('melt', 0, 'unknown fault'),
                                (InjectFault.Request.EMCY, 0x0042, '0x1000..0xFFFF'),
                                (InjectFault.Request.OVERCURRENT, 0x2310, 'emcy only')):
        resp = probe.inject(fault, code)
        assert not resp.success and reason in resp.message, (fault, resp.message)
    time.sleep(0.3)
    st = probe.status('safe state', t0)
    assert st is None or st.level == DiagnosticStatus.OK, st.message
    wait_for(lambda: (m := probe.latest_js()) is not None and m.effort[1] != 0.0, 3.0,
             'torque still applied')


@pytest.mark.fault
@pytest.mark.parametrize('inject, expect', [
    ('overcurrent', 'over-current'),
    ('heartbeat_loss', 'heartbeat'),
    ('imu_garbage', 'IMU sends no valid frame'),
    ('imu_unplug', 'IMU disconnected'),
    ('bus_off', 'bus-off'),
])
def test_injected_fault_safe_state_refused_then_accepted(bridge, inject: str,
                                                         expect: str) -> None:
    proc, probe = bridge
    _running(probe, torque=1.0)
    t0 = time.monotonic()
    resp = probe.inject(inject)
    assert resp.success, resp.message
    st = wait_for(lambda: (s := probe.status('safe state', t0)) is not None
                  and s.level == DiagnosticStatus.ERROR and expect in s.message and s, 5.0,
                  f'ERROR diagnostic naming {expect!r}')
    assert 'SAFE STATE' in st.message
    if inject == 'overcurrent':  # a drive fault with the drive reachable: the encoder goes on
        first = probe.latest_js()
        assert first is not None
        time.sleep(0.3)
        later = probe.latest_js()
        assert later is not None and \
            (later.header.stamp.sec, later.header.stamp.nanosec) > \
            (first.header.stamp.sec, first.header.stamp.nanosec), 'joint_states stopped'
        assert later.effort[1] == pytest.approx(0.0, abs=0.05)  # no current in the fault
    time.sleep(0.3)
    resp = probe.call(probe.reset, f'test: {inject} still present')
    assert not resp.success and 'refused' in resp.message, resp.message
    assert probe.inject(InjectFault.Request.CLEAR).success
    time.sleep(0.8)  # heartbeats / IMU frames / quiet bus return
    resp = probe.call(probe.reset, f'test: {inject} cleared')
    assert resp.success, resp.message
    wait_for(lambda: (s := probe.status('safe state', time.monotonic() - 0.1)) is not None
             and s.level == DiagnosticStatus.OK, 5.0, 'OK after the reset')
    wait_for(lambda: (m := probe.latest_js()) is not None and m.effort[1] != 0.0, 5.0,
             'torque applied again')


@pytest.mark.fault
def test_estop_latches_and_reset_needs_estop_false(bridge) -> None:
    proc, probe = bridge
    _running(probe, torque=1.0)
    t0 = time.monotonic()
    probe.pub_estop.publish(Bool(data=True))
    wait_for(lambda: (s := probe.status('safe state', t0)) is not None
             and 'estop' in s.message, 5.0, 'estop diagnostic')
    assert not probe.call(probe.reset, 'estop still on').success
    probe.pub_estop.publish(Bool(data=False))
    time.sleep(0.2)
    assert probe.call(probe.reset, 'estop off').success


@pytest.mark.fault
def test_sigint_disables_the_drive_in_order(bridge) -> None:
    proc, probe = bridge
    probe.sending = False
    rc, out, _ = stop(proc, timeout=15)
    assert rc == 0, out[-3000:]
    assert 'orderly shutdown' in out
    assert 'NMT pre-operational sent' in out and 'controlword Shutdown 0x06: ok' in out


def _freeze(proc: subprocess.Popen, probe: Probe, before_s: float, freeze_s: float,
            after_s: float) -> None:
    """Probe silent from ``before_s`` ahead of a SIGSTOP of the whole bridge process for
    ``freeze_s`` to ``after_s`` after it: no command can reach the bridge before its first
    ticks on waking."""
    probe.sending = False
    time.sleep(before_s)
    os.killpg(proc.pid, signal.SIGSTOP)
    time.sleep(freeze_s)
    os.killpg(proc.pid, signal.SIGCONT)
    time.sleep(after_s)
    probe.sending = True


@pytest.mark.fault
def test_a_freeze_of_the_bridge_itself_does_not_trip_the_command_watchdog() -> None:
    """On waking from a freeze of its own process the bridge must not blame the controller
    (this VM freezes processes for up to 300 ms; CI once latched a 302 ms "silence" this way).

    1. A 250 ms freeze inside 380 ms of probe silence: 130 ms of the loop's running time (the
       probe may itself stall 170 ms more), 350 ms of wall time at the first tick, above the
       300 ms watchdog: no latch.
    2. The probe really goes silent: the watchdog latches after about its time.
    3. A 700 ms freeze, longer than the watchdog: at most the watchdog time is credited (the
       bridge was blind for longer than the watchdog allows), so it latches on waking.
    The IMU and heartbeat limits are raised above the freezes because the simulated Razor and
    drive freeze with the bridge (a real Razor's frames wait in the tty buffer)."""
    args = dict(BRIDGE_ARGS, **{'can.channel': f'bridge-freeze-{os.getpid()}',
                                'watchdog.imu_stale_s': '2.0',
                                'watchdog.heartbeat_timeout_s': '2.0',
                                'can.max_missed_feedback': '1000'})

    def stalled(s: DiagnosticStatus) -> float:
        return float(dict((kv.key, kv.value) for kv in s.values)['loop_stalled_s'])

    def safe_states(since: float) -> list[DiagnosticStatus]:
        with probe.lock:
            return [st for t, arr in probe.diag if t >= since for st in arr.status
                    if st.name == 'hardware_bridge: safe state']

    with bridge_process(args) as (proc, probe):
        _running(probe, torque=1.0)
        t0 = time.monotonic()
        _freeze(proc, probe, 0.1, 0.25, 0.03)
        st = wait_for(lambda: (s := probe.status('watchdog', time.monotonic() - 0.1))
                      is not None and stalled(s) > 0.2 and s, 5.0,
                      'the freeze counted as a stall of the bridge loop')
        time.sleep(0.5)
        seen = safe_states(t0)
        assert seen and all(x.level == DiagnosticStatus.OK for x in seen), \
            [x.message for x in seen if x.level != DiagnosticStatus.OK]
        assert st.level == DiagnosticStatus.OK
        probe.sending = False  # the controller really goes silent
        t1 = time.monotonic()
        st = wait_for(lambda: (s := probe.status('safe state', t1)) is not None
                      and s.level == DiagnosticStatus.ERROR and s, COMMAND_TIMEOUT_S + 2.0,
                      'the watchdog ERROR after the commands stopped')
        assert 'command_watchdog' in st.message
        assert time.monotonic() - t1 >= 0.9 * COMMAND_TIMEOUT_S
        _running(probe, torque=1.0)  # commands back, fault reset
        t2 = time.monotonic()
        _freeze(proc, probe, 0.05, 0.7, 0.05)
        st = wait_for(lambda: (s := probe.status('safe state', t2)) is not None
                      and s.level == DiagnosticStatus.ERROR and s, 5.0,
                      'the watchdog ERROR after a freeze longer than the watchdog')
        assert 'command_watchdog' in st.message, st.message


@pytest.mark.parametrize('override, message', [
    ({'brake.safe_state_policy': 'clamp'}, 'brake.safe_state_policy'),
    ({'imu.sign': '0'}, 'imu.sign'),
    ({'can.node_id': '200'}, 'can.node_id'),
    ({'can.bitrate': '300000'}, 'can.bitrate'),
    ({'simulated_devices': 'false'}, "can.interface 'virtual'"),
    ({'sim.scenario': 'no_such_scenario'}, 'scenario not found'),
    ({'watchdog.command_timeout_s': 'nan'}, 'watchdog.command_timeout_s'),
])
def test_invalid_parameters_exit_with_a_clear_error(override: dict[str, str],
                                                    message: str) -> None:
    args = dict(BRIDGE_ARGS, **{'can.channel': f'bad-{os.getpid()}'}, **override)
    r = subprocess.run(bridge_cmd(args), env=node_env(domain_id()), capture_output=True,
                       text=True, timeout=60, cwd=REPO)
    assert r.returncode == 2, r.stdout + r.stderr
    assert message in r.stderr, r.stderr
    assert 'bring-up' not in (r.stdout + r.stderr) and 'hardware bridge at' not in r.stderr


@pytest.mark.fault
def test_missing_can_device_exits_1_without_enabling() -> None:
    args = dict(BRIDGE_ARGS, **{'simulated_devices': 'false', 'can.interface': 'socketcan',
                                'can.channel': 'nosuchcan0', 'serial.port': '/dev/nonexistent'})
    r = subprocess.run(bridge_cmd(args), env=node_env(domain_id()), capture_output=True,
                       text=True, timeout=60, cwd=REPO)
    assert r.returncode == 1, r.stdout + r.stderr
    assert 'device start failed' in r.stderr and '/dev/nonexistent' in r.stderr


def test_rig_params_file_is_complete_and_valid() -> None:
    """config/nodes/hardware_bridge.yaml: every key is a parameter of the node and the set
    validates (socketcan can0, /dev/ttyUSB0 at 57600)."""
    import yaml

    from csea_ros.nodes.hardware_bridge_node import PARAMS, BridgeConfig

    doc = yaml.safe_load((REPO / 'config' / 'nodes' / 'hardware_bridge.yaml').read_text())
    flat: dict[str, Any] = {}

    def walk(prefix: str, node: Any) -> None:
        if isinstance(node, dict):
            for k, v in node.items():
                walk(f'{prefix}.{k}' if prefix else k, v)
        else:
            flat[prefix] = node
    walk('', doc['/**']['ros__parameters'])
    known = {p.name: p for p in PARAMS}
    assert set(flat) <= set(known), set(flat) - set(known)
    for name, value in flat.items():
        assert type(value) is type(known[name].default), name  # ROS parameters are typed
    values = {p.name: p.default for p in PARAMS}
    values.update(flat)
    cfg = BridgeConfig.from_values(values)
    assert (cfg.epos.interface, cfg.epos.channel, cfg.razor.port, cfg.razor.baudrate) == \
        ('socketcan', 'can0', '/dev/ttyUSB0', 57600)


def test_runner_parameters_for_the_bridge_scenarios() -> None:
    from csea_ros.model.scenario import load_scenario
    from csea_ros.nodes.hardware_bridge_node import PARAMS, runner_parameters, scenario_plant

    for name in ('bench_sine_bridge', 'bench_gait_bridge'):
        assert scenario_plant(name) == 'bridge'
        sc = load_scenario(name, [('cycles', 2)])
        assert sc.plant == 'bridge'
        p = runner_parameters(sc)
        assert p['simulated_devices'] is True and p['sim.scenario'] == ''
        assert p['sim.duration_s'] == sc.run_duration_s
        assert set(p) - {'use_sim_time'} <= {q.name for q in PARAMS}
    assert scenario_plant('bench_sine') == 'sim_plant'


@pytest.mark.flaky(reruns=2)  # a VM freeze of the whole machine: see requirements
@pytest.mark.parametrize('sim_devices', ['process', 'bridge'])
def test_closed_loop_with_controller_and_reference_tracks_like_sim_plant(
        tmp_path, sim_devices: str) -> None:
    """``csea-run --scenario bench_sine_bridge`` (3 periods of the 0.5 Hz, 10 deg sine, 250 Hz,
    see the scenario file): reference + impedance_controller + gait_phase + recorder +
    hardware_bridge with the simulated EPOS and the SimRazor (pty) in a ``sim_devices`` process
    of their own on the loopback CAN bus csea_udp (``process``, csea-run's default) or inside
    the bridge on python-can's virtual bus (``bridge``), real time; the
    summary's max knee error (the plant's true knee angle against the reference, analysed
    period only) is that of the in-process loop (same scenario: 50 Hz IMU model, 640000-count
    encoder, 250 Hz) plus what the bridge adds:

    (a) the one-period feedback delay of ``cycle()`` (the torque computed from the SYNC-k
        feedback acts from SYNC k + 1): A w T = 0.1745 x 3.14 x 0.004 s = 0.13 deg;
    (b) the IMU's 50 Hz frames reach the driver through the pty at their own phase (up to
        20 ms older than the in-process model's sample-and-hold): 0.011 rad of knee-angle lag at
        the peak velocity, entering the torque only through the inertia-shaping term
        (1 - I_a/I_a,d) k_s dtheta ~ 0.33 N m, a fraction of a degree through the impedance:
        0.35 deg budgeted;
    (c) encoder quantisation: the simulated drive counts the same 2 pi / 640000 rad (0.0006
        deg) as the in-process sensor model, velocity in whole motor rpm (6.5e-4 rad/s at the
        output): nothing measurable;
    (d) real time on a shared 2-core machine: during a stall of g seconds (the bridge's
        largest period overrun, from its plant_timing.json: the bridge process, and with it
        the simulated plant, is frozen; or the largest gap between consecutive commands, a
        controller outage: the bridge holds the last torque, its watchdog is 0.3 s) the
        reference moves A w g; g capped at 0.3 s.  Not a speed assertion: the stall only
        widens the bound (this VM shows 80-100 ms stalls even when idle).  With the devices
        in their own process a stall of that process delays the TPDOs, which the bridge sees
        as its own period overrun (it waits for them): the same g.
    """
    import json

    import numpy as np

    from csea_ros.model.scenario import load_scenario
    from csea_ros.model.simulation import simulate, summarise

    sets = [('cycles', 3)]
    sc = load_scenario('bench_sine_bridge', sets)
    assert sc.plant == 'bridge' and sc.params.controller.rate_hz == 250.0
    out = tmp_path / 'run'
    cmd = [sys.executable, '-m', 'csea_ros.cli.run', '--scenario', 'bench_sine_bridge',
           '--set', 'cycles=3', '--out', str(out), '--no-plot', '--timeout', '90',
           '--sim-devices', sim_devices]
    r = subprocess.run(cmd, env=node_env(domain_id()), capture_output=True, text=True,
                       timeout=150, cwd=REPO)
    summary = json.loads((out / 'summary.json').read_text())
    timing = summary['graph']['plant_timing']
    print(r.stdout[-1500:], json.dumps(timing))
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    assert summary['graph']['plant'] == 'bridge' and summary['graph']['mode'] == 'realtime'
    assert ('sim_devices' in summary['graph']['processes']) is (sim_devices == 'process')
    assert summary['stable'] and summary['cycles'] >= 1
    # no latched safe state (a freeze of the bridge itself does not age commands: InputAge)
    assert timing['faults'] == {}, timing['faults']
    a, w = sc.reference.amplitude_rad, 2 * math.pi * sc.reference.frequency_hz
    period = 1.0 / sc.params.controller.rate_hz
    from csea_ros.analysis.bag import read_run
    rec = read_run(out / 'run.mcap')
    js_st = rec.series('joint_states', 'header.stamp')[1].astype(np.int64)
    cmd_st = np.sort(rec.series('actuator_command', 'header.stamp')[1].astype(np.int64))
    cmd_st = cmd_st[(cmd_st >= js_st.min()) & (cmd_st <= js_st.max())]  # the run itself
    gap = float(np.max(np.diff(cmd_st))) * 1e-9 if cmd_st.size > 1 else 0.0
    stall = min(0.3, max(0.0, timing['jitter_us']['max'] * 1e-6, gap))
    tol = 0.13 + 0.35 + math.degrees(a * w * stall)
    sim_err = summarise(simulate(sc))['knee_error_max_deg']['all']
    bridge_err = summary['knee_error_max_deg']['all']
    print(f'knee error max: bridge {bridge_err:.3f} deg, in-process {sim_err:.3f} deg, '
          f'tolerance {tol:.2f} deg (longest outage {stall * 1e3:.0f} ms, period '
          f'{period * 1e3:g} ms)')
    assert np.isfinite(bridge_err)
    assert bridge_err <= sim_err + tol, (bridge_err, sim_err, tol)


@pytest.mark.fault
def test_the_supervisor_is_the_bridges_last_line() -> None:
    """The bridge checks the supervisor's range, velocity and spring limits on its own feedback:
    with the knee's range narrowed to +-0.6 deg (the margin inside the bench's +-90 deg stops)
    the hold's 1.5 deg swing latches the cause ``supervisor`` naming ``range_of_motion``; the
    reset is refused while the knee is outside (or accepted once it is back inside)."""
    args = dict(BRIDGE_ARGS, **{'can.channel': f'bridge-sup-{os.getpid()}',
                                'sim.set': '[params.safety.range_margin_rad=1.56]'})
    with bridge_process(args) as (_proc, probe):
        probe.torque, probe.brake, probe.sending = 0.0, False, True
        t0 = time.monotonic()
        st = wait_for(lambda: (s := probe.status('safe state', t0)) is not None
                      and s.level == DiagnosticStatus.ERROR and 'range_of_motion' in s.message
                      and s, 10.0, 'ERROR naming range_of_motion')
        assert 'supervisor' in st.message and 'outside' in st.message
        # joint_states go on in the safe state (the encoder and the IMU are read)
        first = probe.latest_js()
        time.sleep(0.3)
        assert probe.latest_js() is not first


@pytest.mark.fault
def test_a_drive_fault_at_start_up_ends_the_run_on_time_with_the_encoder_published() -> None:
    """An over-current EMCY as the loop starts: the drive's power stage is off (no current), the
    safe state names the fault, joint_states keep coming from the encoder (a SYNC without a
    setpoint each period, which also keeps the simulated shaft's time), and the run ends on
    time by itself (exit 0): no hang, no heartbeat loss at start-up."""
    args = dict(BRIDGE_ARGS, **{'can.channel': f'bridge-start-{os.getpid()}',
                                'sim.inject_at_start': 'overcurrent', 'sim.duration_s': '8.0'})
    t_start = time.monotonic()
    with bridge_process(args) as (proc, probe):
        st = wait_for(lambda: (s := probe.status('safe state')) is not None
                      and s.level == DiagnosticStatus.ERROR and 'over-current' in s.message
                      and s, 10.0, 'ERROR naming the over-current')
        assert st is not None
        first = probe.latest_js()
        time.sleep(0.3)
        assert probe.latest_js() is not first, 'joint_states stopped in the drive fault'
        assert probe.latest_js().effort[1] == pytest.approx(0.0, abs=0.05)  # no current
        assert 'heartbeat' not in st.message
        code = proc.wait(timeout=30)
        assert code == 0
        # the loop starts within seconds; 8 s of run + 2 s of wall-clock grace at the latest
        assert time.monotonic() - t_start < 8.0 + 2.0 + 15.0
