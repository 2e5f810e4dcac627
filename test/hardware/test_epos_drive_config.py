"""What the drive really holds and runs: firmware and hardware version, stored motor and sensor
data, output assignment and polarity, PDO mappability, and the EPOS specifics (velocity
resolution, error register, CAN passive recovery, Measure Init), against the simulated drive."""

from __future__ import annotations

import struct
import time
from collections.abc import Iterator

import pytest
from canopen import objectdictionary as odm
from hw_helpers import RigidShaft, Sniffer, wait_for

from csea_ros.hardware import epos_od as eod
from csea_ros.hardware.brake import BrakeDriver
from csea_ros.hardware.epos import (
    EposConfig,
    EposDriver,
    EposIdentityError,
    EposSdoError,
    EposValueError,
)
from csea_ros.hardware.epos_od import DriveState
from csea_ros.hardware.sim_epos import SimEpos

SDO_RX = 0x601
MOTOR_KEYS = {(0x6402, 0), (0x6410, 1), (0x6410, 2), (0x6410, 3), (0x2210, 1)}


def sdo_write_keys(sniffer: Sniffer) -> list[tuple[int, int, int]]:
    """(index, subindex, value) of each expedited SDO download to node 1, in bus order."""
    out = []
    for data in sniffer.with_id(SDO_RX):
        cmd = data[0]
        if cmd & 0xE0 == 0x20 and cmd & 0x02:
            size = 4 - ((cmd >> 2) & 0x3) if cmd & 0x01 else 4
            index, sub = struct.unpack_from('<HB', data, 1)
            out.append((index, sub, int.from_bytes(data[4:4 + size], 'little')))
    return out


@pytest.fixture
def make(channel: str, config: EposConfig) -> Iterator:
    """make(sim_kwargs, config_changes) -> (sim, driver), both closed at the end."""
    made: list[tuple[SimEpos, EposDriver]] = []

    def factory(config_changes: dict | None = None, **sim_kwargs) -> tuple[SimEpos, EposDriver]:
        import dataclasses
        sim = SimEpos(channel, RigidShaft(), **sim_kwargs).start()
        drv = EposDriver(dataclasses.replace(config, **(config_changes or {})))
        made.append((sim, drv))
        return sim, drv

    yield factory
    for sim, drv in made:
        drv.close()
        sim.stop()


# ------------------------------------------------------------------ gap 3: firmware
def test_firmware_without_heartbeat_consumer_refused_clearly(make, sniffer: Sniffer) -> None:
    sim, drv = make(firmware='2024h')
    with pytest.raises(EposIdentityError, match=r'2024h.*heartbeat consumer 0x1016'):
        drv.bring_up()
    assert drv.identity is not None and drv.identity.software_version == 0x2024
    # refused before touching 0x1016 (which would abort 0x06020000 on this firmware)
    assert not [k for k in sdo_write_keys(sniffer) if k[0] == 0x1016]
    assert sim.state is not DriveState.OPERATION_ENABLED and drv.in_safe_state


def test_firmware_before_2033_refused_unless_allowed(make) -> None:
    sim, drv = make(firmware='2032h')
    with pytest.raises(EposIdentityError, match=r'2032h.*2033h.*losing of RxPDO/TxPDO'):
        drv.bring_up()
    assert sim.state is not DriveState.OPERATION_ENABLED


def test_firmware_2032_accepted_when_configured(make) -> None:
    sim, drv = make({'min_firmware': 0x2032}, firmware='2032h')
    drv.bring_up()
    assert sim.state is DriveState.OPERATION_ENABLED
    assert drv.identity is not None and drv.identity.hardware_name == 'EPOS 24/5'


def test_other_epos_hardware_refused(make) -> None:
    sim, drv = make(firmware='2033h-70/10')
    with pytest.raises(EposIdentityError, match=r'EPOS 70/10.*not an EPOS 24/5'):
        drv.bring_up()
    assert sim.state is not DriveState.OPERATION_ENABLED


