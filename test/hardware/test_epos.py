"""EposDriver against the simulated EPOS on a python-can virtual bus (real canopen on both ends),
checked on the raw frames a third bus sees."""

from __future__ import annotations

import math
import struct
import threading
import time

import pytest
from hw_helpers import RigidShaft, Sniffer, wait_for

from csea_ros.hardware import epos_od as eod
from csea_ros.hardware.brake import BrakeDriver
from csea_ros.hardware.epos import (
    EposConfig,
    EposDriver,
    EposFaultError,
    EposSdoError,
    EposStateError,
)
from csea_ros.hardware.epos_od import DriveState
from csea_ros.hardware.sim_epos import SimEpos
from csea_ros.hardware.units import DriveScaling

SDO_RX = 0x601
RPDO1 = 0x201


def sdo_writes(sniffer: Sniffer) -> list[tuple[int, int, bytes]]:
    """(index, subindex, data) of every expedited SDO download request to node 1, in order."""
    out = []
    for data in sniffer.with_id(SDO_RX):
        cmd = data[0]
        if cmd & 0xE0 == 0x20 and cmd & 0x02:  # initiate download, expedited
            size = 4 - ((cmd >> 2) & 0x3) if cmd & 0x01 else 4
            index, sub = struct.unpack_from('<HB', data, 1)
            out.append((index, sub, data[4:4 + size]))
    return out


def test_bring_up_frames(driver: EposDriver, sim: SimEpos, sniffer: Sniffer) -> None:
    driver.bring_up()
    assert sim.state is DriveState.OPERATION_ENABLED
    assert sim.nmt_state == 'OPERATIONAL'
    assert sim.mode == eod.MODE_CURRENT
    frames = sniffer.drain()
    ids = [m.arbitration_id for m in frames]
    # boot-up of the drive, then NMT enter pre-operational for node 1 from the master
    assert bytes(frames[ids.index(0x701)].data) == b'\x00'
    nmt = [bytes(m.data) for m in frames if m.arbitration_id == 0x000]
    assert nmt == [b'\x80\x01', b'\x01\x01']
    writes = sdo_writes(sniffer)
    w = {(i, s): d for i, s, d in writes}
    assert w[(0x6060, 0)] == struct.pack('<b', -3)
    assert w[(0x6410, 1)] == struct.pack('<H', 3470)
    assert w[(0x6410, 2)] == struct.pack('<H', 6940)
    assert w[(0x2210, 1)] == struct.pack('<H', 1000)
    assert w[(0x1017, 0)] == struct.pack('<H', 20)
    assert w[(0x1016, 1)] == struct.pack('<I', 0x7F << 16 | 400)
    assert w[(0x2078, 2)] == struct.pack('<H', 0xF000)
    # PDO mapping, transmission type 1 = on SYNC
    assert w[(0x1600, 1)] == struct.pack('<I', 0x20300010)
    assert w[(0x1600, 2)] == struct.pack('<I', 0x60400010)
    assert w[(0x1600, 3)] == struct.pack('<I', 0x20780110)
    assert w[(0x1A00, 1)] == struct.pack('<I', 0x60410010)
    assert w[(0x1A00, 2)] == struct.pack('<I', 0x60640020)
    assert w[(0x1A01, 1)] == struct.pack('<I', 0x606C0020)
    assert w[(0x1A01, 2)] == struct.pack('<I', 0x60780010)
    assert w[(0x1400, 2)] == b'\x01' and w[(0x1800, 2)] == b'\x01' and w[(0x1801, 2)] == b'\x01'
    assert w[(0x1800, 1)] == struct.pack('<I', 0x181)
    assert w[(0x1801, 1)] == struct.pack('<I', 0x281)
    assert w[(0x1802, 1)] == struct.pack('<I', 0x80000381)  # unused PDOs disabled
    # controlword: disable voltage (motor data only while disabled), fault reset edge, then
    # Shutdown -> Switch On -> Enable Operation
    cws = [struct.unpack('<H', d)[0] for i, s, d in writes if i == 0x6040]
    assert cws == [0x0000, 0x0000, 0x0080, 0x0000, 0x0006, 0x0007, 0x000F]
    # order: mapping done before NMT start; power stage enabled after NMT start, last
    sdo_idx = [k for k, m in enumerate(frames) if m.arbitration_id == SDO_RX]
    start_idx = next(k for k, m in enumerate(frames) if m.arbitration_id == 0 and
                     bytes(m.data) == b'\x01\x01')
    mapping_idx = [k for k in sdo_idx if 0x1400 <= struct.unpack_from('<H', frames[k].data, 1)[0]
                   <= 0x1BFF]
    cw_enable_idx = [k for k in sdo_idx if bytes(frames[k].data[1:5]) == b'\x40\x60\x00\x0f']
    assert max(mapping_idx) < start_idx < cw_enable_idx[0]
    # heartbeats both ways: drive 0x701 (pre-op 0x7F, later operational 0x05), master 0x77F
    hb = [bytes(m.data) for m in sniffer.drain() if m.arbitration_id == 0x701]
    assert b'\x7f' in hb
    assert wait_for(lambda: b'\x05' in sniffer.with_id(0x701))
    assert b'\x05' in sniffer.with_id(0x77F)


