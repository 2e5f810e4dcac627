"""Tests of the csea_msgs interface package as installed in the running venv.

They need `scripts/build_interfaces.sh <venv>` (run by `make venv`) to have built and installed
csea_msgs into sys.prefix; without it they fail, they do not skip.
"""

import json
import os
import re
import subprocess
import sys
import textwrap
import time
import uuid
from pathlib import Path

import pytest

from csea_ros.safety.faults import Fault, Reaction

REPO = Path(__file__).resolve().parents[2]
SRC = REPO / 'msg_defs' / 'csea_msgs'
PREFIX = Path(sys.prefix)

MSG_NAMES = [
    'GaitPhase',
    'KneeReference',
    'KneeReferenceTrajectory',
    'ActuatorCommand',
    'ControllerState',
    'GroundContact',
    'HighLevelState',
]

# Field name -> type as reported by get_fields_and_field_types(); order matters (wire layout).
EXPECTED_FIELDS = {
    'GaitPhase': {
        'header': 'std_msgs/Header',
        'phase': 'uint8',
        'progress': 'double',
        'cycle_period_s': 'double',
        'cycle_count': 'uint32',
        'detector': 'string',
    },
    'KneeReference': {
        'header': 'std_msgs/Header',
        'knee_angle': 'double',
        'knee_velocity': 'double',
        'knee_acceleration': 'double',
        'knee_torque': 'double',
        'knee_torque_rate': 'double',
        'knee_torque_accel': 'double',
        'actuator_angle': 'double',
        'actuator_velocity': 'double',
        'actuator_acceleration': 'double',
        'progress': 'double',
        'cycle_period_s': 'double',
        'ground_contact_expected': 'boolean',
    },
    'KneeReferenceTrajectory': {
        'header': 'std_msgs/Header',
        'sample_period_s': 'double',
        'cycle_period_s': 'double',
        **{f: 'sequence<double>' for f in (
            'knee_angle', 'knee_velocity', 'knee_acceleration', 'knee_torque',
            'knee_torque_rate', 'knee_torque_accel', 'actuator_angle', 'actuator_velocity',
            'actuator_acceleration', 'progress')},
        'ground_contact_expected': 'sequence<boolean>',
    },
    'ActuatorCommand': {
        'header': 'std_msgs/Header',
        'motor_torque': 'double',
        'brake_engage': 'boolean',
        'mode': 'uint8',
        'fsm_state': 'uint8',
        'first_knot_offset_s': 'double',
        'knot_spacing_s': 'double',
        'setpoint_angle': 'sequence<double>',
        'setpoint_velocity': 'sequence<double>',
        'feedforward_torque': 'sequence<double>',
        'knot_fsm_state': 'sequence<uint8>',
        'stiffness': 'double[4]',
        'damping': 'double[4]',
        'spring_gain': 'double[4]',
        'spring_stiffness': 'double',
        'torque_limit': 'double',
        'friction': 'sequence<double>',
    },
    'ControllerState': {
        'header': 'std_msgs/Header',
        'fsm_state': 'uint8',
        'brake_engaged': 'boolean',
        'knee_error': 'double',
        'actuator_error': 'double',
        'actuator_velocity_error': 'double',
        'control_input': 'double',
        'torque_command': 'double',
        'torque_impedance': 'double',
        'torque_friction_compensation': 'double',
        'torque_inertia_shaping': 'double',
        'spring_torque_estimate': 'double',
        'mechanical_power': 'double',
        'electrical_power': 'double',
        'storage_function': 'double',
        'fault_code': 'uint16',
        'fault_reason': 'string',
        'faults_latched': 'sequence<uint16>',
        'reaction': 'uint8',
        'tank_energy': 'double',
        'motor_current': 'double',
        'motor_thermal_load': 'double',
    },
    'GroundContact': {
        'header': 'std_msgs/Header',
        'vertical_force': 'double',
        'vertical_force_per_kg': 'double',
        'contact': 'boolean',
    },
    'HighLevelState': {
        'header': 'std_msgs/Header',
        'mode': 'uint8',
        'walk_state': 'uint8',
        'in_transition': 'boolean',
        'phase_cycles': 'double',
        'cycle_period_s': 'double',
        'target_cycle_period_s': 'double',
        'estimated_cycle_period_s': 'double',
        'phase_error_cycles': 'double',
        'heel_strikes': 'uint32',
        'steps_done': 'uint32',
        'steps_goal': 'uint32',
        'follows_person': 'boolean',
        'subject_mass_kg': 'double',
        'impedance_set': 'string',
        'hold_angle_rad': 'double',
        'sine_amplitude_rad': 'double',
        'sine_frequency_hz': 'double',
        'last_refusal': 'string',
    },
}

