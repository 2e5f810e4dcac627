"""A stall of one process must not throw the knee: real-time ``thesis_sim`` runs through
``csea-run`` in which a real node process is stopped (SIGSTOP of its process group, then
SIGCONT, ``csea-run --pause``) at several gait phases.  The figures are taken on the plant's own
time base (every ``sim/ground_truth`` sample against the recorded reference trajectory,
:func:`csea_ros.analysis.realtime.plant_time_figures`), so an excursion during the stall shows.

Tolerances, from the design (csea_ros.model.device_law) and the physics:

* inside the law's horizon (0.5 s) the device keeps tracking the planned law: the plan differs
  from the reference by < 1e-6 rad and < 0.1 N m of feed-forward (test_device_law), so the knee
  error is the unpaused run's: 0.73 deg in process, bounded here by the issue's 1.5 deg plus
  what a stall of the plant's own loop costs (g_p, the run's largest tick overrun, capped at the
  50 ms the plant integrates at once: the reference moves max |theta_ext,d'| g_p =
  5.7 rad/s x g_p meanwhile).  Before the law went to the device the same protocol gave
  30 deg for a 100 ms controller stall and 25 deg for a 50 ms reference stall.
* past the horizon (a 1 s stall) the device goes passive: the knee stays inside its end stops,
  no brake engages more than 2 deg from its setpoint (the guard's 0.035 rad), and the actuator
  is within 1.5 deg of its setpoint again within one gait cycle (1.3 s) of the stall's end.
  The device's rate limit during the recovery is asserted exactly in process
  (test_device_law); here a stall of the plant's own loop also moves the torque in one tick,
  so the largest step is only reported.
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

pytestmark = [pytest.mark.ros, pytest.mark.slow, pytest.mark.fault]


def _run(tmp_path: Path, cycles: int, *pauses: str, exit_code: int | None = None) -> dict:
    out = tmp_path / 'run'
    cmd = [sys.executable, '-m', 'csea_ros.cli.run', '--scenario', 'thesis_sim', '--mode',
           'realtime', '--set', f'cycles={cycles}', '--out', str(out), '--no-plot',
           '--timeout', '120', *[a for p in pauses for a in ('--pause', p)]]
    r = subprocess.run(cmd, env=node_env(domain_id()), capture_output=True, text=True,
                       timeout=200, cwd=REPO)
    print(r.stdout[-2500:], r.stderr[-2500:])
    if exit_code is not None:
        assert r.returncode == exit_code, r.returncode
    summary = json.loads((out / 'summary.json').read_text())
    assert len(summary['graph']['pauses']) == sum(int(p.split(':')[2]) for p in pauses)
    return summary


def _plant_stall_deg(summary: dict) -> float:
    """What the plant's own largest tick overrun costs: the reference's top knee speed times it
    (capped at the 50 ms the plant integrates at once)."""
    g_p = min(0.05, summary['graph']['plant_timing']['jitter_us']['max'] * 1e-6)
    return math.degrees(KNEE_SPEED_MAX_RAD_S * g_p)


KNEE_SPEED_MAX_RAD_S = 5.73  # max |theta_ext,d'| of the thesis gait at 1.3 s (the reference)


def test_the_reference_knee_speed_is_the_one_the_tolerance_uses() -> None:
    ref = load_scenario('thesis_sim').build_reference(None)
    speed = float(np.max(np.abs(ref.evaluate(np.arange(0, 1.3, 1e-3)).knee[1])))
    assert speed == pytest.approx(KNEE_SPEED_MAX_RAD_S, abs=0.01)


@pytest.mark.flaky(reruns=2)  # a VM freeze of the whole machine: see requirements
@pytest.mark.parametrize('node, pause_s', [('impedance_controller', 0.3),
                                           ('reference', 0.3)])
def test_a_stall_inside_the_horizon_costs_no_tracking(tmp_path: Path, node: str,
                                                      pause_s: float) -> None:
    """Three stalls 1.37 s apart (stance, swing, heel strike of different cycles)."""
    s = _run(tmp_path, 5, f'{node}:{pause_s}:3:1.37:1.0')
    rt = s['plant_time']
    print(json.dumps({k: v for k, v in rt.items() if k != 'pauses'}))
    assert s['stable']
    assert all(p['pause_s'] >= pause_s for p in s['graph']['pauses'])
    assert rt['knee_error_max_deg'] <= 1.5 + _plant_stall_deg(s), rt
    assert rt['brake_engage_actuator_error_max_deg'] < 2.0


@pytest.mark.flaky(reruns=2)  # a VM freeze of the whole machine: see requirements
def test_a_stall_past_the_horizon_falls_back_passively_and_recovers(tmp_path: Path) -> None:
    """Two 1 s controller stalls (twice the law's horizon): the device falls back passively and
    the knee stays inside its stops.  Then either the law is blended back (within 1.3 s, the
    brake locking within 2 deg), or -- seen under load, when the fallback left the actuator far
    off and the recovery drives it back faster than the motor's speed limit -- the supervisor
    latches that velocity (or the range) and the device stays passive: the run says so."""
    sc = load_scenario('thesis_sim')
    s = _run(tmp_path, 6, 'impedance_controller:1.0:2:2.7:1.0')
    rt = s['plant_time']
    print(json.dumps(rt), s.get('faults'))
    lo, hi = (math.degrees(sc.params.load.knee_min_rad), math.degrees(sc.params.load.knee_max_rad))
    # pressing on a stop: its compliance, the stance's 25 N m / 5000 N m/rad = 0.29 deg
    give = math.degrees(25.0 / sc.params.load.stop_stiffness_nm_per_rad)
    assert lo - give < rt['knee_angle_range_deg'][0] and rt['knee_angle_range_deg'][1] < hi
    # a refused lock is only recorded (that stance held by impedance)
    faults = {f['name'] for f in s.get('faults', [])} - {'brake_refused'}
    if faults:
        assert faults <= {'actuator_velocity', 'knee_velocity', 'range_of_motion'}, faults
        assert s['stable'] is False
        return
    assert rt['brake_engage_actuator_error_max_deg'] < 2.0
    for p in rt['pauses']:
        assert p['recovery_s'] is not None and p['recovery_s'] <= 1.3, p


@pytest.mark.flaky(reruns=2)  # a VM freeze of the whole machine: see requirements
def test_a_reference_stall_past_the_stale_limit_latches_and_the_run_says_so(
        tmp_path: Path) -> None:
    """A stall that outlasts the trajectory (1 s) degrades passively; a gap past the
    supervisor's stale limit (2 s) latches STALE_REFERENCE: the rest of the run stays passive,
    the summary says stable: false and names the fault, csea-run exits 1, and the recording
    before it is complete."""
    s = _run(tmp_path, 6, 'reference:3.5:1:4.0:1.0', exit_code=1)
    assert s['stable'] is False
    names = [f['name'] for f in s['faults']]
    assert 'stale_reference' in names, s['faults']
    first = next(f for f in s['faults'] if f['name'] == 'stale_reference')
    # not before the segments ran out (1 s) plus the limit (2 s) after the pause's start (1 s
    # after the loop's; the first joint state may come before it), within the run
    assert 1.0 + 1.0 + 2.0 - 0.5 <= first['t_s'] <= s['duration_s'], first
    assert s['graph']['complete']