def test_cycle_torque_in_feedback_out(driver: EposDriver, sim: SimEpos, shaft: RigidShaft,
                                      sniffer: Sniffer, scaling: DriveScaling) -> None:
    driver.bring_up()
    sniffer.clear()
    torque_nm = 2.0
    setpoint_ma = round(torque_nm / (0.0369 * 160) * 1000)  # 339 mA
    n = 20
    feedback = [driver.cycle(torque_nm) for _ in range(n)]
    assert all(fb.fresh and fb.state is DriveState.OPERATION_ENABLED for fb in feedback)
    # RPDO1: setpoint INT16 mA, controlword 0x000F, outputs 0; one SYNC (empty) per cycle
    rpdos = sniffer.with_id(RPDO1)
    assert rpdos[-1] == struct.pack('<hHH', setpoint_ma, 0x000F, 0)
    assert len([d for d in sniffer.with_id(0x080)]) == n
    assert all(d == b'' for d in sniffer.with_id(0x080))
    assert len(sniffer.with_id(0x181)) == n and len(sniffer.with_id(0x281)) == n
    # torque at the shaft through the units module: mA * k_tau * i_G
    expected_torque = setpoint_ma * 0.0369 * 160 / 1000
    assert shaft.torques_nm[-1] == pytest.approx(expected_torque, rel=1e-12)
    assert feedback[-1].current_ma == setpoint_ma
    assert feedback[-1].motor_torque_nm == pytest.approx(expected_torque, rel=1e-12)
    # feedback k = state at SYNC k, i.e. after k-1 periods with the torque
    a = expected_torque / shaft.inertia_kg_m2
    dt = 0.001
    k = n - 1
    theta = a * dt * dt * k * (k + 1) / 2
    omega = a * dt * k
    res = 2 * math.pi / (4000 * 160)
    assert feedback[-1].position_quadcounts == round(theta / res)
    assert feedback[-1].actuator_angle_rad == pytest.approx(round(theta / res) * res)
    # 0x606C counts whole quadcounts per ms: 60000 / 4000 = 15 rpm steps at 1000 lines
    rpm = round(omega * 160 * 60 / (2 * math.pi) / 15) * 15
    assert feedback[-1].velocity_rpm == rpm
    assert feedback[-1].actuator_velocity_rad_s == pytest.approx(rpm * 2 * math.pi / 60 / 160)
    # a known shaft state comes back with the right scaling and quantisation
    shaft.set_state(1.0, 0.5)
    fb = driver.cycle(0.0)
    assert fb.position_quadcounts == round(1.0 / res) == 101859
    assert abs(fb.actuator_angle_rad - 1.0) <= res / 2
    assert fb.velocity_rpm == 765  # 763.9 rpm -> 51 quadcounts / ms
    assert fb.actuator_velocity_rad_s == pytest.approx(765 * 2 * math.pi / 60 / 160)


