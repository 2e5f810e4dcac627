"""The scenario options that ``csea-sim`` and ``csea-run`` share: ``--scenario``, ``--set``,
``--seed``, ``--list``, and loading the scenario they name (exit 2 with the reason when it
can't be loaded)."""
from __future__ import annotations

import argparse
import sys

from ..model.params import ParameterError
from ..model.scenario import Scenario, list_scenarios, load_scenario, parse_set

EXIT_BAD_SCENARIO = 2


def add_scenario_arguments(ap: argparse.ArgumentParser) -> None:
    ap.add_argument('--scenario', default='thesis_sim',
                    help='scenario name in config/scenarios or a path to a YAML file')
    ap.add_argument('--set', dest='sets', action='append', default=[], metavar='KEY=VALUE')
    ap.add_argument('--seed', type=int, default=None)
    ap.add_argument('--list', action='store_true', help='list the scenarios and exit')


def scenario_from_args(prog: str, args: argparse.Namespace) -> Scenario | int:
    """The scenario of the command line, or the exit status: 0 after ``--list``,
    EXIT_BAD_SCENARIO (message on stderr) when it does not load."""
    if args.list:
        print('\n'.join(list_scenarios()))
        return 0
    try:
        return load_scenario(args.scenario, parse_set(args.sets), args.seed)
    except (ParameterError, OSError, ValueError) as exc:
        print(f'{prog}: {exc}', file=sys.stderr)
        return EXIT_BAD_SCENARIO
