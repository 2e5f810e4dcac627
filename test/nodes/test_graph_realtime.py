"""Real-time mode of the graph (sim_plant on a wall-clock timer, every node its own process, DDS
on loopback): a short ``bench_sine`` run through ``csea-run --mode realtime`` is stable and
tracks the sine like the in-process loop, within a tolerance that accounts for real time.

Not a timing test (speed belongs in benchmarks/bench_graph.py): the run's own timing figures
only widen the tolerance, they are never asserted.

Tolerance on the max knee error (analysed period), added to the in-process loop's (same
scenario: 1 kHz, 50 Hz IMU model, 640000-count encoder, 0.11 deg):

(a) the controller samples the reference's trajectory segments (quintic between 10 ms
    samples: < 1e-6 rad); the reference's time 0 is the first joint state it receives (a few
    ms after the plant's): A w x 10 ms = 0.31 deg;
(b) the device evaluates the command's law on its own measurement every period, so the
    feedback path is one period; the feed-forward and setpoint come from the plan
    (interpolated between 10 ms knots: < 0.1 N m, test_device_law): A w T covers it;
(c) a stall of the plant's own loop of g_p seconds (the run's largest tick overrun): the plant
    is frozen while the reference moves A w g_p (after the stall the plant integrates at most
    50 ms at once, so it does not catch up: its state just continues);
(d) a controller or reference outage costs nothing while the law's horizon (0.5 s) lasts; a
    longer one, g_c beyond the horizon (the run's largest command latency or reference gap
    less the horizon), lets the pendulum drift under the passive fallback: A w g_c plus at
    most 1/2 (tau_peak / I_p) g_c^2.
The larger of (c) and (d) counts, each g capped at 0.3 s.  The stability limit (20 deg, the
evaluation's) is asserted as it is.
"""
from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from helpers_nodes import REPO, domain_id, node_env

from csea_ros.model.scenario import load_scenario
from csea_ros.model.simulation import simulate, summarise

pytestmark = [pytest.mark.ros, pytest.mark.slow]
SETS = [('cycles', 3)]


@pytest.mark.flaky(reruns=2)  # a VM freeze of the whole machine: see requirements
@pytest.mark.parametrize('compose', ['none', 'rt'])  # separate processes; plant + controller
def test_realtime_bench_sine_is_stable_and_tracks(tmp_path: Path, compose: str) -> None:
    sc = load_scenario('bench_sine', SETS, seed=0)
    out = tmp_path / 'rt'
    cmd = [sys.executable, '-m', 'csea_ros.cli.run', '--scenario', 'bench_sine', '--mode',
           'realtime', *[a for k, v in SETS for a in ('--set', f'{k}={v}')], '--seed', '0',
           '--out', str(out), '--no-plot', '--timeout', '90', '--compose', compose]
    r = subprocess.run(cmd, env=node_env(domain_id()), capture_output=True, text=True,
                       timeout=150, cwd=REPO)
    print(r.stdout[-2000:])
    summary = json.loads((out / 'summary.json').read_text())
    timing = summary['graph']['plant_timing']
    print(json.dumps(timing))
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    assert summary['graph']['mode'] == 'realtime' and summary['graph']['plant'] == 'sim_plant'
    assert summary['stable'] and summary['cycles'] >= 1
    # every recorded topic carried data; imu at the IMU's rate, not the control rate
    counts = summary['graph']['message_counts']
    assert all(counts.get(f'/{t}', 0) > 0 for t in ('joint_states', 'imu', 'ground_contact',
                                                    'reference', 'reference_trajectory',
                                                    'gait_phase',
                                                    'actuator_command', 'controller_state',
                                                    'sim/ground_truth'))
    # imu at the IMU's rate (50 Hz), not the plant's 1 kHz ticks (the plant's own count: the
    # niced recorder may fall behind and lose samples of a loaded machine's real-time run)
    assert counts['/imu'] < 0.1 * timing['ticks']

    a, w = sc.reference.amplitude_rad, 2 * math.pi * sc.reference.frequency_hz
    period = sc.params.controller.period_s
    latency = min(0.1, timing['latency_us']['p99'] * 1e-6)
    g_plant = min(0.3, timing['jitter_us']['max'] * 1e-6)
    from csea_ros.analysis.bag import read_run
    ref_stamps = np.sort(read_run(out / 'run.mcap', ['reference_trajectory']).series(
        'reference_trajectory', 'header.stamp')[1].astype(np.int64))
    horizon = sc.params.controller.command_horizon_s
    ref_gap = float(np.diff(ref_stamps).max()) * 1e-9
    g_ctrl = min(0.3, max(0.0, timing['latency_us']['max'] * 1e-6 - horizon, ref_gap - horizon))
    sim = summarise(simulate(sc))
    accel = sim['peak_motor_torque_nm'] / sc.params.load.inertia_kg_m2  # rad/s^2
    outage = max(a * w * g_plant, a * w * g_ctrl + 0.5 * accel * g_ctrl ** 2)  # rad
    tol = 0.31 + math.degrees(a * w * (period + latency)) + math.degrees(outage)
    sim_err = sim['knee_error_max_deg']['all']
    err = summary['knee_error_max_deg']['all']
    print(f'knee error max: real time {err:.3f} deg, in-process {sim_err:.3f} deg, tolerance '
          f'{tol:.2f} deg (latency p99 {latency * 1e3:.1f} ms, plant stall '
          f'{g_plant * 1e3:.0f} ms, outage past the horizon {g_ctrl * 1e3:.0f} ms, largest '
          f'reference gap {ref_gap * 1e3:.0f} ms)')
    assert np.isfinite(err)
    assert err <= sim_err + tol, (err, sim_err, tol)