# ------------------------------------------------------------------ gap 4: motor data
def test_factory_fresh_drive_is_configured_while_disabled(make, sniffer: Sniffer) -> None:
    sim, drv = make()  # maxon factory defaults: 1 pole pair, 500 lines, 5 A / 10 A
    assert sim.stored(0x6410, 3) == 1 and sim.stored(0x2210, 1) == 500
    drv.bring_up()
    assert sim.state is DriveState.OPERATION_ENABLED  # commutation found (no 0xFF08)
    assert sim.stored(0x6410, 3) == 8 and sim.stored(0x2210, 1) == 1000
    assert {(c.index, c.subindex) for c in drv.config_written} == MOTOR_KEYS - {(0x6402, 0)}
    # the changed resolution raised 0x7320 on the drive; the fault reset after it cleared it
    assert 0x7320 in sim.emcys_sent and drv.fault is None
    writes = sdo_write_keys(sniffer)
    order = [(i, s) for i, s, _ in writes]
    first_motor = min(order.index(k) for k in MOTOR_KEYS - {(0x6402, 0)})
    reset_edge = next(k for k, w in enumerate(writes) if w == (0x6040, 0, 0x0080))
    disable = order.index((0x6040, 0))
    assert disable < first_motor < reset_edge  # power stage off, write, then fault reset
    fb = drv.cycle(1.0)
    assert fb.fresh and fb.state is DriveState.OPERATION_ENABLED


def test_configured_drive_gets_no_motor_writes(make, sniffer: Sniffer) -> None:
    sim, drv = make(commissioned=True)
    drv.bring_up()
    assert sim.state is DriveState.OPERATION_ENABLED
    assert not [k for k in sdo_write_keys(sniffer) if (k[0], k[1]) in MOTOR_KEYS]
    assert drv.config_written == [] and 0x7320 not in sim.emcys_sent


def test_wrong_pole_pairs_fail_commutation_in_sim(make) -> None:
    """The simulated drive's model: a drive left at 1 pole pair cannot find the rotor angle."""
    sim, drv = make(commissioned=True)
    sim.preset(0x6410, 3, 1)
    drv.connect()
    for cw in (0x0006, 0x0007, 0x000F):
        drv.sdo_write(0x6040, 0, cw)
    assert sim.state is DriveState.FAULT and sim.emcys_sent[-1] == 0xFF08


def test_motor_data_only_while_disabled(make) -> None:
    sim, drv = make(commissioned=True)
    drv.bring_up()
    with pytest.raises(EposSdoError) as info:
        drv.sdo_write(0x6410, 3, 4)
    assert info.value.abort_code == 0x08000022
    assert sim.stored(0x6410, 3) == 8


def test_max_speed_in_current_mode_is_uint16() -> None:
    od = eod.build_epos_od(1)
    # maxon's EDS (maxon-70_10.eds) gives 0x6410 sub 4 DataType 0x0006 = UNSIGNED16
    assert od[0x6410][4].data_type == odm.UNSIGNED16
    assert od[0x6410][3].default == 1  # factory pole pairs


# ------------------------------------------------------------------ gap 5: brake output
def test_inverted_brake_output_refused(make) -> None:
    sim, drv = make()
    sim.preset(0x2078, 3, 0x8000)  # output A inverted: state bit 1 = pin low
    with pytest.raises(EposValueError, match=r'output polarity.*REFUSED'):
        drv.bring_up()
    assert sim.state is not DriveState.OPERATION_ENABLED


def test_brake_output_assigned_elsewhere_refused(make) -> None:
    sim, drv = make()
    sim.preset(0x2079, 1, 14)  # output 1 (the brake MOSFET) driven by general purpose B
    with pytest.raises(EposValueError, match=r'digital output 1 function.*drive 14.*expected 15'):
        drv.bring_up()


