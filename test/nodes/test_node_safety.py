"""Parameters and safe state of the nodes, as real processes over DDS (loopback).

Invalid values at start (range and model validation), a missing params file, invalid values via
set_parameters at runtime (rejected with the model's reason, nothing changes), read-only
parameters, an unknown recorder topic, a bad scenario: clear errors, and the controller outputs
zero torque with a fault code (never a stale or missing input).
"""
from __future__ import annotations

import os
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')

import rclpy  # noqa: E402
from csea_msgs.msg import ActuatorCommand, ControllerState, GroundContact  # noqa: E402
from helpers_nodes import REPO, domain_id, node_env, start_node, stop  # noqa: E402
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue  # noqa: E402
from rcl_interfaces.srv import GetParameters, SetParameters  # noqa: E402
from rclpy.context import Context  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

pytestmark = pytest.mark.ros
CTRL = 'csea_ros.nodes.impedance_controller_node'
CTRL_PARAMS = str(REPO / 'config' / 'nodes' / 'impedance_controller.yaml')


def _run_node(module: str, *ros_args: str, timeout: float = 20.0) -> subprocess.CompletedProcess:
    cmd = [sys.executable, '-m', module, '--ros-args', *ros_args]
    return subprocess.run(cmd, env=node_env(domain_id()), capture_output=True, text=True,
                          timeout=timeout)


@pytest.mark.parametrize('module', ['csea_ros.nodes.impedance_controller_node',
                                    'csea_ros.nodes.sim_plant_node',
                                    'csea_ros.nodes.reference_node',
                                    'csea_ros.nodes.gait_phase_node',
                                    'csea_ros.nodes.recorder_node'])
def test_missing_params_file(module: str) -> None:
    r = _run_node(module, '--params-file', '/nonexistent/params.yaml')
    assert r.returncode == 2
    assert 'params file not found: /nonexistent/params.yaml' in r.stderr


@pytest.mark.parametrize('override, message', [
    ('params.actuator.stiffness_nm_per_rad:=-5.0', 'stiffness_nm_per_rad'),  # descriptor range
    ('params.controller.fsm.stance_end_fraction:=0.9', 'must exceed stance_end_fraction'),
    ('params.controller.fsm.trigger:=sometimes', 'trigger'),
    ('fault_brake:=maybe', 'fault_brake'),
])
def test_invalid_parameter_at_start(override: str, message: str) -> None:
    r = _run_node(CTRL, '--params-file', CTRL_PARAMS, '-p', override)
    assert r.returncode == 2, r.stderr
    assert 'invalid parameter' in r.stderr and message in r.stderr, r.stderr


class _Client:
    def __init__(self, domain: int) -> None:
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = rclpy.create_node('test_client', context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.commands: list[ActuatorCommand] = []
        self.states: list[ControllerState] = []
        self.node.create_subscription(ActuatorCommand, 'actuator_command',
                                      self.commands.append, 100)
        self.node.create_subscription(ControllerState, 'controller_state',
                                      self.states.append, 100)
        self.pub_js = self.node.create_publisher(JointState, 'joint_states', 10)
        self.pub_gc = self.node.create_publisher(GroundContact, 'ground_contact', 10)
        self.set_cli = self.node.create_client(SetParameters,
                                               '/impedance_controller/set_parameters')
        self.get_cli = self.node.create_client(GetParameters,
                                               '/impedance_controller/get_parameters')

    def publish_sample(self, t_ns: int, knee: float = 0.1) -> None:
        """A ground contact and a joint state stamped ``t_ns`` (the controller's inputs)."""
        js = JointState(name=['knee', 'actuator'], position=[knee, 0.2], velocity=[0.0, 0.0],
                        effort=[0.0, 0.0])
        js.header.stamp.sec, js.header.stamp.nanosec = divmod(t_ns, 1_000_000_000)
        gc = GroundContact(contact=False)
        gc.header.stamp = js.header.stamp
        self.pub_gc.publish(gc)
        self.pub_js.publish(js)

    def spin(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.01)

    def call(self, client, request):
        assert client.wait_for_service(timeout_sec=15.0)
        fut = client.call_async(request)
        end = time.monotonic() + 10.0
        while not fut.done() and time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.05)
        assert fut.done()
        return fut.result()

    def set(self, name: str, value: float | bool) -> tuple[bool, str]:
        pv = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=float(value))
        req = SetParameters.Request(parameters=[Parameter(name=name, value=pv)])
        res = self.call(self.set_cli, req).results[0]
        return res.successful, res.reason

    def get(self, name: str) -> float:
        res = self.call(self.get_cli, GetParameters.Request(names=[name]))
        return res.values[0].double_value

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


