"""The hardware_bridge loop at 1 kHz on python-can's virtual bus with its simulated devices.

Everything in ONE process (the virtual bus links buses of one process only): the bridge node
(EposDriver + BrakeDriver + RazorImu, SimEpos with the plant model as shaft, SimRazor on a pty),
a command publisher node (1 kHz, each command a distinct current setpoint) and a raw sniffer
bus on the same virtual channel that timestamps every frame.

Figures:

* frames per second on the bus (all frames: RPDO1, SYNC, TPDO1/2, heartbeats, EMCY, SDO);
* bus load as a fraction of 1 Mbit/s, counting each standard 11-bit data frame of n bytes as its
  worst-case length with bit stuffing and the 3-bit interframe space,
  47 + 8 n + floor((34 + 8 n - 1) / 4) bits (Davis, Burns, Bril, Lukkien 2007, Eq 2; 0 bytes:
  55 bits, 6 bytes: 123 bits, 8 bytes: 144 bits);
* command-to-frame latency: from the bridge's receive callback of an ``actuator_command``
  (time.time()) to the first RPDO1 on the bus carrying its setpoint (the sniffer's frame
  timestamp, time.time() at send on the virtual bus); p50 / p99 / max;
* missed SYNC periods: SYNC intervals above 1.5 T, and the periods lost in them.

* closed loop (``closed_loop``): ``csea-run --scenario bench_sine_bridge`` through the whole
  graph at each of ``--closed-loop-rates`` (default 1000, 500, 250 Hz): achieved SYNC rate,
  missed periods, overruns, max knee error against the in-process loop, CPU per node, load.

    python benchmarks/bench_bridge.py [--seconds 10] [--json benchmarks/results/bridge.json]
        [--closed-loop-rates 1000 500 250] [--closed-loop-only]
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import threading
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import can  # noqa: E402
import rclpy  # noqa: E402
from csea_msgs.msg import ActuatorCommand  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402

from csea_ros.hardware.units import DriveScaling  # noqa: E402
from csea_ros.nodes.common import make_executor, reliable  # noqa: E402
from csea_ros.nodes.hardware_bridge_node import HardwareBridgeNode, frame_bits  # noqa: E402

BITRATE = 1_000_000
RPDO1, SYNC = 0x201, 0x080


def _pct(x: np.ndarray) -> dict:
    if x.size == 0:
        return {'n': 0}
    return {'p50': float(np.percentile(x, 50)), 'p99': float(np.percentile(x, 99)),
            'max': float(x.max()), 'n': int(x.size)}


def closed_loop(rates: list[float], cycles: float) -> list[dict]:
    """``csea-run --scenario bench_sine_bridge`` (the whole graph, bridge with simulated
    devices, real time) at each control rate: achieved SYNC rate, missed periods, period
    overruns, tracking (max knee error of the analysed period) against the in-process loop."""
    import tempfile

    from csea_ros.cli.run import analyse, run_graph
    from csea_ros.model.scenario import load_scenario
    from csea_ros.model.simulation import simulate, summarise
    out = []
    for rate in rates:
        sc = load_scenario('bench_sine_bridge', [('cycles', cycles),
                                                 ('params.controller.rate_hz', rate)])
        load0 = os.getloadavg()[0]
        with tempfile.TemporaryDirectory(prefix='bench_bridge_') as tmp:
            # the devices in the bridge's process, as these figures always were (bench_compose
            # measures them in a process of their own)
            res = run_graph(sc, Path(tmp) / 'run', 'realtime', sim_devices='bridge')
            summary, _log, run = analyse(res['mcap'], sc)
        t = res.get('plant_timing') or {}
        row = {
            'control_rate_hz': rate, 'duration_s': sc.run_duration_s,
            'sync_rate_hz': t.get('rate_hz'), 'missed_periods': t.get('missed_periods'),
            'missed_periods_total': t.get('missed_total'),
            'loop_missed_periods': t.get('loop_missed_periods'),
            'period_overrun_us': t.get('jitter_us'), 'faults_latched': t.get('faults'),
            'commands_per_joint_state': run.message_count('actuator_command')
            / max(1, run.message_count('joint_states')),
            'stable': summary['stable'], 'cycles_analysed': summary['cycles'],
            'knee_error_max_deg': summary['knee_error_max_deg']['all'],
            'knee_error_max_deg_in_process': summarise(simulate(sc))['knee_error_max_deg']['all'],
            'cpu_percent': {n: round(v['cpu_percent'], 1) for n, v in res['cpu'].items()
                            if v['cpu_percent'] is not None},
            'load_average_1min': [load0, os.getloadavg()[0]],
        }
        print(json.dumps(row))
        out.append(row)
    return out


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument('--seconds', type=float, default=10.0)
    ap.add_argument('--json', type=Path,
                    default=Path(__file__).resolve().parent / 'results' / 'bridge.json')
    ap.add_argument('--closed-loop-rates', type=float, nargs='*', default=[1000.0, 500.0, 250.0],
                    help='control rates of the closed-loop runs (csea-run bench_sine_bridge)')
    ap.add_argument('--closed-loop-cycles', type=float, default=3.0)
    ap.add_argument('--closed-loop-only', action='store_true',
                    help='only the closed-loop runs; the other figures stay as in --json')
    args = ap.parse_args()
    if args.closed_loop_only:
        os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
        result = json.loads(args.json.read_text()) if args.json.is_file() else {}
        result['closed_loop'] = closed_loop(args.closed_loop_rates, args.closed_loop_cycles)
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result, indent=2) + '\n')
        return 0
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    domain = int(os.environ.get('ROS_DOMAIN_ID', '78'))
    channel = f'bench-bridge-{os.getpid()}'
    sys.setswitchinterval(0.0005)  # shorter GIL hand-over: the loop waits on CAN threads
    rclpy.init(domain_id=domain)
    overrides = [Parameter(k, value=v) for k, v in {
        'simulated_devices': True, 'can.interface': 'virtual', 'can.channel': channel,
        'sim.scenario': 'bench_hold', 'watchdog.command_timeout_s': 0.3,
        'watchdog.imu_stale_s': 0.3, 'watchdog.heartbeat_timeout_s': 0.5,
        'can.feedback_timeout_s': 0.1, 'can.max_missed_feedback': 20}.items()]
    sniffer = can.Bus(interface='virtual', channel=channel)
    frames: list[tuple[float, int, bytes]] = []
    run = True

    def sniff() -> None:
        while run:
            msg = sniffer.recv(timeout=0.05)
            if msg is not None:
                frames.append((msg.timestamp, msg.arbitration_id, bytes(msg.data)))

    threading.Thread(target=sniff, daemon=True).start()
    bridge = HardwareBridgeNode(parameter_overrides=overrides)
    from collections import deque
    bridge.command_log = deque()
    pub_node = rclpy.create_node('bench_commander')
    pub = pub_node.create_publisher(ActuatorCommand, 'actuator_command', reliable(100))
    executor = make_executor()
    executor.add_node(bridge)
    executor.add_node(pub_node)
    spin = threading.Thread(target=lambda: [executor.spin_once(timeout_sec=0.01)
                                            for _ in iter(lambda: run, False)], daemon=True)
    spin.start()
    scaling = DriveScaling()
    time.sleep(1.0)  # discovery
    frames.clear()
    t_start = time.time()
    t_mono = time.monotonic()
    next_t = t_mono
    k = 0
    while time.monotonic() - t_mono < args.seconds:
        msg = ActuatorCommand()
        msg.motor_torque = scaling.current_ma_to_output_torque_nm((k % 400) - 200)
        msg.mode = ActuatorCommand.MODE_IMPEDANCE
        pub.publish(msg)
        k += 1
        next_t += 0.001
        delay = next_t - time.monotonic()
        if delay > 0:
            time.sleep(delay)
    t_end = time.time()
    time.sleep(0.2)
    faults = dict(bridge.faults)
    missed_loop = bridge._missed
    run = False
    spin.join(2)
    received = list(bridge.command_log)
    executor.remove_node(bridge)
    bridge.close()
    bridge.destroy_node()
    pub_node.destroy_node()
    executor.shutdown()
    rclpy.shutdown()
    sniffer.shutdown()

    window = [f for f in frames if t_start <= f[0] <= t_end]
    span = t_end - t_start
    bits = sum(frame_bits(len(d)) for _t, _i, d in window)
    sync_t = np.array([t for t, i, _d in window if i == SYNC])
    dt = np.diff(sync_t)
    period = 0.001
    rpdo = [(t, int.from_bytes(d[0:2], 'little', signed=True)) for t, i, d in window
            if i == RPDO1]
    rpdo_t = np.array([t for t, _s in rpdo])
    rpdo_sp = np.array([s for _t, s in rpdo])
    latency = []
    superseded = 0
    for t_rx, torque in received:
        if not t_start <= t_rx <= t_end - 0.05:
            continue
        sp = scaling.output_torque_nm_to_setpoint_ma(torque)
        j = int(np.searchsorted(rpdo_t, t_rx))
        # a setpoint repeats every 400 commands (>= 0.4 s): look 50 ms ahead only; a command
        # replaced by a newer one before the next period never reaches the bus (superseded)
        k_end = int(np.searchsorted(rpdo_t, t_rx + 0.05))
        hits = np.nonzero(rpdo_sp[j:k_end] == sp)[0]
        if hits.size:
            latency.append(rpdo_t[j + hits[0]] - t_rx)
        else:
            superseded += 1
    lat = np.array(latency) * 1e6
    by_id: dict[str, int] = {}
    for _t, i, _d in window:
        key = f'0x{i:03X}'
        by_id[key] = by_id.get(key, 0) + 1
    result = {
        'seconds': span,
        'control_rate_hz': 1000.0,
        'frames_per_s': len(window) / span,
        'frames_per_s_by_cob_id': {k2: v / span for k2, v in sorted(by_id.items())},
        'bits_per_s_worst_case_stuffing': bits / span,
        'bus_load_fraction_of_1mbit': bits / span / BITRATE,
        'bus_load_formula': '47 + 8n + floor((34 + 8n - 1)/4) bits per standard data frame '
                            '(Davis et al. 2007), n = data bytes',
        'sync_rate_hz': float((sync_t.size - 1) / (sync_t[-1] - sync_t[0])) if sync_t.size > 1
        else 0.0,
        'missed_sync_periods': int(np.sum(dt > 1.5 * period)),
        'missed_sync_total': int(np.sum(np.maximum(np.round(dt / period) - 1, 0))),
        'sync_interval_us': _pct(dt * 1e6),
        'bridge_loop_missed_periods': int(missed_loop),
        'commands_published': k,
        'commands_received': len(received),
        'command_to_rpdo_latency_us': _pct(lat),
        'commands_superseded_before_a_period': superseded,
        'faults_latched': faults,
        'machine': {'cores': os.cpu_count(), 'python': platform.python_version(),
                    'load_average_1min': os.getloadavg()[0]},
    }
    if args.closed_loop_rates:
        result['closed_loop'] = closed_loop(args.closed_loop_rates, args.closed_loop_cycles)
    print(json.dumps(result, indent=2))
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(result, indent=2) + '\n')
    return 0


if __name__ == '__main__':
    sys.exit(main())