def test_current_clamped_to_peak_limit(driver: EposDriver, sim: SimEpos) -> None:
    driver.bring_up()
    driver.cycle(1000.0)
    fb = driver.cycle(1000.0)
    assert fb.current_ma == 6940
    assert sim.current_actual_ma == 6940


def test_orderly_shutdown(driver: EposDriver, sim: SimEpos, sniffer: Sniffer) -> None:
    driver.bring_up()
    driver.cycle(1.0)
    sniffer.clear()
    driver.close()
    frames = sniffer.drain()
    rpdo = [bytes(m.data) for m in frames if m.arbitration_id == RPDO1]
    assert rpdo == [struct.pack('<hHH', 0, 0x0006, 0)]
    writes = [(i, s, d) for i, s, d in sdo_writes(sniffer)]
    assert (0x2030, 0, b'\x00\x00') in writes
    assert (0x6040, 0, b'\x06\x00') in writes
    assert (0x1016, 1, b'\x00\x00\x00\x00') in writes
    nmt = [bytes(m.data) for m in frames if m.arbitration_id == 0]
    assert nmt == [b'\x80\x01']
    assert sim.state is DriveState.READY_TO_SWITCH_ON
    assert sim.nmt_state == 'PRE-OPERATIONAL'
    assert sim.current_actual_ma == 0
    time.sleep(0.5)  # master heartbeat stopped, consumer off: no heartbeat fault on the drive
    assert sim.state is DriveState.READY_TO_SWITCH_ON


def test_emcy_over_current_named_and_safe(driver: EposDriver, sim: SimEpos,
                                          sniffer: Sniffer) -> None:
    driver.bring_up()
    driver.cycle(3.0)
    sniffer.clear()
    sim.inject_fault(0x2310)
    assert wait_for(lambda: driver.in_safe_state)
    assert driver.fault is not None
    assert driver.fault.code == 0x2310 and driver.fault.name == 'over-current'
    assert driver.fault.source == 'emcy'
    emcy = sniffer.with_id(0x81)
    assert emcy[0][:3] == b'\x10\x23\x02'  # code LE, error register: current (EPOS table)
    with pytest.raises(EposFaultError, match='over-current'):
        driver.cycle(3.0)
    assert sim.current_actual_ma == 0
    assert sim.state is DriveState.FAULT
    # recovery: fault reset (bit 7 edge) and enable again
    driver.fault_reset()
    driver.enable()
    fb = driver.cycle(1.0)
    assert fb.state is DriveState.OPERATION_ENABLED


def test_drive_heartbeat_loss_detected_within_consumer_time(
        driver: EposDriver, sim: SimEpos, config: EposConfig) -> None:
    driver.bring_up()
    driver.cycle(0.0)
    sim.stop_heartbeat()
    deadline = time.monotonic() + 2.0
    while driver.fault is None and time.monotonic() < deadline:  # the control loop runs on
        try:
            driver.cycle(0.0)
        except EposFaultError:
            break
        time.sleep(0.001)
    fault = driver.fault
    assert fault is not None and fault.source == 'heartbeat'
    assert driver._hb_last_s is not None
    detection_s = fault.stamp_s - driver._hb_last_s
    # monitor period 10 ms; allow for the shared machine's scheduling stalls
    assert config.heartbeat_consumer_time_s < detection_s < config.heartbeat_consumer_time_s + 0.15
    assert wait_for(lambda: driver.in_safe_state)
    with pytest.raises(EposFaultError, match='heartbeat lost'):
        driver.cycle(1.0)
    # the master stopped its own heartbeat, so the drive's consumer switched it off (0x8130)
    assert wait_for(lambda: sim.state is DriveState.FAULT, 1.0)
    assert 0x8130 in sim.emcys_sent


