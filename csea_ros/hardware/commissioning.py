"""Commissioning check of an EPOS against an :class:`~.epos.EposConfig`, by SDO reads only.

No write, no NMT command, no heartbeat: the motor cannot move and the drive's state is left as
found.  It says who the drive is, whether the bridge would refuse it, and what
:meth:`~.epos.EposDriver.bring_up` would change (motor and sensor data, PDO mapping).  The first
thing to run on a rig (``csea-bridge check``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

from csea_ros.hardware import epos_od as eod
from csea_ros.hardware.epos import EposDriver, EposError, EposSdoError

#: What bring_up() maps (index, subindex) per PDO, for the comparison.
_BRIDGE_RPDO1 = [(eod.CURRENT_SETPOINT, 0), (eod.CONTROLWORD, 0),
                 (eod.DIGITAL_OUTPUTS, eod.DIGITAL_OUTPUTS_STATE_SUB)]
_BRIDGE_TPDO1 = [(eod.STATUSWORD, 0), (eod.POSITION_ACTUAL, 0)]
_BRIDGE_TPDO2 = [(eod.VELOCITY_ACTUAL, 0), (eod.CURRENT_ACTUAL, 0)]


@dataclass
class CommissioningReport:
    """Lines to print, what the bridge would refuse, and what bring-up would change."""

    lines: list[str] = field(default_factory=list)
    refusals: list[str] = field(default_factory=list)
    changes: list[str] = field(default_factory=list)

    @property
    def drivable(self) -> bool:
        return not self.refusals

    def text(self) -> str:
        verdict = ('the bridge can drive this drive' if self.drivable
                   else 'the bridge would REFUSE this drive')
        out = [*self.lines, '', f'verdict: {verdict}']
        out += [f'  refused: {r}' for r in self.refusals]
        out += [f'  bring-up would change: {c}' for c in self.changes]
        return '\n'.join(out)


def _mapping(driver: EposDriver, map_index: int) -> list[tuple[int, int, int]]:
    count = driver.sdo_read(map_index, 0)
    entries = []
    for sub in range(1, count + 1):
        value = driver.sdo_read(map_index, sub)
        entries.append((value >> 16, (value >> 8) & 0xFF, value & 0xFF))
    return entries


def check_drive(driver: EposDriver) -> CommissioningReport:
    """Read the drive and compare it with ``driver.config`` (connects; only SDO uploads)."""
    driver.connect()
    cfg = driver.config
    rep = CommissioningReport()
    add = rep.lines.append
    add(f'EPOS node {cfg.node_id} on {cfg.interface}:{cfg.channel}')
    device_type = driver.sdo_read(eod.DEVICE_TYPE)
    add(f'device type 0x{device_type:08X}'
        + ('' if device_type & 0xFFFF == 402 else '  (NOT a DSP-402 drive)'))
    if device_type & 0xFFFF != 402:
        rep.refusals.append('device type is not DSP-402')
    ident = driver.read_identity()
    add(f'identity: {ident.describe()}')
    rep.refusals += driver.identity_problems(ident)
    if ident.software_version < eod.FIRMWARE_I2T_STATUS_BIT:
        add('  statusword bit 11 (I2t limit) not reported by this firmware')
    word, state = driver.read_statusword()
    add(f'state: {state.value} (statusword 0x{word:04X}), error register '
        f'0x{driver.sdo_read(eod.ERROR_REGISTER):02X}')
    n_errors = driver.sdo_read(eod.ERROR_HISTORY, 0)
    for sub in range(1, min(n_errors, 5) + 1):
        code = driver.sdo_read(eod.ERROR_HISTORY, sub) & 0xFFFF
        add(f'  error history {sub}: 0x{code:04X} {eod.emcy_name(code)}')

    add('')
    add('motor and sensor (bring-up writes what differs, while disabled):')
    for check in driver.read_motor_checks():
        add('  ' + check.describe())
        if check.differs and check.writable:
            rep.changes.append(f'{check.name} {check.actual} -> {check.expected}')
    misc = driver.sdo_read(eod.MISC_CONFIG, 0)
    lines = driver.scaling.encoder_lines_per_rev
    step = 1.0 if misc & eod.MISC_CONFIG_PULSE_TIME_VELOCITY_BIT else 60000.0 / (4 * lines)
    add(f'  velocity 0x606C resolution: {step:g} rpm (0x2008 bit 3 '
        f'{"set" if misc & eod.MISC_CONFIG_PULSE_TIME_VELOCITY_BIT else "clear"})')

    add('')
    add('digital outputs (refused when different):')
    for check in driver.read_output_checks():
        add('  ' + check.describe())
        if check.differs:
            rep.refusals.append(f'{check.name}: drive {check.actual}, expected {check.expected}')
    add(f'  mask 0x2078:02 0x{driver.sdo_read(eod.DIGITAL_OUTPUTS, 2):04X} '
        f'(bring-up writes 0x{cfg.digital_output_mask:04X}), state 0x2078:01 '
        f'0x{driver.sdo_read(eod.DIGITAL_OUTPUTS, 1):04X}')

    add('')
    add('PDO mapping (bring-up remaps in pre-operational):')
    wanted = {('RPDO1', eod.RPDO_MAP): _BRIDGE_RPDO1, ('TPDO1', eod.TPDO_MAP): _BRIDGE_TPDO1,
              ('TPDO2', eod.TPDO_MAP + 1): _BRIDGE_TPDO2
              + ([(eod.DIGITAL_OUTPUTS, 1)] if cfg.map_output_readback else [])}
    for (name, map_index), want in wanted.items():
        comm = (eod.RPDO_COMM if name.startswith('R') else eod.TPDO_COMM) + map_index % 0x100
        cob = driver.sdo_read(comm, 1)
        ttype = driver.sdo_read(comm, 2)
        have = [(i, s) for i, s, _ in _mapping(driver, map_index)]
        fmt = ', '.join(f'0x{i:04X}:{s:02X}' for i, s in have) or 'empty'
        valid = 'invalid' if cob & eod.PDO_NOT_VALID else 'valid'
        same = have == want and ttype == eod.TRANSMISSION_ON_SYNC and not cob & eod.PDO_NOT_VALID
        add(f'  {name} COB-ID 0x{cob & 0x7FF:03X} ({valid}), type {ttype}: {fmt}'
            + ('' if same else '  -> remapped at bring-up'))
        if not same:
            rep.changes.append(f'{name} mapping')
    if cfg.map_output_readback:
        add('  0x2078:01 in TPDO2: the EDS marks it receive-only; bring-up falls back to '
            'SDO read-back if the drive refuses it (abort 0x06040041)')

    add('')
    add('heartbeat:')
    add(f'  producer 0x1017: {driver.sdo_read(eod.PRODUCER_HEARTBEAT)} ms (bring-up writes '
        f'{round(cfg.heartbeat_period_s * 1000)} ms)')
    try:
        consumer = driver.sdo_read(eod.CONSUMER_HEARTBEAT, 1)
        add(f'  consumer 0x1016:01: node {(consumer >> 16) & 0x7F}, {consumer & 0xFFFF} ms '
            f'(bring-up writes node {cfg.master_node_id}, '
            f'{round(cfg.heartbeat_consumer_time_s * 1000)} ms)')
    except EposSdoError as exc:
        add(f'  consumer 0x1016: {exc}')

    add('')
    # SDO round trip: adapter + host + drive service time, the measurable part of the budget
    times_us = []
    for _ in range(10):
        t0 = time.perf_counter()
        driver.sdo_read(eod.STATUSWORD)
        times_us.append((time.perf_counter() - t0) * 1e6)
    times_us.sort()
    add(f'SDO round trip (10 reads of 0x6041): min {times_us[0]:.0f} us, median '
        f'{times_us[5]:.0f} us, max {times_us[-1]:.0f} us (two frames, adapter and host both '
        "ways and the drive's SDO service: compare with the assumed terms below)")
    budget = cfg.feedback_budget
    assert budget is not None and cfg.feedback_timeout_s is not None
    add(f'feedback timeout {cfg.feedback_timeout_s * 1e3:.2f} ms; SYNC round-trip budget:')
    rep.lines += ['  ' + line for line in budget.describe()]
    if cfg.feedback_timeout_s < budget.total_s:
        add('  the configured timeout is BELOW the budget: expect stale feedback')
    return rep


def run_check(driver: EposDriver) -> CommissioningReport:
    """:func:`check_drive`, turning a communication failure into a refusal line."""
    try:
        return check_drive(driver)
    except EposError as exc:
        rep = CommissioningReport(lines=[f'EPOS node {driver.config.node_id} on '
                                         f'{driver.config.interface}:{driver.config.channel}'])
        rep.refusals.append(f'drive did not answer the check: {exc}')
        return rep