EXPECTED_CONSTANTS = {
    'GaitPhase': {'UNKNOWN': 0, 'STANCE': 1, 'SWING_FLEXION': 2, 'SWING_EXTENSION': 3},
    'ActuatorCommand': {
        'MODE_OFF': 0,
        'MODE_IMPEDANCE': 1,
        'MODE_BRAKE': 2,
        'MODE_ZERO_TORQUE': 3,
        'MODE_FAULT': 4,
    },
    # the supervisor's codes and reactions, one definition (csea_ros.safety.faults)
    'ControllerState': {**{f'FAULT_{f.name}': int(f) for f in Fault},
                        **{f'REACTION_{r.name}': int(r) for r in Reaction}},
    'HighLevelState': {
        'MODE_IDLE': 0,
        'MODE_GAIT': 1,
        'MODE_HOLD': 2,
        'MODE_TRANSPARENT': 3,
        'MODE_SINE': 4,
        'WALK_STANDING': 0,
        'WALK_STARTING': 1,
        'WALK_WALKING': 2,
        'WALK_STOPPING': 3,
    },
    'KneeReference': {},
    'KneeReferenceTrajectory': {},
    'GroundContact': {},
}


def _msg_class(name):
    import csea_msgs.msg

    return getattr(csea_msgs.msg, name)


def _constants(cls):
    """Constants declared in the .msg (rosidl puts them in the metaclass' __constants)."""
    meta = type(cls)
    return dict(getattr(meta, f'_{meta.__name__}__constants'))


def _filled(cls, seed=1):
    """An instance with every field set to a non-default, type-appropriate value."""
    from builtin_interfaces.msg import Time
    from std_msgs.msg import Header

    msg = cls()
    for i, (field, ftype) in enumerate(cls.get_fields_and_field_types().items()):
        k = seed + i
        if ftype == 'std_msgs/Header':
            value = Header(stamp=Time(sec=1_700_000_000 + k, nanosec=123_456_789), frame_id=f'f{k}')
        elif ftype == 'double':
            value = -0.5 + 0.125 * k
        elif ftype in ('uint8', 'uint16', 'uint32'):
            value = k
        elif ftype == 'boolean':
            value = True
        elif ftype == 'string':
            value = f'text {k} \u00b5'
        elif ftype == 'sequence<double>':
            value = [0.25 * k, -0.5 * k, 1e-3 * k]
        elif ftype == 'double[4]':
            value = [0.5 * k, 1.0, 2.0, 3.0 + k]
        elif ftype in ('sequence<uint8>', 'sequence<uint16>'):
            value = [1, 2, 3, k % 256]
        elif ftype == 'sequence<boolean>':
            value = [True, False, True]
        else:
            raise AssertionError(f'{cls.__name__}.{field}: unexpected type {ftype} in test')
        setattr(msg, field, value)
    return msg


@pytest.mark.parametrize('name', MSG_NAMES)
def test_message_imports_with_expected_fields(name):
    cls = _msg_class(name)
    assert list(cls.get_fields_and_field_types().items()) == list(EXPECTED_FIELDS[name].items())


@pytest.mark.parametrize('name', MSG_NAMES)
def test_constants(name):
    cls = _msg_class(name)
    assert _constants(cls) == EXPECTED_CONSTANTS[name]
    for const, value in EXPECTED_CONSTANTS[name].items():
        assert getattr(cls, const) == value