@pytest.fixture()
def controller() -> Iterator[tuple[_Client, subprocess.Popen]]:
    dom = domain_id()
    proc = start_node(CTRL, dom, '--params-file', CTRL_PARAMS, '-p', 'lockstep:=false')
    client = _Client(dom)
    try:
        yield client, proc
    finally:
        client.close()
        rc, _out, err = stop(proc)
        assert rc == 0, err  # SIGINT: clean shutdown


def test_runtime_set_parameters_validated_and_safe_state(controller) -> None:
    client, proc = controller
    name = 'params.controller.swing_flexion.stiffness_nm_per_rad'
    assert client.get(name) == 200.0
    # model validation: the reason comes from csea_ros.model.params, nothing changes
    ok, reason = client.set('params.controller.fsm.stance_end_fraction', 0.9)
    assert not ok and 'must exceed stance_end_fraction' in reason
    ok, reason = client.set(name, -1.0)  # descriptor range
    assert not ok and reason
    ok, reason = client.set('params.actuator.stiffness_nm_per_rad', 300.0)  # read-only
    assert not ok and 'read-only' in reason.lower().replace('_', '-')
    assert client.get(name) == 200.0
    assert client.get('params.actuator.stiffness_nm_per_rad') == 296.0
    ok, reason = client.set(name, 150.0)
    assert ok, reason
    assert client.get(name) == 150.0
    # no joint state at all: no command (the device's last law runs out by itself and the
    # device goes passive); the state says why
    client.spin(0.5)
    assert not client.commands, 'a command without a fresh joint state would answer nothing'
    assert client.states and client.states[-1].fault_code == ControllerState.FAULT_STALE_STATE
    # fresh joint state and contact but no reference: still zero torque, reference fault
    client.commands.clear()
    client.states.clear()
    for _ in range(40):
        now = client.node.get_clock().now().to_msg()
        js = JointState(name=['knee', 'actuator'], position=[0.1, 0.2], velocity=[0.0, 0.0],
                        effort=[0.0, 0.0])
        js.header.stamp = now
        gc = GroundContact(contact=False)
        gc.header.stamp = now
        client.pub_gc.publish(gc)
        client.pub_js.publish(js)
        client.spin(0.01)
    client.spin(0.2)
    # commands without a law: the device goes passive (csea_ros.model.device_law)
    assert client.commands and all(c.motor_torque == 0.0 and c.mode == ActuatorCommand.MODE_FAULT
                                   and len(c.setpoint_angle) == 0 for c in client.commands)
    codes = {s.fault_code for s in client.states}
    assert ControllerState.FAULT_STALE_REFERENCE in codes
    assert proc.poll() is None


def test_unknown_recorder_topic_and_bad_scenario(tmp_path: Path) -> None:
    env = node_env(domain_id())
    cmd = [sys.executable, '-m', 'csea_ros.cli.run', '--scenario', 'thesis_sim', '--set',
           'cycles=1', '--record', 'no_such_topic', '--out', str(tmp_path / 'run'),
           '--timeout', '40']
    r = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=80)
    assert r.returncode == 2, r.stdout + r.stderr
    assert 'recorder exited with status 2' in r.stderr
    assert 'no_such_topic' in r.stderr
    # every child is gone (their command lines carry the run's params file)
    ps = subprocess.run(['ps', '-eo', 'args'], capture_output=True, text=True).stdout
    assert str(tmp_path / 'run') not in ps
    r = subprocess.run([sys.executable, '-m', 'csea_ros.cli.run', '--scenario', 'thesis_sim',
                        '--set', 'params.actuator.stiffness_nm_per_rad=-1', '--out',
                        str(tmp_path / 'bad')], env=env, capture_output=True, text=True,
                       timeout=30)
    assert r.returncode == 2 and 'stiffness_nm_per_rad' in r.stderr
    assert not (tmp_path / 'bad').exists()


def test_sim_plant_gives_up_once_when_the_graph_never_comes() -> None:
    """Nothing else runs: after ``start_timeout_s`` the plant exits 1 with one clear error
    (not one per watch tick) and never publishes a sample."""
    r = _run_node('csea_ros.nodes.sim_plant_node', '--params-file',
                  str(REPO / 'config' / 'nodes' / 'sim_plant.yaml'),
                  '-p', 'start_timeout_s:=1.0', timeout=40)
    assert r.returncode == 1, r.stdout + r.stderr
    out = r.stdout + r.stderr
    assert out.count('graph not ready after start_timeout_s') == 1, out
    assert 'graph ready: starting' not in out


