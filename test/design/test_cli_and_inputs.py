"""csea-design end to end and its rejection of bad input (exit status 2)."""
import json
import math

import pytest

from csea_ros.cli.design import main
from csea_ros.design.catalogue import load_catalogue
from csea_ros.design.dynamics import PendulumLeg, antiresonance_stiffness, natural_dynamics
from csea_ros.design.gait_input import GaitInputError, gait_from_mcap
from csea_ros.model.params import MotorParams, ParameterError
from csea_ros.paths import gait_csv_path


def test_dynamics_reproduces_the_thesis_section_4_3():
    leg = PendulumLeg()
    for g, f2 in ((26, 25.0), (31, 21.1), (36, 18.3)):
        d = natural_dynamics(leg, 296.0, g, 1.81e-5)
        assert d.resonances_hz[1] == pytest.approx(f2, abs=0.05)  # printed to 3 digits
        assert d.antiresonance_hz == pytest.approx(3.82, abs=0.005)
    assert natural_dynamics(leg, 296.0, 31, 1.81e-5).resonances_hz[0] == pytest.approx(
        0.744, abs=0.0005)
    assert antiresonance_stiffness(leg, 1.3) == pytest.approx(0.41, abs=0.02)


def test_catalogue_ec45_is_the_model_motor_of_table_4_6(tmp_path):
    cat = load_catalogue()
    assert cat.motors[0].params == MotorParams()  # one source of Table 4.6's numbers
    assert cat.motors[0].verified and not cat.motors[1].verified
    assert sorted(g.ratio for g in cat.gears) == [100.0, 160.0]
    bad = tmp_path / 'c.yaml'
    bad.write_text('format_version: 1\nmotors:\n  m:\n    torque_constant_nm_per_a: '
                   '{value: 0.03}\n', encoding='utf-8')
    with pytest.raises(ParameterError, match='source'):
        load_catalogue(bad)


def _csv(tmp_path, rows, header='percent,knee_angle_deg,knee_angle_sd,knee_moment_Nm_per_kg,'
         'knee_moment_sd,grf_vertical_N_per_kg,stance'):
    p = tmp_path / 'gait.csv'
    p.write_text(header + '\n' + '\n'.join(rows) + '\n', encoding='utf-8')
    return p


@pytest.mark.parametrize('case', ['missing_column', 'nan', 'text', 'unknown_suffix', 'missing',
                                  'negative_mass', 'nan_mass', 'zero_cycle'])
def test_bad_input_exits_2(tmp_path, capsys, case):
    good = gait_csv_path().read_text(encoding='utf-8').splitlines()
    args = ['--out', str(tmp_path / 'out'), '--no-maps']
    if case == 'missing_column':
        p = _csv(tmp_path, [r.rsplit(',', 2)[0] for r in good[1:]],
                 header='percent,knee_angle_deg,knee_angle_sd,knee_moment_Nm_per_kg,'
                 'knee_moment_sd')
        args += ['--gait', str(p)]
    elif case == 'nan':
        rows = good[1:]
        rows[10] = rows[10].replace(rows[10].split(',')[1], 'nan', 1)
        args += ['--gait', str(_csv(tmp_path, rows))]
    elif case == 'text':
        rows = good[1:]
        rows[3] = '3,abc,1,1,1,1,1'
        args += ['--gait', str(_csv(tmp_path, rows))]
    elif case == 'unknown_suffix':
        p = tmp_path / 'gait.txt'
        p.write_text('x', encoding='utf-8')
        args += ['--gait', str(p)]
    elif case == 'missing':
        args += ['--gait', str(tmp_path / 'nope.csv')]
    elif case == 'negative_mass':
        args += ['--mass-kg', '-70']
    elif case == 'nan_mass':
        args += ['--mass-kg', 'nan']
    elif case == 'zero_cycle':
        args += ['--cycle-time-s', '0']
    assert main(args) == 2
    assert 'csea-design:' in capsys.readouterr().err
    assert not (tmp_path / 'out').exists()


@pytest.fixture(scope='module')
def recorded(tmp_path_factory):
    from csea_ros.analysis.synthetic import write_run_mcap
    from csea_ros.model.scenario import load_scenario
    from csea_ros.model.simulation import simulate
    log = simulate(load_scenario('thesis_sim', sets=[('cycles', 5)]))
    d = tmp_path_factory.mktemp('mcap')
    full = write_run_mcap(log, d / 'run.mcap')
    no_contact = write_run_mcap(log, d / 'no_contact.mcap', topics=['joint_states', 'imu'])
    return full, no_contact


def test_mcap_gait_is_the_simulated_gait(recorded):
    """A recorded closed-loop run gives back the gait it walked: cycle time 1.3 s and the knee
    torque per kg of the shipped data (tracking error < 1 deg, so within a few per cent)."""
    full, _ = recorded
    g = gait_from_mcap(full, 75.0)
    assert g.cycle_period_s == pytest.approx(1.3, abs=0.002)
    assert g.cycles_averaged >= 3
    from csea_ros.design.gait_input import sample_cycle, shipped_gait
    ours = sample_cycle(g.model, 1.3, 1.0, 200).torque[0]
    ref = sample_cycle(shipped_gait().model, 1.3, 1.0, 200).torque[0]
    assert float(abs(ours - ref).max()) < 0.05 * float(abs(ref).max()) + 0.01


def test_mcap_without_ground_contact_exits_2(recorded, tmp_path, capsys):
    _, no_contact = recorded
    with pytest.raises(GaitInputError, match='ground_contact'):
        gait_from_mcap(no_contact, 75.0)
    assert main(['--gait', str(no_contact), '--recorded-mass-kg', '75',
                 '--out', str(tmp_path / 'o')]) == 2
    assert main(['--gait', str(no_contact), '--out', str(tmp_path / 'o')]) == 2  # no mass


def test_cli_writes_report_and_json(tmp_path, capsys):
    out = tmp_path / 'out'
    assert main(['--gait', str(gait_csv_path()), '--no-maps', '--out', str(out)]) == 0
    data = json.loads((out / 'design.json').read_text(encoding='utf-8'))
    for key in ('table_4_1', 'table_4_3', 'table_4_4', 'table_4_8', 'table_4_9', 'dynamics',
                'catalogue'):
        assert key in data
    opt = data['table_4_4']['E_gc']
    assert 1 <= opt['k_s_nm_per_rad'] <= 1000 and math.isfinite(opt['value'])
    text = (out / 'report.md').read_text(encoding='utf-8')
    assert 'Table 4.9' in text and '296, 32' in text  # the thesis's column beside ours
    assert (out / 'power.png').stat().st_size > 10_000
