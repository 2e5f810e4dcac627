"""csea-run --compose: which nodes share a process (pure: no ROS)."""
from __future__ import annotations

import pytest

from csea_ros.cli.compose import GRAPH_NODES, arrangement, group_of


def names(spec: str, plant: str = 'sim_plant') -> list[tuple[str, ...]]:
    return [g.nodes for g in arrangement(spec, plant)]


def test_none_is_every_node_alone_plant_first_recorder_last() -> None:
    assert names('none') == [('sim_plant',), *((n,) for n in GRAPH_NODES)]


def test_rt_groups_plant_and_controller_the_rest_alone() -> None:
    assert names('rt', 'hardware_bridge') == [
        ('hardware_bridge', 'impedance_controller'), ('reference',), ('gait_phase',),
        ('recorder',)]


def test_all_is_one_process_with_the_recorder_last() -> None:
    (group,) = arrangement('all', 'sim_plant')
    assert group.nodes == ('sim_plant', *GRAPH_NODES) and group.composed
    assert group.name == '+'.join(group.nodes)


def test_explicit_groups_are_put_in_start_order() -> None:
    groups = arrangement('recorder+gait_phase, impedance_controller+plant', 'sim_plant')
    assert [g.nodes for g in groups] == [('sim_plant', 'impedance_controller'), ('reference',),
                                         ('gait_phase', 'recorder')]
    assert group_of(groups, 'recorder').nodes == ('gait_phase', 'recorder')


@pytest.mark.parametrize('spec, reason', [
    ('plant+foo', "no node 'foo'"),
    ('plant+impedance_controller,impedance_controller', 'impedance_controller named twice'),
    ('plant+', 'empty node name'),
    ('hardware_bridge', "no node 'hardware_bridge'"),  # the scenario's plant is sim_plant
])
def test_bad_specs_name_the_problem(spec: str, reason: str) -> None:
    with pytest.raises(ValueError, match=reason):
        arrangement(spec, 'sim_plant')