def test_defaults_are_safe():
    cmd = _msg_class('ActuatorCommand')()
    assert cmd.mode == cmd.MODE_OFF
    assert cmd.motor_torque == 0.0
    assert cmd.brake_engage is False
    assert cmd.fsm_state == 0
    assert _msg_class('GaitPhase')().phase == _msg_class('GaitPhase').UNKNOWN
    state = _msg_class('ControllerState')()
    assert state.fault_code == state.FAULT_NONE
    assert state.fault_reason == ''
    assert _msg_class('HighLevelState')().mode == _msg_class('HighLevelState').MODE_IDLE


@pytest.mark.parametrize('name', MSG_NAMES)
def test_serialization_round_trip(name):
    from rclpy.serialization import deserialize_message, serialize_message

    cls = _msg_class(name)
    msg = _filled(cls)
    assert msg != cls()
    data = serialize_message(msg)
    assert isinstance(data, bytes) and len(data) > 0
    back = deserialize_message(data, cls)
    assert back == msg
    for field, ftype in cls.get_fields_and_field_types().items():
        if ftype.startswith('sequence<') or ftype.endswith(']'):
            assert list(getattr(back, field)) == list(getattr(msg, field)), field
        else:
            assert getattr(back, field) == getattr(msg, field), field


def test_reset_fault_service_round_trip():
    from csea_msgs.srv import ResetFault
    from rclpy.serialization import deserialize_message, serialize_message

    assert ResetFault.Request.get_fields_and_field_types() == {'reason': 'string'}
    assert ResetFault.Response.get_fields_and_field_types() == {
        'success': 'boolean',
        'message': 'string',
    }
    req = ResetFault.Request(reason='operator cleared e-stop')
    assert deserialize_message(serialize_message(req), ResetFault.Request) == req
    resp = ResetFault.Response(success=True, message='fault cleared')
    assert deserialize_message(serialize_message(resp), ResetFault.Response) == resp


def test_inject_fault_service_names_and_round_trip():
    """The fault-injection service of the bridge's simulated devices: the fault by name (one
    constant per fault the simulated devices can produce), the EMCY code as a number."""
    from csea_msgs.srv import InjectFault
    from rclpy.serialization import deserialize_message, serialize_message

    assert InjectFault.Request.get_fields_and_field_types() == {'fault': 'string',
                                                                'emcy_code': 'uint16'}
    assert InjectFault.Response.get_fields_and_field_types() == {'success': 'boolean',
                                                                 'message': 'string'}
    names = {k: getattr(InjectFault.Request, k) for k in dir(InjectFault.Request)
             if k.isupper() and isinstance(getattr(InjectFault.Request, k), str)}
    assert names == {'OVERCURRENT': 'overcurrent', 'EMCY': 'emcy',
                     'HEARTBEAT_LOSS': 'heartbeat_loss', 'IMU_GARBAGE': 'imu_garbage',
                     'IMU_UNPLUG': 'imu_unplug', 'IMU_HANG': 'imu_hang', 'BUS_OFF': 'bus_off',
                     'CLEAR': 'clear'}
    req = InjectFault.Request(fault=InjectFault.Request.EMCY, emcy_code=0x4210)
    assert deserialize_message(serialize_message(req), InjectFault.Request) == req
    assert InjectFault.Request().fault == '' and InjectFault.Request().emcy_code == 0


@pytest.mark.parametrize('name', MSG_NAMES)
def test_installed_msg_files_match_sources(name):
    """The recorder builds MCAP schemas from <prefix>/share/csea_msgs/msg/*.msg: they must be
    installed and be the current sources (a stale install fails here)."""
    installed = PREFIX / 'share' / 'csea_msgs' / 'msg' / f'{name}.msg'
    assert installed.is_file(), f'{installed} missing: run scripts/build_interfaces.sh {PREFIX}'
    assert installed.read_text() == (SRC / 'msg' / f'{name}.msg').read_text()


