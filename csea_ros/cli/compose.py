"""Which nodes of a ``csea-run`` graph share a process (``--compose``).

    --compose none                     every node its own process
    --compose rt                       the real-time group: plant (sim_plant or
                                       hardware_bridge) and impedance_controller in one
                                       knee_container, the rest alone
    --compose all                      every node, the recorder too, in one process
    --compose plant+impedance_controller,reference+gait_phase
                                       explicit groups: ',' between processes, '+' between the
                                       nodes of one; ``plant`` is the scenario's plant

A node not named runs alone.  The nodes stay the same nodes on the same topics either way
(``csea_ros.nodes.container``); only the process hops change.
"""
from __future__ import annotations

from dataclasses import dataclass

#: the nodes of a csea-run graph besides the plant, in start order (the recorder last)
GRAPH_NODES = ('reference', 'impedance_controller', 'gait_phase', 'recorder')
PRESETS = {
    'none': (),
    'rt': (('plant', 'impedance_controller'),),
    'all': (('plant', *GRAPH_NODES),),
}
#: the arrangement per mode when --compose is not given (benchmarks/bench_compose.py:
#: separate and composed side by side; see the README's benchmark table for the figures)
DEFAULT = {'lockstep': 'all', 'realtime': 'none'}


@dataclass(frozen=True)
class Group:
    """Nodes of one process, in their start (and stop) order."""

    nodes: tuple[str, ...]

    @property
    def name(self) -> str:
        """The process's name in csea-run (log file ``<name>.log``, CPU figures)."""
        return '+'.join(self.nodes)

    @property
    def composed(self) -> bool:
        return len(self.nodes) > 1


def arrangement(spec: str, plant: str, extra: tuple[str, ...] = ()) -> list[Group]:
    """Every node of the graph in exactly one group; ``plant`` is ``sim_plant`` or
    ``hardware_bridge``; ``extra`` nodes (the example high-level controller of a session) run
    in processes of their own, started before the recorder.  The plant's group comes first,
    the recorder's last; inside a group the plant first and the recorder last (it drains what
    the others sent before it closes).  ValueError with the reason for an unknown node, a node
    named twice or an empty group."""
    composable = (plant, *GRAPH_NODES)
    every = (plant, *GRAPH_NODES[:-1], *extra, GRAPH_NODES[-1])
    text = spec.strip()
    if text in PRESETS:
        named = [tuple(plant if n == 'plant' else n for n in g) for g in PRESETS[text]]
    else:
        named = []
        for part in text.split(','):
            members = tuple(n.strip() for n in part.split('+'))
            if not all(members):
                raise ValueError(f'--compose {spec!r}: empty node name in {part!r}')
            named.append(tuple(plant if n == 'plant' else n for n in members))
    seen: list[str] = []
    for g in named:
        for n in g:
            if n not in composable:
                raise ValueError(f'--compose {spec!r}: no node {n!r} in this graph (one of '
                                 f'plant, {", ".join(composable)}, or a preset: '
                                 f'{", ".join(PRESETS)})')
            if n in seen:
                raise ValueError(f'--compose {spec!r}: {n} named twice')
            seen.append(n)
    groups = [tuple(sorted(g, key=every.index)) for g in named]
    groups += [(n,) for n in every if n not in seen]
    groups.sort(key=lambda g: every.index(g[0]))
    return [Group(g) for g in groups]


def group_of(groups: list[Group], node: str) -> Group:
    return next(g for g in groups if node in g.nodes)
