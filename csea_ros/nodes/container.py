"""``knee_container``: several of our nodes in one process, on one executor (the rclpy
counterpart of ``rclcpp_components``' component container); each keeps its name, parameters,
topics and log.

    ros2 run csea_ros knee_container sim_plant impedance_controller --ros-args --params-file F

Naming the nodes, order, scheduling, remapping, exit codes: ``docs/nodes/knee_container.md``.
"""
from __future__ import annotations

import importlib
import sys
from typing import Any

import yaml

# no rclpy import at module level: csea-run reads COMPOSABLE without starting ROS

NAME = 'knee_container'
#: node name -> module whose ``COMPONENT`` runs it (the executables of setup.py)
COMPOSABLE = {
    'sim_plant': 'csea_ros.nodes.sim_plant_node',
    'hardware_bridge': 'csea_ros.nodes.hardware_bridge_node',
    'sim_devices': 'csea_ros.nodes.sim_devices_node',
    'reference': 'csea_ros.nodes.reference_node',
    'impedance_controller': 'csea_ros.nodes.impedance_controller_node',
    'gait_phase': 'csea_ros.nodes.gait_phase_node',
    'recorder': 'csea_ros.nodes.recorder_node',
    'replay': 'csea_ros.nodes.replay_node',
}


class ContainerError(ValueError):
    """The node list is not something this container can host."""


def node_names(argv: list[str]) -> list[str]:
    """The hosted nodes: the words before ``--ros-args``, else ``-p nodes:=[...]`` (YAML, as
    rcl parses a parameter value); validated (known, each once, at least one)."""
    if '--ros-args' in argv:
        own, ros = argv[1:argv.index('--ros-args')], argv[argv.index('--ros-args') + 1:]
    else:
        own, ros = argv[1:], []
    names = [a for a in own if not a.startswith('-')]
    if not names:
        for flag, value in zip(ros, ros[1:], strict=False):
            if flag in ('-p', '--param') and value.startswith('nodes:='):
                try:
                    parsed = yaml.safe_load(value[len('nodes:='):])
                except yaml.YAMLError as exc:
                    raise ContainerError(f'nodes: not a YAML list: {exc}') from None
                names = [parsed] if isinstance(parsed, str) else parsed
                if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
                    raise ContainerError(f'nodes: expected a list of node names, got {parsed!r}')
    if not names:
        raise ContainerError('no node to host: name them before --ros-args or with '
                             f'-p nodes:=[...] (one of {", ".join(COMPOSABLE)})')
    unknown = [n for n in names if n not in COMPOSABLE]
    if unknown:
        raise ContainerError(f'unknown node {", ".join(unknown)}: one of '
                             f'{", ".join(COMPOSABLE)}')
    repeated = sorted({n for n in names if names.count(n) > 1})
    if repeated:
        raise ContainerError(f'node {", ".join(repeated)} named twice (a node name is unique '
                             'in the graph)')
    return names


def components(names: list[str]) -> list[Any]:
    """The :class:`~csea_ros.nodes.common.Component` of each named node."""
    return [importlib.import_module(COMPOSABLE[n]).COMPONENT for n in names]


def main(args: list[str] | None = None) -> int:
    argv = list(sys.argv if args is None else args)
    own = argv[1:argv.index('--ros-args')] if '--ros-args' in argv else argv[1:]
    if '-h' in own or '--help' in own:
        print(f'usage: {NAME} NODE [NODE ...] [--ros-args --params-file FILE ...]\n\n'
              + (__doc__ or '').strip())
        return 0
    try:
        names = node_names(argv)
    except ContainerError as exc:
        print(f'[{NAME}] error: {exc}', file=sys.stderr, flush=True)
        return 2  # common.EXIT_CONFIG_ERROR
    # Loop threads (plant, bridge) and the executor hand the GIL over every period: a shorter
    # switch interval than the default 5 ms keeps a tick from waiting for a callback (as the
    # plant's and the bridge's own executables do).
    sys.setswitchinterval(0.0005)
    from .common import run_components
    label = f'{NAME} ({", ".join(names)})'
    return run_components(label, __doc__ or '', components(names), argv)


if __name__ == '__main__':
    sys.exit(main())