def test_high_level_services_and_walk_action_round_trip():
    """The high-level interface (reference node): services answer accepted + reason, the Walk
    action has goal, result and feedback, all importable and serialisable."""
    from csea_msgs.action import Walk
    from csea_msgs.srv import SetGaitParameters, SetMode, StopWalking
    from rclpy.serialization import deserialize_message, serialize_message

    for srv in (SetMode, SetGaitParameters, StopWalking):
        fields = srv.Response.get_fields_and_field_types()
        assert fields['accepted'] == 'boolean' and fields['reason'] == 'string'
        assert srv.Request.get_fields_and_field_types()['apply_at'] == 'builtin_interfaces/Time'
    assert SetMode.Request.MODE_TRANSPARENT == _msg_class('HighLevelState').MODE_TRANSPARENT
    goal = Walk.Goal(steps=4, cycle_period_s=1.3, follow_person=True)
    assert deserialize_message(serialize_message(goal), Walk.Goal) == goal
    assert set(Walk.Result.get_fields_and_field_types()) == {'completed', 'steps_done', 'reason'}
    assert 'estimated_cycle_period_s' in Walk.Feedback.get_fields_and_field_types()


def test_installed_srv_file_and_package_index(monkeypatch):
    for name in ('ResetFault', 'InjectFault', 'SetMode', 'SetGaitParameters', 'StopWalking'):
        installed = PREFIX / 'share' / 'csea_msgs' / 'srv' / f'{name}.srv'
        assert installed.read_text() == (SRC / 'srv' / f'{name}.srv').read_text()
    assert {p.stem for p in (SRC / 'srv').glob('*.srv')} == {
        'ResetFault', 'InjectFault', 'SetMode', 'SetGaitParameters', 'StopWalking'}
    installed = PREFIX / 'share' / 'csea_msgs' / 'action' / 'Walk.action'
    assert installed.read_text() == (SRC / 'action' / 'Walk.action').read_text()
    sources = {p.stem for p in (SRC / 'msg').glob('*.msg')}
    assert sources == set(MSG_NAMES), 'test MSG_NAMES out of date with msg_defs/csea_msgs/msg'

    if not os.environ.get('AMENT_PREFIX_PATH'):
        monkeypatch.setenv('AMENT_PREFIX_PATH', str(PREFIX))
    from ament_index_python.packages import get_package_share_directory

    share = Path(get_package_share_directory('csea_msgs'))
    assert (share / 'package.xml').is_file()
    assert (
        '<member_of_group>rosidl_interface_packages</member_of_group>'
        in (share / 'package.xml').read_text()
    )


@pytest.mark.parametrize('name', MSG_NAMES)
def test_installed_msg_parses_with_independent_parser(name):
    """rosbags (which reads our MCAP files) must parse the installed definition into the same
    field list that rosidl generated."""
    from rosbags.typesys import get_types_from_msg

    text = (PREFIX / 'share' / 'csea_msgs' / 'msg' / f'{name}.msg').read_text()
    types = get_types_from_msg(text, f'csea_msgs/msg/{name}')
    consts, fields = types[f'csea_msgs/msg/{name}']
    assert [f[0] for f in fields] == list(EXPECTED_FIELDS[name])
    assert {c[0]: c[2] for c in consts} == EXPECTED_CONSTANTS[name]


_FIELD_RE = re.compile(r'^\s*([A-Za-z0-9_/]+(?:\[[^\]]*\])?)\s+([a-z][a-z0-9_]*)\s*(=)?')


@pytest.mark.parametrize(
    'path',
    sorted((SRC / 'msg').glob('*.msg')) + sorted((SRC / 'srv').glob('*.srv')),
    ids=lambda p: p.name,
)
def test_every_field_and_constant_is_commented(path):
    """Field convention: every field and constant carries a trailing comment (its unit, or what
    the value means)."""
    bare = []
    for lineno, line in enumerate(path.read_text().splitlines(), 1):
        code = line.split('#', 1)[0]
        if not code.strip() or code.strip() == '---':
            continue
        if _FIELD_RE.match(code) and '#' not in line:
            bare.append(f'{path.name}:{lineno}: {line.strip()}')
    assert not bare, 'fields without a comment:\n' + '\n'.join(bare)


