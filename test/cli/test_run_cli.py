"""csea-run's params file (graph_params): which node gets SCHED_FIFO in which mode."""
from pathlib import Path

import pytest

pytest.importorskip('rclpy')

from csea_ros.cli.run import graph_params  # noqa: E402
from csea_ros.model.scenario import load_scenario  # noqa: E402
from csea_ros.recording.topics import TOPIC_TYPES  # noqa: E402


def _priorities(mode: str, scenario: str = 'bench_sine') -> dict[str, int]:
    doc = graph_params(load_scenario(scenario, [('cycles', 1)]), mode, Path('/tmp/x.mcap'),
                       dict(TOPIC_TYPES), realtime_priority=42)
    return {name.lstrip('/'): int(section['ros__parameters'].get('realtime_priority', 0))
            for name, section in doc.items() if name != '/**'}


def test_real_time_puts_the_control_path_at_fifo() -> None:
    # plant -> joint_states -> controller <- reference: each one late means zero torque; the
    # reference (carried forward by its derivatives) one below, so the controller preempts it
    assert _priorities('realtime') == {'sim_plant': 42, 'impedance_controller': 42,
                                       'reference': 41, 'gait_phase': 0, 'recorder': 0}


def test_lockstep_puts_the_loop_and_the_recorder_at_fifo() -> None:
    assert _priorities('lockstep') == {'sim_plant': 42, 'impedance_controller': 42,
                                       'reference': 0, 'gait_phase': 0, 'recorder': 42}


def test_the_bridge_takes_the_plants_priority() -> None:
    p = _priorities('realtime', 'bench_sine_bridge')
    assert p['hardware_bridge'] == 42 and 'sim_plant' not in p and p['reference'] == 41


def test_priority_one_or_off_leaves_the_reference_at_normal_priority() -> None:
    for prio in (0, 1):
        doc = graph_params(load_scenario('bench_sine', [('cycles', 1)]), 'realtime',
                           Path('/tmp/x.mcap'), dict(TOPIC_TYPES), realtime_priority=prio)
        assert doc['/reference']['ros__parameters']['realtime_priority'] == 0
        assert doc['/impedance_controller']['ros__parameters']['realtime_priority'] == prio


def test_devices_in_their_own_process_share_a_loopback_bus_with_the_bridge() -> None:
    doc = graph_params(load_scenario('bench_sine_bridge', [('cycles', 1)]), 'realtime',
                       Path('/tmp/x.mcap'), dict(TOPIC_TYPES), realtime_priority=42,
                       sim_devices='process', imu_link=Path('/tmp/run/imu_pty'), can_port=47000)
    dev = doc['/sim_devices']['ros__parameters']
    bridge = doc['/hardware_bridge']['ros__parameters']
    for section in (dev, bridge):
        assert section['can'] == {**section['can'], 'interface': 'csea_udp',
                                  'channel': '239.255.67.83:47000'}
    assert dev['imu_link'] == bridge['serial']['port'] == '/tmp/run/imu_pty'
    # the bridge as on the rig: no simulated world inside, contact from the devices' world
    assert bridge['simulated_devices'] is False and bridge['publish_ground_contact'] is False
    assert dev['realtime_priority'] == bridge['realtime_priority'] == 42
    # the same device description on both sides of the bus
    assert dev['drive'] == bridge['drive'] and dev['control_rate_hz'] == bridge['control_rate_hz']
