"""csea-bridge: tools for the EPOS of the hardware bridge.

    csea-bridge check [--params-file config/nodes/hardware_bridge.yaml]
                      [--interface socketcan] [--channel can0] [--bitrate 1000000] [--node-id 1]
                      [--encoder-lines N] [--pole-pairs N] [--motor-type N]
                      [--continuous-current-ma N] [--output-current-ma N] [--min-firmware 0x2033]

``check`` reads the drive by SDO only (no write, no NMT command, no heartbeat: the motor cannot
move) and prints its identity, firmware, motor and encoder data, output assignment and polarity,
PDO mapping and heartbeat settings against the bridge's configuration, and what the bridge's
bring-up would change or refuse.  Values come from the bridge's parameter file
(``can.*``, ``drive.*``), options override them.  Exit code 0 when the bridge can drive the
drive, 1 when it would refuse it (or the drive does not answer), 2 on bad input.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from ..hardware.commissioning import run_check
from ..hardware.epos import EposConfig, EposDriver
from ..hardware.units import DriveScaling


def _params_file(path: str) -> dict[str, Any]:
    """Flatten ``/**: ros__parameters:`` of a ROS 2 parameter file to dotted keys."""
    import yaml

    doc = yaml.safe_load(Path(path).read_text(encoding='utf-8')) or {}
    flat: dict[str, Any] = {}
    for node in doc.values():
        params = (node or {}).get('ros__parameters', {})

        def walk(prefix: str, value: Any) -> None:
            if isinstance(value, dict):
                for key, sub in value.items():
                    walk(f'{prefix}{key}.', sub)
            else:
                flat[prefix[:-1]] = value

        walk('', params)
    return flat


def _int(text: str) -> int:
    return int(text, 0)


def build_config(args: argparse.Namespace) -> EposConfig:
    values = _params_file(args.params_file) if args.params_file else {}
    pick = {
        'interface': (args.interface, 'can.interface', 'socketcan'),
        'channel': (args.channel, 'can.channel', 'can0'),
        'bitrate': (args.bitrate, 'can.bitrate', 1_000_000),
        'node_id': (args.node_id, 'can.node_id', 1),
        'master_node_id': (None, 'can.master_node_id', 127),
        'heartbeat_period_s': (None, 'can.heartbeat_period_s', 0.02),
        'heartbeat_consumer_time_s': (None, 'watchdog.heartbeat_timeout_s', 0.1),
        'sdo_timeout_s': (None, 'can.sdo_timeout_s', 0.3),
        'feedback_timeout_s': (None, 'can.feedback_timeout_s', None),
    }
    kw = {name: opt if opt is not None else values.get(key, default)
          for name, (opt, key, default) in pick.items()}
    scaling_kw = {
        'encoder_lines_per_rev': (args.encoder_lines, 'drive.encoder_lines_per_rev'),
        'gear_ratio': (None, 'drive.gear_ratio'),
        'torque_constant_nm_per_a': (None, 'drive.torque_constant_nm_per_a'),
        'continuous_current_limit_ma': (args.continuous_current_ma,
                                        'drive.continuous_current_limit_ma'),
        'output_current_limit_ma': (args.output_current_ma, 'drive.output_current_limit_ma'),
    }
    sc = {name: opt if opt is not None else values[key]
          for name, (opt, key) in scaling_kw.items() if opt is not None or key in values}
    extra: dict[str, Any] = {}
    if args.pole_pairs is not None:
        extra['motor_pole_pairs'] = args.pole_pairs
    if args.motor_type is not None:
        extra['motor_type'] = args.motor_type
    if args.min_firmware is not None:
        extra['min_firmware'] = args.min_firmware
    return EposConfig(scaling=DriveScaling(**sc), **kw, **extra)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog='csea-bridge', description=__doc__.split('\n\n')[0])
    sub = ap.add_subparsers(dest='command', required=True)
    chk = sub.add_parser('check', help='read the drive and compare it with the configuration '
                         '(SDO reads only; the motor cannot move)')
    chk.add_argument('--params-file', help='the bridge parameter file (can.*, drive.*)')
    chk.add_argument('--interface')
    chk.add_argument('--channel')
    chk.add_argument('--bitrate', type=int)
    chk.add_argument('--node-id', type=int)
    chk.add_argument('--encoder-lines', type=int)
    chk.add_argument('--pole-pairs', type=int)
    chk.add_argument('--motor-type', type=int)
    chk.add_argument('--continuous-current-ma', type=int)
    chk.add_argument('--output-current-ma', type=int)
    chk.add_argument('--min-firmware', type=_int, help='lowest firmware accepted, e.g. 0x2033')
    args = ap.parse_args(argv)
    try:
        config = build_config(args)
    except (OSError, ValueError, KeyError, TypeError) as exc:
        print(f'csea-bridge: bad configuration: {exc}', file=sys.stderr)
        return 2
    driver = EposDriver(config, read_only=True)
    try:
        report = run_check(driver)
    finally:
        driver.close()
    print(report.text())
    return 0 if report.drivable else 1


if __name__ == '__main__':
    sys.exit(main())
