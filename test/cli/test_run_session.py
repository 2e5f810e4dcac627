"""A session through csea-run (the example high-level controller, the reference that follows the
simulated person): a shortened session_speed_changes with a speed-up, a stop and a restart.

The stops come at a third of a cycle after a heel strike: a stop asked for within about 1 %
of mid-cycle may land the reference one heel strike away from the person (README, "High-level
interface").  Seen once with a stop at 49.8 % of the cycle: the reference walked a cycle more
while the person stood (58 deg)."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip('rclpy')
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'nodes'))
from helpers_nodes import REPO, domain_id, node_env  # noqa: E402

pytestmark = [pytest.mark.ros, pytest.mark.slow]

# A speed-up of 12 % over two cycles: the brake locks at heel strike on an actuator that has
# arrived (the safety supervisor refuses a lock on one that moves faster than it allows; the
# larger changes of session_speed_changes trip it, README).
EVENTS = ('[{t_s: 0.5, action: walk, cycle_period_s: 1.3}, '
          '{t_s: 3.2, action: cadence, cycle_period_s: 1.15}, {t_s: 6.5, action: stop}, '
          '{t_s: 9.5, action: walk, cycle_period_s: 1.2}, {t_s: 12.9, action: stop}]')


def test_session_through_csea_run(tmp_path: Path) -> None:
    out = tmp_path / 'run'
    r = subprocess.run([sys.executable, '-m', 'csea_ros.cli.run', '--scenario',
                        'session_speed_changes', '--set', 'duration_s=16',
                        '--set', f'session.events={EVENTS}', '--out', str(out), '--quiet'],
                       env=node_env(domain_id()), cwd=REPO, capture_output=True, text=True,
                       timeout=600)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-3000:]
    s = json.loads((out / 'summary.json').read_text())
    ses = s['session']
    assert s['stable']
    # every walked cycle complete and analysed, the FSM consistent, standing between the walks
    assert ses['cycles_walked'] == ses['cycles_complete'] == s['cycles'] >= 6
    assert ses['fsm_consistent'], ses['fsm_violations']
    assert ses['standing_s'] > 2.0
    # no torque step at the transitions: far below one period's change at full swing speed
    assert ses['torque_step_max_after_events_nm'] < 1.0
    # at a steady cadence the knee tracks as thesis_sim does (0.68 deg at 1.3 s)
    assert ses['segments'][0]['knee_error_max_deg']['all'] < 1.5
    assert (out / 'session.png').is_file()
    hlc = (out / 'example_hlc.log').read_text()
    assert hlc.count('walk ended: completed True') == 2 and 'refused' not in hlc