@pytest.fixture()
def supervised_controller() -> Iterator[tuple[_Client, subprocess.Popen]]:
    """The real-time controller without a reference for the whole test: the stale-input latch
    (2 s by default) pushed out of the way."""
    dom = domain_id()
    proc = start_node(CTRL, dom, '--params-file', CTRL_PARAMS, '-p', 'lockstep:=false',
                      '-p', 'params.safety.stale_input_limit_s:=60.0')
    client = _Client(dom)
    try:
        yield client, proc
    finally:
        client.close()
        rc, _out, err = stop(proc)
        assert rc == 0, err


@pytest.mark.fault
def test_estop_latches_and_the_reset_service_refuses_while_it_persists(
        supervised_controller) -> None:
    """Over DDS: estop -> latched (passive commands, ``faults_latched``, /diagnostics ERROR);
    ~/reset_fault refused while estop is true, accepted after; a non-finite joint state latches
    BAD_INPUT at once."""
    from csea_msgs.srv import ResetFault
    from diagnostic_msgs.msg import DiagnosticArray
    from std_msgs.msg import Bool
    client, proc = supervised_controller
    node = client.node
    pub_estop = node.create_publisher(Bool, 'estop', 10)
    reset = node.create_client(ResetFault, '/impedance_controller/reset_fault')
    diags: list[DiagnosticArray] = []
    node.create_subscription(DiagnosticArray, '/diagnostics', diags.append, 50)

    def feed(n: int, knee: float = 0.1) -> None:
        for _ in range(n):
            client.publish_sample(node.get_clock().now().nanoseconds, knee)
            client.spin(0.01)

    def call_reset() -> tuple[bool, str]:
        res = client.call(reset, ResetFault.Request(reason='test'))
        return res.success, res.message

    client.spin(1.0)  # discovery
    assert call_reset() == (True, 'no fault latched')
    pub_estop.publish(Bool(data=True))
    client.spin(0.3)
    client.states.clear()
    feed(20)
    client.spin(0.3)
    assert client.states and all(ControllerState.FAULT_ESTOP in s.faults_latched
                                 and s.reaction == ControllerState.REACTION_PASSIVE
                                 for s in client.states)
    def estop_error() -> bool:
        return any(st.level == b'\x02' and 'estop' in st.message
                   for d in diags for st in d.status if 'safety supervisor' in st.name)
    end = time.monotonic() + 5.0  # at once on the latch, and every second (discovery under load)
    while not estop_error() and time.monotonic() < end:
        client.spin(0.1)
    assert estop_error()
    ok, message = call_reset()
    assert not ok and 'estop' in message
    pub_estop.publish(Bool(data=False))
    client.spin(0.3)
    ok, message = call_reset()
    assert ok and 'estop' in message
    client.states.clear()
    feed(5)
    client.spin(0.3)
    assert client.states and not client.states[-1].faults_latched
    feed(1, knee=float('nan'))
    client.spin(0.3)
    assert any(s.fault_code == ControllerState.FAULT_BAD_INPUT
               and ControllerState.FAULT_BAD_INPUT in s.faults_latched for s in client.states)
    feed(5)  # finite again: still latched until a reset
    client.spin(0.3)
    assert ControllerState.FAULT_BAD_INPUT in client.states[-1].faults_latched
    assert call_reset()[0]
    assert proc.poll() is None


@pytest.mark.fault
def test_a_flood_of_joint_states_is_absorbed_and_the_newest_answered(
        supervised_controller) -> None:
    """3000 joint states as fast as a publisher can send them (best effort, keep-last-1 at the
    controller): it answers at most one command per sample, stays alive, latches nothing, and
    answers the newest sample once the flood is over."""
    client, proc = supervised_controller
    client.spin(1.0)  # discovery
    client.commands.clear()
    sent = 3000
    last = 0
    for _ in range(sent):
        t = max(last + 1, time.time_ns())  # stamped as sent (fresh), newer every time
        last = t
        client.publish_sample(t)
    client.spin(0.5)
    flood_answers = len(client.commands)
    assert proc.poll() is None
    assert flood_answers <= sent
    # after the flood: a fresh sample is answered (a few tries: a sample the controller takes
    # up more than max_state_age_s late is rightly left unanswered)
    answered = False
    for _ in range(20):
        t = time.time_ns()
        client.publish_sample(t)
        client.spin(0.1)
        if any(c.header.stamp.sec * 1_000_000_000 + c.header.stamp.nanosec == t
               for c in client.commands):
            answered = True
            break
    assert answered, 'no fresh sample answered after the flood'
    assert all(not s.faults_latched for s in client.states[-5:])