def test_eds_strict_drive_refuses_tpdo_readback_and_bridge_copes(make) -> None:
    sim, drv = make(eds_strict=True)
    brake = BrakeDriver(drv, output='A', safe_state_policy='release', engage_delay_s=0.0)
    drv.bring_up()
    assert drv.output_readback_mapped is False
    assert drv.cycle(0.0).fresh
    brake.engage()
    drv.cycle(0.0)
    drv.cycle(0.0)
    assert sim.brake_engaged is True
    # no cyclic read-back: the bridge says "unknown", never a confirmation it does not have
    assert brake.output_confirmed is None and not brake.holding
    sim.inject_fault(0x4210)
    assert wait_for(lambda: drv.in_safe_state)
    # the safe state writes and reads the outputs by SDO: known again, and true
    assert sim.brake_engaged is False and brake.commanded_engaged is False
    assert brake.output_confirmed is True


@pytest.mark.parametrize('policy', ['release', 'engage'])
def test_brake_pin_equals_what_the_bridge_believes(make, policy: str) -> None:
    sim, drv = make()
    brake = BrakeDriver(drv, output='A', safe_state_policy=policy, engage_delay_s=0.0)
    drv.bring_up()
    assert drv.output_readback_mapped is True
    for want in (True, False, True):
        brake.command(want)
        drv.cycle(0.0)
        drv.cycle(0.0)
        assert sim.brake_engaged is want and brake.output_confirmed is True
    sim.inject_fault(0x2310)
    assert wait_for(lambda: drv.in_safe_state)
    assert sim.brake_engaged is brake.commanded_engaged is (policy == 'engage')


# ------------------------------------------------------------------ gap 6: EPOS specifics
def test_velocity_resolution_follows_misc_configuration(make) -> None:
    sim, drv = make(commissioned=True)
    sim.shaft.set_state(0.0, 0.5)  # 763.9 motor rpm
    drv.bring_up()
    assert drv.velocity_resolution_rpm == 15.0
    assert drv.cycle(0.0).velocity_rpm == 765  # 51 quadcounts per ms
    drv.close()
    sim.preset(0x2008, 0, 0x0008)  # pulse-time velocity measurement
    drv.bring_up()
    assert drv.velocity_resolution_rpm == 1.0
    assert drv.cycle(0.0).velocity_rpm == 764


@pytest.mark.parametrize('code, register, name', [
    (0x8611, 0x20, 'following error'), (0x2310, 0x02, 'over-current'),
    (0xFF08, 0x80, 'Hall angle detection error'), (0xFF0B, 0x20, 'system overloaded'),
    (0xFF02, 0x80, 'index processing error')])
def test_emcy_error_register_and_name(make, sniffer: Sniffer, code: int, register: int,
                                      name: str) -> None:
    sim, drv = make(commissioned=True)
    drv.bring_up()
    drv.cycle(0.0)
    sniffer.clear()
    sim.inject_fault(code)
    assert wait_for(lambda: drv.fault is not None)
    assert drv.fault is not None and drv.fault.name == name
    emcy = [d for d in sniffer.with_id(0x81) if d[:2] == struct.pack('<H', code)]
    assert emcy and emcy[0][2] == register
    assert drv.sdo_read(0x1001) == register


def test_can_passive_recovers_by_reset_communication(make) -> None:
    sim, drv = make(commissioned=True)
    drv.bring_up()
    drv.cycle(0.0)
    sim.inject_fault(0x8120)
    assert wait_for(lambda: drv.in_safe_state)
    drv.fault_reset()  # NMT reset communication + full configuration, not a fault reset edge
    drv.enable()
    assert sim.state is DriveState.OPERATION_ENABLED
    assert any('reset communication' in line for line in drv.safe_state_log)
    fb = drv.cycle(1.0)
    assert fb.fresh and fb.state is DriveState.OPERATION_ENABLED
    assert sim.current_actual_ma > 0


def test_measure_init_at_first_enable_outlasts_state_timeout(make, config: EposConfig) -> None:
    measure_s = 2 * config.state_timeout_s
    sim, drv = make(commissioned=True, measure_init_s=measure_s)
    t0 = time.monotonic()
    drv.bring_up()
    assert time.monotonic() - t0 >= measure_s
    assert sim.state is DriveState.OPERATION_ENABLED and drv.cycle(0.0).fresh