def test_hung_control_loop_switches_the_drive_off(driver: EposDriver, sim: SimEpos,
                                                  config: EposConfig) -> None:
    """The loop stops cycling while the process (and every other thread) lives: the master
    heartbeat must stop with it, so the drive's consumer 0x1016 zeroes the current."""
    driver.bring_up()
    hang, release = threading.Event(), threading.Event()
    stopped_at_s: list[float] = []

    def control_loop() -> None:
        while not hang.is_set():
            driver.cycle(1.0)
            time.sleep(0.001)
        stopped_at_s.append(time.monotonic())
        release.wait(5.0)  # hung, not dead

    loop = threading.Thread(target=control_loop, daemon=True)
    loop.start()
    try:
        # cycling alone keeps the drive up for longer than the consumer time
        time.sleep(2 * config.heartbeat_consumer_time_s)
        assert sim.state is DriveState.OPERATION_ENABLED and sim.current_actual_ma > 0
        hang.set()
        assert wait_for(lambda: bool(stopped_at_s), 1.0)
        assert wait_for(lambda: sim.current_actual_ma == 0,
                        config.heartbeat_consumer_time_s + 1.0)
        off_after_s = time.monotonic() - stopped_at_s[0]
    finally:
        release.set()
        loop.join(2.0)
    # the last heartbeat left at most one period before the loop stopped; the sim's consumer
    # checks every 2 ms; 0.15 s for the shared machine's scheduling stalls
    consumer_s = config.heartbeat_consumer_time_s
    assert consumer_s - config.heartbeat_period_s - 0.01 < off_after_s < consumer_s + 0.15
    assert sim.state is DriveState.FAULT and 0x8130 in sim.emcys_sent
    assert wait_for(lambda: driver.fault is not None and driver.fault.code == 0x8130, 1.0)


def test_sdo_abort_is_a_clear_error_and_safe_state(driver: EposDriver, sim: SimEpos) -> None:
    sim.abort_sdo_on(0x6410, 1, 0x06090030)
    with pytest.raises(EposSdoError) as info:
        driver.bring_up()
    assert info.value.abort_code == 0x06090030
    assert info.value.index == 0x6410 and info.value.subindex == 1
    assert 'value range of parameter exceeded' in str(info.value)
    assert driver.in_safe_state and driver.fault is not None
    assert sim.state is not DriveState.OPERATION_ENABLED and sim.current_actual_ma == 0
    with pytest.raises(EposFaultError):
        driver.cycle(1.0)


def test_drive_never_enabled_times_out(driver: EposDriver, sim: SimEpos,
                                       config: EposConfig) -> None:
    sim.refuse_enable = True
    t0 = time.monotonic()
    with pytest.raises(EposStateError, match=r'Enable Operation.*operation enabled'):
        driver.bring_up()
    assert time.monotonic() - t0 < config.state_timeout_s + 1.0
    assert driver.in_safe_state
    assert sim.state is DriveState.READY_TO_SWITCH_ON  # Shutdown written by the safe state
    assert sim.current_actual_ma == 0


def test_non_finite_torque_refused(driver: EposDriver, sim: SimEpos) -> None:
    driver.bring_up()
    driver.cycle(2.0)
    with pytest.raises(EposFaultError, match='non-finite'):
        driver.cycle(float('nan'))
    assert sim.current_actual_ma == 0 and sim.state is DriveState.READY_TO_SWITCH_ON


def test_missing_feedback_becomes_fault(driver: EposDriver, sim: SimEpos) -> None:
    driver.bring_up()
    driver.cycle(0.5)
    sim.mute_tpdo = True
    first = driver.cycle(0.5)
    assert not first.fresh
    driver.cycle(0.5)
    with pytest.raises(EposFaultError, match='no TPDO'):
        driver.cycle(0.5)


@pytest.mark.parametrize('policy, expected', [('release', False), ('engage', True)])
def test_brake_output_and_safe_state_policy(driver: EposDriver, sim: SimEpos, shaft: RigidShaft,
                                            sniffer: Sniffer, policy: str,
                                            expected: bool) -> None:
    brake = BrakeDriver(driver, output='A', safe_state_policy=policy, engage_delay_s=0.0)
    driver.bring_up()
    sniffer.clear()
    brake.engage()
    assert brake.output_confirmed is False  # commanded, drive not yet told
    driver.cycle(0.0)
    assert sniffer.with_id(RPDO1)[-1] == struct.pack('<hHH', 0, 0x000F, 0x8000)
    assert sim.brake_engaged and shaft.brake_log[-1] is True
    driver.cycle(0.0)  # TPDO2 now carries the output read-back
    assert brake.output_confirmed is True and brake.holding
    assert brake.reported_engaged is True
    sim.inject_fault(0x4210)
    assert wait_for(lambda: driver.in_safe_state)
    assert driver.fault is not None and driver.fault.name == 'over-temperature'
    assert sim.brake_engaged is expected
    assert brake.commanded_engaged is expected and brake.output_confirmed is True


