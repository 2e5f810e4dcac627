"""Parameter sets: thesis values, derived quantities and strict validation."""
import math

import pytest

from csea_ros.model.params import (
    ParameterError,
    StateGains,
    load_system_params,
    system_from_mapping,
    to_mapping,
)
from csea_ros.paths import config_dir

PARAMS = config_dir() / 'params'


def test_thesis_simulation_set_matches_table_6_2():
    p = load_system_params(PARAMS / 'thesis_sim.yaml')
    # I_a = I_EC i_G^2 with the EC45 flat rotor (section 4.1, Table 6.2).
    assert p.actuator.inertia_kg_m2 == pytest.approx(p.motor.rotor_inertia_kg_m2 * 74 ** 2,
                                                     rel=1e-3)
    assert p.actuator.stiffness_nm_per_rad == 296.0
    assert p.actuator.gear_ratio == 74.0
    # brake 0.75 N m at the motor x i_G at the output (Eq 5.1): 55.5 N m, above the stance torque.
    assert p.actuator.brake_torque_output_nm == pytest.approx(55.5)


def test_test_bench_inertia_matches_table_7_1():
    p = load_system_params(PARAMS / 'test_bench.yaml')
    i_ec, i_hd, i_emb = 1.81e-5, 9e-6, 2.1e-6  # Table 7.1
    assert (i_ec + i_hd) * 160 ** 2 == pytest.approx(0.6938, abs=5e-5)  # I_DA
    assert p.actuator.inertia_kg_m2 == pytest.approx((i_ec + i_hd + i_emb) * 160 ** 2, abs=5e-5)
    f = p.actuator.friction
    assert (f.coulomb_nm, f.breakaway_nm, f.viscous_nm) == (0.15, 1.86, 37.39)  # Table 7.2
    assert p.load.gravity_torque_gain_nm == pytest.approx(1.2806 * 9.81)


def test_viscous_motor_damping_eq_4_16():
    p = load_system_params(PARAMS / 'thesis_sim.yaml')
    assert p.motor.viscous_damping_nm_s_per_rad == pytest.approx(0.0369 * 0.234 / 639.84)


def _base():
    return to_mapping(load_system_params(PARAMS / 'thesis_sim.yaml'))


@pytest.mark.parametrize('path, value, key', [
    (('actuator', 'inertia_kg_m2'), -0.1, 'actuator.inertia_kg_m2'),
    (('actuator', 'stiffness_nm_per_rad'), float('nan'), 'actuator.stiffness_nm_per_rad'),
    (('controller', 'swing_flexion', 'damping_ratio'), 0.0, 'controller.swing_flexion'),
    (('actuator', 'friction', 'coulomb_nm'), -1.0, 'actuator.friction.coulomb_nm'),
    (('drivetrain', 'gear_efficiency'), 1.5, 'drivetrain.gear_efficiency'),
    (('controller', 'fsm', 'trigger'), 'sometimes', 'controller.fsm.trigger'),
    (('actuator', 'gear_ratio'), 'seventy', 'actuator.gear_ratio'),
])
def test_invalid_values_are_rejected_naming_the_key(path, value, key):
    data = _base()
    node = data
    for part in path[:-1]:
        node = node[part]
    node[path[-1]] = value
    with pytest.raises(ParameterError, match=key.replace('.', r'\.')):
        system_from_mapping(data)


def test_absolute_damping_must_be_positive_eq_6_25():
    data = _base()
    data['controller']['swing_extension'] = {'inertia_ratio': 0.9, 'stiffness_nm_per_rad': 200.0,
                                             'damping_ratio': None, 'damping_nm_s_per_rad': 0.0}
    with pytest.raises(ParameterError, match='damping_nm_s_per_rad'):
        system_from_mapping(data)


def test_both_damping_forms_at_once_are_rejected():
    with pytest.raises(ParameterError, match='exactly one'):
        StateGains(damping_ratio=1.0, damping_nm_s_per_rad=8.45).validate('s')


def test_unknown_key_is_rejected():
    data = _base()
    data['actuator']['stifness_nm_per_rad'] = 300.0
    with pytest.raises(ParameterError, match='actuator.stifness_nm_per_rad'):
        system_from_mapping(data)


def test_missing_and_malformed_files(tmp_path):
    with pytest.raises(ParameterError, match='not found'):
        load_system_params(tmp_path / 'nope.yaml')
    bad = tmp_path / 'bad.yaml'
    bad.write_text('actuator: [1, 2\n')
    with pytest.raises(ParameterError, match='malformed'):
        load_system_params(bad)


def test_round_trip_through_mapping_is_lossless():
    p = load_system_params(PARAMS / 'test_bench.yaml')
    again = system_from_mapping(to_mapping(p))
    assert again == p
    assert math.isclose(again.actuator.friction.static_nm, 2.01)
