"""csea-sim command line: outputs, documented JSON keys, bad input."""
import json

import pytest

from csea_ros.cli import sim

REQUIRED = {'cycles', 'stable', 'knee_error_max_deg', 'actuator_error_max_deg',
            'energy_per_cycle_j', 'peak_motor_torque_nm', 'peak_electrical_power_w',
            'fsm_time_fraction', 'per_cycle'}


def test_writes_json_plot_and_csv(tmp_path, capsys):
    j, p, c = tmp_path / 's.json', tmp_path / 'p.png', tmp_path / 'r.csv'
    rc = sim.main(['--scenario', 'thesis_sim', '--set', 'cycles=4', '--json', str(j),
                   '--plot', str(p), '--csv', str(c)])
    assert rc == 0
    data = json.loads(j.read_text())
    assert REQUIRED <= set(data)
    assert data['cycles'] == 2 and data['stable'] is True
    for key in ('knee_error_max_deg', 'actuator_error_max_deg'):
        assert set(data[key]) == {'stance', 'swing', 'all'}
    assert set(data['energy_per_cycle_j']) >= {'electrical', 'electrical_with_recuperation',
                                               'brake'}
    assert set(data['fsm_time_fraction']) == {'1', '2', '3'}
    assert len(data['per_cycle']) == 2
    # brake energy per cycle = 6 W x time in state 1 (section 6.4)
    per = data['per_cycle'][0]
    assert per['energy_j']['brake'] == pytest.approx(
        6.0 * per['fsm_time_fraction']['1'] * 1.3, rel=1e-3)
    assert p.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    header = c.read_text().splitlines()[0].split(',')
    assert header[0] == 't_s' and 'fsm_state' in header
    assert len(c.read_text().splitlines()) == 4 * 1300 + 1
    out = capsys.readouterr().out
    assert 'stable: yes' in out and 'actuator error' in out


def test_sweep_runs_every_value(tmp_path, capsys):
    j = tmp_path / 's.json'
    rc = sim.main(['--scenario', 'bench_sine', '--set', 'cycles=3',
                   '--set', 'sweep.values=[0.5, 1.0]', '--json', str(j)])
    assert rc == 0
    # progress on stderr (not a terminal here: a plain line per value as it finishes)
    err = capsys.readouterr().err.splitlines()
    assert [e.split(' done (')[0] for e in err] == [
        'csea-sim: sweep reference.frequency_hz 1/2', 'csea-sim: sweep reference.frequency_hz 2/2']
    assert err[0].split(' done (')[1].startswith('0.5: actuator error ')
    assert 'stable), wall ' in err[1]
    data = json.loads(j.read_text())
    assert [r['value'] for r in data['sweep']['runs']] == [0.5, 1.0]
    assert data['cycles'] == 2  # 3 periods each, first and last excluded
    assert REQUIRED <= set(data)
    # a faster sine needs more torque: Table 7.3's trend of error with frequency
    runs = data['sweep']['runs']
    assert runs[1]['peak_motor_torque_nm'] > runs[0]['peak_motor_torque_nm']


def test_quiet_sweep_prints_no_progress(capsys):
    assert sim.main(['--scenario', 'bench_sine', '--set', 'cycles=3', '--set',
                     'sweep.values=[1.0]', '--quiet']) == 0
    assert capsys.readouterr().err == ''


@pytest.mark.parametrize('args, message', [
    (['--scenario', 'no_such_scenario'], 'scenario not found'),
    (['--set', 'params.actuator.inertia_kg_m2=-1'], 'actuator.inertia_kg_m2'),
    (['--set', 'reference.cycle_period_s=abc'], 'reference.cycle_period_s'),
    (['--set', 'params.actuator.bogus=1'], 'actuator.bogus'),
    (['--set', 'noequals'], 'key=value'),
])
def test_bad_input_exits_2_with_the_key(args, message, capsys, tmp_path):
    j = tmp_path / 'x.json'
    assert sim.main(args + ['--json', str(j)]) == 2
    assert message in capsys.readouterr().err
    assert not j.exists()
