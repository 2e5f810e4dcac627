"""Real-time mode of the graph (sim_plant on a wall-clock timer, every node its own process, DDS
on loopback): a short ``bench_sine`` run through ``csea-run --mode realtime`` is stable and
tracks the sine like the in-process loop, within a tolerance that accounts for real time.

Not a timing test (speed belongs in benchmarks/bench_graph.py): the run's own timing figures
only widen the tolerance, they are never asserted.

Tolerance on the max knee error (analysed period), added to the in-process loop's (same
scenario: 1 kHz, 50 Hz IMU model, 640000-count encoder, 0.11 deg):

(a) the reference is published at 200 Hz and carried forward by its derivatives
    (:func:`csea_ros.model.latency.advance_reference`, second order): for the sine the
    remainder is A w^3 dt^3 / 6 < 1e-6 rad at dt = 5 ms; the reference's time 0 is the first
    joint state it receives (a few ms after the plant's): A w x 10 ms = 0.31 deg;
(b) the command answering sample k acts from the tick after its arrival: one period plus the
    sensor-to-command latency; the reference moves A w (T + latency) meanwhile (latency = the
    run's p99, from the plant's plant_timing.json);
(c) a stall of the plant's own loop of g_p seconds (the run's largest tick overrun): the plant
    is frozen while the reference moves A w g_p (after the stall the plant integrates at most
    50 ms at once, so it does not catch up: its state just continues);
(d) a controller outage of g_c seconds: the run's maximum sensor-to-command latency (the plant
    holds the last command, after ``command_timeout_s`` (csea-run: 100 ms) zero torque with the
    brake released), or the largest gap between the recorded reference samples less
    ``max_reference_age_s``, whichever is longer (the controller commands zero torque on a
    reference older than that: a 100 ms reference gap beside a busy core made this test fail
    before the reference ran at SCHED_FIFO).  Besides the reference moving A w g_c the pendulum
    loses at most the peak motor torque of the in-process run over its inertia I_p:
    1/2 (tau_peak / I_p) g_c^2.
The larger of (c) and (d) counts, each g capped at 0.3 s.  With A = 10 deg, w = pi rad/s,
tau_peak = 7.3 N m, I_p = 0.494 kg m^2: (d) is 1.6 + 1.1 deg at 50 ms, 3.1 + 4.2 deg at
100 ms; this VM shows stalls of 80-100 ms even when idle.  The stability limit (20 deg, the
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


def test_realtime_bench_sine_is_stable_and_tracks(tmp_path: Path) -> None:
    sc = load_scenario('bench_sine', SETS, seed=0)
    out = tmp_path / 'rt'
    cmd = [sys.executable, '-m', 'csea_ros.cli.run', '--scenario', 'bench_sine', '--mode',
           'realtime', *[a for k, v in SETS for a in ('--set', f'{k}={v}')], '--seed', '0',
           '--out', str(out), '--no-plot', '--timeout', '90']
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
                                                    'reference', 'gait_phase',
                                                    'actuator_command', 'controller_state',
                                                    'sim/ground_truth'))
    assert counts['/imu'] < 0.1 * counts['/joint_states']

    a, w = sc.reference.amplitude_rad, 2 * math.pi * sc.reference.frequency_hz
    period = sc.params.controller.period_s
    latency = min(0.1, timing['latency_us']['p99'] * 1e-6)
    g_plant = min(0.3, timing['jitter_us']['max'] * 1e-6)
    from csea_ros.analysis.bag import read_run
    ref_stamps = np.sort(read_run(out / 'run.mcap', ['reference']).series(
        'reference', 'header.stamp')[1].astype(np.int64))
    ref_gap = float(np.diff(ref_stamps).max()) * 1e-9 - sc.params.controller.max_reference_age_s
    g_ctrl = min(0.3, max(timing['latency_us']['max'] * 1e-6, ref_gap))
    sim = summarise(simulate(sc))
    accel = sim['peak_motor_torque_nm'] / sc.params.load.inertia_kg_m2  # rad/s^2
    outage = max(a * w * g_plant, a * w * g_ctrl + 0.5 * accel * g_ctrl ** 2)  # rad
    tol = 0.31 + math.degrees(a * w * (period + latency)) + math.degrees(outage)
    sim_err = sim['knee_error_max_deg']['all']
    err = summary['knee_error_max_deg']['all']
    print(f'knee error max: real time {err:.3f} deg, in-process {sim_err:.3f} deg, tolerance '
          f'{tol:.2f} deg (latency p99 {latency * 1e3:.1f} ms, plant stall '
          f'{g_plant * 1e3:.0f} ms, controller outage {g_ctrl * 1e3:.0f} ms, reference gap '
          f'beyond its age limit {ref_gap * 1e3:.0f} ms)')
    assert np.isfinite(err)
    assert err <= sim_err + tol, (err, sim_err, tol)