# --- two processes over DDS ---------------------------------------------------------------------

_SUBSCRIBER = textwrap.dedent(
    """
    import json, sys, time
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from csea_msgs.msg import ActuatorCommand

    topic, deadline = sys.argv[1], time.monotonic() + float(sys.argv[2])
    rclpy.init()
    node = rclpy.create_node('csea_msgs_test_sub')
    got = []
    node.create_subscription(ActuatorCommand, topic, got.append,
                             QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
    print('READY', flush=True)
    while not got and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.1)
    if not got:
        print('TIMEOUT', flush=True)
        sys.exit(2)
    m = got[0]
    print(json.dumps({'frame_id': m.header.frame_id, 'sec': m.header.stamp.sec,
                      'nanosec': m.header.stamp.nanosec, 'motor_torque': m.motor_torque,
                      'brake_engage': m.brake_engage, 'mode': m.mode,
                      'fsm_state': m.fsm_state}), flush=True)
    node.destroy_node()
    rclpy.shutdown()
    """
)

_PUBLISHER = textwrap.dedent(
    """
    import sys, time
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from csea_msgs.msg import ActuatorCommand

    topic, frame_id, deadline = sys.argv[1], sys.argv[2], time.monotonic() + float(sys.argv[3])
    rclpy.init()
    node = rclpy.create_node('csea_msgs_test_pub')
    pub = node.create_publisher(ActuatorCommand, topic,
                                QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
    msg = ActuatorCommand(motor_torque=-3.25, brake_engage=True,
                          mode=ActuatorCommand.MODE_BRAKE, fsm_state=2)
    msg.header.frame_id = frame_id
    msg.header.stamp.sec = 1234
    msg.header.stamp.nanosec = 567
    while time.monotonic() < deadline:
        pub.publish(msg)
        rclpy.spin_once(node, timeout_sec=0.05)
    node.destroy_node()
    rclpy.shutdown()
    """
)


def _dds_env():
    env = dict(os.environ)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    # Own domain per test run (60..99), so parallel runs and other suites don't cross-talk;
    # the topic name is unique too, so a stray publisher can't make this test pass.
    env['ROS_DOMAIN_ID'] = os.environ.get('CSEA_MSGS_TEST_DOMAIN_ID', str(60 + os.getpid() % 40))
    env.pop('ROS_LOCALHOST_ONLY', None)
    env.pop('ROS_STATIC_PEERS', None)
    return env


@pytest.mark.ros
def test_actuator_command_between_two_processes():
    env = _dds_env()
    nonce = uuid.uuid4().hex[:12]
    topic = f'/csea_msgs_test_{nonce}/actuator_command'
    timeout_s = 30.0
    sub = subprocess.Popen(
        [sys.executable, '-c', _SUBSCRIBER, topic, str(timeout_s)],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    pub = None
    try:
        pub = subprocess.Popen(
            [sys.executable, '-c', _PUBLISHER, topic, nonce, str(timeout_s + 5)],
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
        )
        t0 = time.monotonic()
        out, err = sub.communicate(timeout=timeout_s + 15)
        latency = time.monotonic() - t0
    finally:
        for proc in (sub, pub):
            if proc is not None and proc.poll() is None:
                proc.terminate()
                try:
                    proc.wait(timeout=5)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    proc.wait(timeout=5)
    assert sub.returncode == 0, f'subscriber failed ({sub.returncode}):\n{out}\n{err}'
    lines = out.strip().splitlines()
    assert lines[0] == 'READY'
    got = json.loads(lines[-1])
    assert got == {
        'frame_id': nonce,
        'sec': 1234,
        'nanosec': 567,
        'motor_torque': -3.25,
        'brake_engage': True,
        'mode': 2,
        'fsm_state': 2,
    }
    assert latency < timeout_s