def test_scaling_mismatch_is_visible(channel: str, sniffer: Sniffer) -> None:
    """A master told the wrong encoder lines reports a wrong angle: scaling is not hidden."""
    shaft = RigidShaft()
    shaft.set_state(0.5, 0.0)
    sim = SimEpos(channel, shaft, scaling=DriveScaling(encoder_lines_per_rev=500)).start()
    drv = EposDriver(EposConfig(channel=channel, heartbeat_consumer_time_s=0.4,
                                feedback_timeout_s=0.25))
    try:
        drv.bring_up()
        fb = drv.cycle(0.0)
        assert fb.actuator_angle_rad == pytest.approx(0.25, abs=1e-4)
    finally:
        drv.close()
        sim.stop()


def test_sim_drive_rejects_bad_writes(driver: EposDriver, sim: SimEpos) -> None:
    driver.bring_up()
    with pytest.raises(EposSdoError) as info:
        driver.sdo_write(0x6060, 0, 7)  # no mode 7 on the EPOS
    assert info.value.abort_code == 0x06090030
    with pytest.raises(EposSdoError) as info:
        driver.sdo_write(0x1A00, 0, 0)  # remap while operational
    assert info.value.abort_code == 0x0F00FFC0  # maxon: wrong NMT state
    assert 'wrong NMT state' in str(info.value)
    with pytest.raises(EposSdoError) as info:
        driver.sdo_write(0x6041, 0, 0)  # statusword is read-only
    assert info.value.abort_code == 0x06010002
    assert sim.mode == eod.MODE_CURRENT and sim.state is DriveState.OPERATION_ENABLED


def test_no_drive_on_the_bus(config: EposConfig, sniffer: Sniffer) -> None:
    drv = EposDriver(config)
    try:
        with pytest.raises(EposSdoError, match='no SDO response'):
            drv.bring_up()
        assert drv.in_safe_state and drv.fault is not None and drv.fault.source == 'bring-up'
    finally:
        drv.close()


def test_statusword_decoding() -> None:
    assert eod.decode_state(0x0140) is DriveState.SWITCH_ON_DISABLED
    assert eod.decode_state(0x0121) is DriveState.READY_TO_SWITCH_ON
    assert eod.decode_state(0x0123) is DriveState.SWITCHED_ON
    assert eod.decode_state(0x0137) is DriveState.OPERATION_ENABLED
    assert eod.decode_state(0x0108) is DriveState.FAULT
    assert eod.decode_state(0x1_0000) is DriveState.UNKNOWN
    assert eod.current_limit_active(0x0937)
    assert eod.emcy_name(0x2310) == 'over-current'
    assert eod.emcy_name(0x8611) == 'following error'
    assert eod.emcy_name(0x4299).startswith('temperature')


def test_config_validation_names_field(channel: str) -> None:
    with pytest.raises(ValueError, match='node_id'):
        EposConfig(channel=channel, node_id=0)
    with pytest.raises(ValueError, match='heartbeat_consumer_time_s'):
        EposConfig(channel=channel, heartbeat_period_s=0.1, heartbeat_consumer_time_s=0.05)
    with pytest.raises(ValueError, match='safe_state_policy'):
        BrakeDriver(EposDriver(EposConfig(channel=channel)), safe_state_policy='hold')


def test_pdo_mapping_abort_names_the_pdo(driver: EposDriver, sim: SimEpos) -> None:
    sim.abort_sdo_on(0x1A01, 2, 0x06040041)
    with pytest.raises(EposSdoError, match='cannot be mapped') as info:
        driver.bring_up()
    assert info.value.index == 0x1801
    assert sim.state is not DriveState.OPERATION_ENABLED and sim.nmt_state == 'PRE-OPERATIONAL'
