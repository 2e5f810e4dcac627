"""A simulated EPOS 24/5 on python-can's ``virtual`` bus, speaking real CANopen frames.

The drive is a :class:`canopen.LocalNode` on its own :class:`canopen.Network` attached to the same
virtual channel as the master (the pattern of python-canopen's own ``test/test_local.py``; Linux
vcan is not available on the test machines).  What it does:

- object dictionary: :func:`csea_ros.hardware.epos_od.build_epos_od` (shared with the master);
- NMT slave (boot-up frame, pre-operational / operational / stopped), heartbeat producer 0x1017
  (canopen's ``NmtSlave``), heartbeat consumer 0x1016 sub 1 watching the master (loss while
  enabled -> EMCY 0x8130 and FAULT);
- DSP-402 state machine driven by controlword 0x6040 writes (SDO or RPDO), fault reset on the
  rising edge of bit 7, statusword 0x6041 per :data:`~.epos_od.STATUSWORD_OF_STATE`;
- modes of operation 0x6060 (invalid values -> SDO abort 0x06090030), display 0x6061;
- its own PDO engine configured by whatever the master wrote to 0x1400..0x1BFF (mapping checked:
  non-mappable object -> abort 0x06040041, > 64 bit -> 0x06040042, remap while operational ->
  0x08000022).  A ``LocalNode`` does not answer SYNC by itself, so the drive subscribes to 0x80;
- on each SYNC (lockstep; ``cycle_period_s`` of simulated time per SYNC, wall time is ignored):
  (1) apply the RPDO data latched since the last SYNC (setpoint, controlword, outputs),
  (2) transmit the TPDOs with the state AT this SYNC, (3) advance the ``shaft`` by one period
  with the current now in force.  So the feedback of SYNC k shows the effect of setpoint k-1,
  as on a real drive that samples and applies at SYNC;
- current mode -3: current actual = setpoint clamped to 0x6410 sub 2 (ideal current loop);
  torque at the gear output through :class:`~.units.DriveScaling` (the same module the master
  uses); position quantised to quadcounts, velocity reported in integer rpm;
- digital outputs 0x2078 (sub 1 state, sub 2 mask; polarity sub 3 is stored but ignored): the
  configured brake output energised = brake engaged (KEB COMBINORM, energised = locked);
- fault injection: :meth:`SimEpos.inject_fault` (EMCY + FAULT, e.g. 0x2310 over-current),
  :meth:`SimEpos.stop_heartbeat` / :meth:`SimEpos.resume_heartbeat`,
  :attr:`SimEpos.persistent_fault` (fault reset refused while set),
  :attr:`SimEpos.refuse_enable`, :meth:`SimEpos.abort_sdo_on`,
  :attr:`SimEpos.mute_tpdo` (stop answering SYNC).
"""

from __future__ import annotations

import collections
import logging
import random
import threading
import time
from dataclasses import dataclass

import can
import canopen
from canopen.sdo import SdoAbortedError

from csea_ros.hardware import epos_od as eod
from csea_ros.hardware.epos_od import DriveState
from csea_ros.hardware.interfaces import Shaft
from csea_ros.hardware.units import DriveScaling

logger = logging.getLogger(__name__)

_NMT_OPERATIONAL = 5
_NMT_PRE_OPERATIONAL = 127
_NMT_RESET_NODE = 0x81
_NMT_ENTER_PRE_OPERATIONAL = 0x80

_NMT_RESET_COMMUNICATION = 0x82


@dataclass(frozen=True)
class FirmwareProfile:
    """What a firmware version of the EPOS does differently (firmware specification, firmware
    version history).

    Attributes:
        software_version: 0x2003 sub 1.
        hardware_version: 0x2003 sub 2 (621xh = EPOS 24/5).
        application_number: 0x2003 sub 3 (non-zero: application specific firmware).
        tpdo_loss_probability: chance that a TPDO is silently not sent (before 2033h: "sporadic
            losing of TxSDO, RxPDO or TxPDO" at higher bus load), seeded.
    """

    software_version: int
    hardware_version: int = eod.HARDWARE_EPOS_24_5 | 0x1
    application_number: int = 0
    tpdo_loss_probability: float = 0.0

    @property
    def heartbeat_consumer(self) -> bool:
        """0x1016 exists and the PDO COB-ID valid bit is evaluated (from 2030h)."""
        return self.software_version >= eod.FIRMWARE_HEARTBEAT_CONSUMER

    @property
    def i2t_status_bit(self) -> bool:
        """Statusword bit 11 "internal limit active" (from 2032h)."""
        return self.software_version >= eod.FIRMWARE_I2T_STATUS_BIT


#: Firmware profiles of the simulated drive, by software version name.
FIRMWARE_PROFILES: dict[str, FirmwareProfile] = {
    '2024h': FirmwareProfile(0x2024, hardware_version=0x6210, tpdo_loss_probability=0.01),
    '2030h': FirmwareProfile(0x2030, tpdo_loss_probability=0.01),
    '2032h': FirmwareProfile(0x2032, tpdo_loss_probability=0.01),
    '2033h': FirmwareProfile(0x2033),
    '2033h-70/10': FirmwareProfile(0x2033, hardware_version=0x6410),
}

#: Objects that may only change while the power stage is disabled ("changes are only in
#: disable state supported"); a change of the sensor ones raises 0x7320 until a fault reset.
_DISABLED_ONLY = {(eod.MOTOR_TYPE, 0), (eod.MOTOR_DATA, eod.MOTOR_POLE_PAIRS_SUB),
                  (eod.MISC_CONFIG, 0), (eod.ENCODER, eod.ENCODER_PULSE_NUMBER_SUB),
                  (eod.ENCODER, eod.ENCODER_SENSOR_TYPE_SUB)}
_SENSOR_OBJECTS = {(eod.ENCODER, eod.ENCODER_PULSE_NUMBER_SUB),
                   (eod.ENCODER, eod.ENCODER_SENSOR_TYPE_SUB)}
#: Receive-only objects: the EDS (maxon-70_10.eds, access "rww") does not allow them in a TPDO,
#: although the firmware specification's TPDO mapping tables list 0x2078 sub 1.
_EDS_RECEIVE_ONLY = {(eod.DIGITAL_OUTPUTS, eod.DIGITAL_OUTPUTS_STATE_SUB)}
#: Objects only a TPDO may carry (read-only actual values and the statusword).
_TRANSMIT_ONLY = {(eod.STATUSWORD, 0), (eod.POSITION_ACTUAL, 0), (eod.VELOCITY_ACTUAL, 0),
                  (eod.CURRENT_ACTUAL, 0)}
_RECEIVE_ONLY = {(eod.CURRENT_SETPOINT, 0), (eod.CONTROLWORD, 0)}
#: Statusword of "Measure Init" (x1xx xxx1 x011 0011): the drive measures the motor at its first
#: enable after power-on before reaching Operation Enabled.
_STATUSWORD_MEASURE_INIT = 0x4133


class SimEpos:
    """Simulated EPOS drive with a pluggable :class:`~.interfaces.Shaft`.

    Args:
        channel: python-can virtual channel name (shared with the master and any sniffer).
        shaft: mechanics driven by the output torque; see :class:`~.interfaces.Shaft`.
        node_id: CANopen node id of the drive (1..127).
        scaling: PHYSICAL truth of the simulated axis (encoder lines, gear, k_tau).  The
            master's scaling should match; a mismatch shows up as wrong SI values.
        cycle_period_s: simulated time advanced per SYNC (lockstep), default 1 ms.
        brake_output_bit: bit of 0x2078 sub 1 wired to the brake MOSFET (15 = output A).
        tpdo_delay_s: wall time from a SYNC to the first TPDO answering it (the drive's
            response time plus the bus; 0 = sent from the SYNC callback).
        tpdo_jitter_s: each TPDO frame is delayed by a further uniform random 0..jitter (seeded
            by ``seed``); frames still leave in order, as from one CAN controller's queue.
        firmware: a :data:`FIRMWARE_PROFILES` name or a :class:`FirmwareProfile`.
        eds_strict: PDO mappability as the EDS has it (0x2078 sub 1 receive-only) instead of the
            firmware specification's tables.
        motor_pole_pairs, motor_type: the PHYSICAL motor (EC 45 flat: 8 pole pairs, EC motor
            10); a drive configured otherwise fails commutation at enable (0xFF08).
        commissioned: start with the drive holding the physical configuration (encoder lines,
            pole pairs, current limits of ``scaling``) instead of maxon's factory defaults
            (pole pairs 1, encoder 500 lines, motor type 10).
        measure_init_s: duration of "Measure Init" at the first enable after power-on.
    """

    def __init__(
        self,
        channel: str,
        shaft: Shaft,
        node_id: int = 1,
        scaling: DriveScaling | None = None,
        cycle_period_s: float = 0.001,
        brake_output_bit: int = 15,
        tpdo_delay_s: float = 0.0,
        tpdo_jitter_s: float = 0.0,
        seed: int = 0,
        firmware: str | FirmwareProfile = '2033h',
        eds_strict: bool = False,
        motor_pole_pairs: int = 8,
        motor_type: int = 10,
        commissioned: bool = False,
        measure_init_s: float = 0.0,
    ) -> None:
        if not cycle_period_s > 0:
            raise ValueError(f'cycle_period_s must be > 0, got {cycle_period_s!r}')
        if not 0 <= brake_output_bit <= 15:
            raise ValueError(f'brake_output_bit must be in 0..15, got {brake_output_bit!r}')
        if not tpdo_delay_s >= 0 or not tpdo_jitter_s >= 0:
            raise ValueError('tpdo_delay_s and tpdo_jitter_s must be >= 0')
        self.tpdo_delay_s = float(tpdo_delay_s)
        self.tpdo_jitter_s = float(tpdo_jitter_s)
        self._rng = random.Random(seed)
        self._tx_queue: collections.deque[tuple[float, int, bytes]] = collections.deque()
        self._tx_cond = threading.Condition()
        self._tx_last_due_s = 0.0
        self._tx_thread: threading.Thread | None = None
        #: (SYNC number, COB-ID, payload) of every TPDO answering a SYNC, in SYNC order.
        self.tpdo_log: list[tuple[int, int, bytes]] = []
        self.channel = channel
        self.shaft = shaft
        self.node_id = node_id
        self.scaling = scaling or DriveScaling()
        self.cycle_period_s = float(cycle_period_s)
        self.brake_output_mask = 1 << brake_output_bit
        #: Digital output (1..4) whose pin drives the brake MOSFET: with the factory 0x2079
        #: (output n = function 16 - n) the one that carries ``brake_output_bit``.
        self.brake_output_pin = 16 - brake_output_bit if 12 <= brake_output_bit <= 15 else 1
        self.firmware = (FIRMWARE_PROFILES[firmware] if isinstance(firmware, str)
                         else firmware)
        self.eds_strict = bool(eds_strict)
        self.motor_pole_pairs = int(motor_pole_pairs)
        self.motor_type = int(motor_type)
        self.measure_init_s = float(measure_init_s)
        self._measure_init_done = measure_init_s <= 0
        self._measure_init_until_s: float | None = None
        self.object_dictionary = eod.build_epos_od(node_id)
        self._commissioned = bool(commissioned)

        # --- fault-injection switches (tests set these directly)
        #: When True, Enable Operation leaves the drive in Switched On.
        self.refuse_enable: bool = False
        #: When True, SYNC is ignored (no TPDOs, no RPDO application, shaft frozen).
        self.mute_tpdo: bool = False
        #: When set to an EMCY code, the cause of that fault persists: a fault reset (rising
        #: edge of controlword bit 7) re-enters FAULT with the same EMCY instead of clearing it.
        self.persistent_fault: int | None = None
        self._sdo_aborts: dict[tuple[int, int], int] = {}
        #: Writes accepted per (index, subindex), for tests ("write only what differs").
        self.sdo_writes: list[tuple[int, int, int]] = []
        self._heartbeat_stopped = False

        # --- drive state
        self._lock = threading.RLock()
        self._state = DriveState.SWITCH_ON_DISABLED
        self._controlword = 0
        self._mode = eod.MODE_PROFILE_POSITION
        self._setpoint_ma = 0
        self._current_ma = 0
        self._outputs = 0
        self._output_mask = 0
        self._error_register = 0
        self._error_history: list[int] = []
        self._sync_count = 0
        self._latched_rpdo: dict[int, bytes] = {}
        self._rpdo_cobs: dict[int, int] = {}
        #: (monotonic time of last master heartbeat or None, consumer time s, master node id)
        self._hb_consumer: tuple[float | None, float, int] | None = None

        #: Counters for tests and diagnostics.
        self.syncs_received = 0
        self.rpdos_received = 0
        self.emcys_sent: list[int] = []

        self.network: canopen.Network | None = None
        self.node: canopen.LocalNode | None = None
        self._monitor: threading.Thread | None = None
        self._stop = threading.Event()

    # ------------------------------------------------------------------ lifecycle
    def start(self) -> SimEpos:
        """Connect to the virtual bus, send the boot-up frame and enter pre-operational."""
        bus = can.Bus(interface='virtual', channel=self.channel, receive_own_messages=False)
        self.network = canopen.Network(bus)
        # notifier wake-up period: bounds how long disconnect() waits (default 1 s)
        self.network.NOTIFIER_CYCLE = 0.1
        self.network.connect()
        self.node = canopen.LocalNode(self.node_id, self.object_dictionary)
        self.network.add_node(self.node)
        if self._commissioned:
            sc = self.scaling
            for (index, sub), value in {
                (eod.ENCODER, eod.ENCODER_PULSE_NUMBER_SUB): int(sc.encoder_lines_per_rev),
                (eod.MOTOR_DATA, eod.MOTOR_POLE_PAIRS_SUB): self.motor_pole_pairs,
                (eod.MOTOR_DATA, eod.MOTOR_CONTINUOUS_CURRENT_SUB):
                    int(sc.continuous_current_limit_ma),
                (eod.MOTOR_DATA, eod.MOTOR_OUTPUT_CURRENT_LIMIT_SUB):
                    int(sc.output_current_limit_ma),
                (eod.MOTOR_TYPE, 0): self.motor_type,
            }.items():
                self._store(index, sub, value)
        self.node.add_read_callback(self._on_read)
        self.node.add_write_callback(self._on_write)
        self.network.subscribe(0x000, self._on_nmt)
        self.network.subscribe(0x80, self._on_sync)
        self._refresh_rpdo_subscriptions()
        self.node.nmt.send_command(_NMT_RESET_NODE)  # state 0 -> boot-up frame 0x700+id [0]
        self.node.nmt.send_command(_NMT_ENTER_PRE_OPERATIONAL)
        self._stop.clear()
        self._monitor = threading.Thread(target=self._monitor_loop, daemon=True,
                                         name=f'sim-epos-{self.node_id}-hb')
        self._monitor.start()
        self._tx_thread = threading.Thread(target=self._tx_loop, daemon=True,
                                           name=f'sim-epos-{self.node_id}-tx')
        self._tx_thread.start()
        return self

    def stop(self) -> None:
        """Stop all tasks and leave the bus (simulates unplugging the drive)."""
        self._stop.set()
        with self._tx_cond:
            self._tx_cond.notify_all()
        if self._monitor is not None:
            self._monitor.join(timeout=1.0)
        if self._tx_thread is not None:
            self._tx_thread.join(timeout=1.0)
        if self.node is not None:
            self.node.nmt.stop_heartbeat()
        if self.network is not None:
            self.network.disconnect()
        self.network = None

    def __enter__(self) -> SimEpos:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # ------------------------------------------------------------------ observers
    @property
    def state(self) -> DriveState:
        """DSP-402 state of the simulated drive."""
        return self._state

    @property
    def statusword(self) -> int:
        """Statusword the drive reports now."""
        if self._measure_init_until_s is not None:
            return _STATUSWORD_MEASURE_INIT
        word = eod.STATUSWORD_OF_STATE[self._state]
        if self._current_limit_active() and self.firmware.i2t_status_bit:
            word |= eod.SW_INTERNAL_LIMIT_BIT
        return word

    @property
    def nmt_state(self) -> str:
        """NMT state name of the drive."""
        assert self.node is not None
        return self.node.nmt.state

    @property
    def mode(self) -> int:
        """Mode of operation in force."""
        return self._mode

    @property
    def current_actual_ma(self) -> int:
        """Motor current in force (mA)."""
        return self._current_ma

    @property
    def output_torque_nm(self) -> float:
        """Torque the motor applies at the gear output now (N m)."""
        return self.scaling.current_ma_to_output_torque_nm(self._current_ma)

    @property
    def digital_outputs(self) -> int:
        """Digital output state word (0x2078 sub 1 after masking)."""
        return self._outputs

    def output_pin_high(self, pin: int) -> bool:
        """Level of digital output ``pin`` (1..4): the state bit of the function 0x2079
        assigns to it, inverted when that function's polarity bit (0x2078 sub 3) is set."""
        function = self._data(eod.DIGITAL_OUTPUT_CONFIG, pin)
        bit = 1 << function
        polarity = self._data(eod.DIGITAL_OUTPUTS, eod.DIGITAL_OUTPUTS_POLARITY_SUB)
        return bool(self._outputs & bit) != bool(polarity & bit)

    @property
    def brake_engaged(self) -> bool:
        """The brake coil's pin is high (= KEB COMBINORM locked): what the brake really does,
        not the state word."""
        return self.output_pin_high(self.brake_output_pin)

    @property
    def position_quadcounts(self) -> int:
        """Position actual as the encoder counts it."""
        return self.scaling.output_rad_to_quadcounts(self.shaft.actuator_angle_rad)

    @property
    def velocity_rpm(self) -> int:
        """Velocity actual 0x606C in motor rpm as the EPOS measures it: whole quadcounts per
        ms (60000 / (4 lines) rpm steps, 15 rpm at 1000 lines) unless 0x2008 bit 3 selects the
        pulse-time measurement (then 1 rpm)."""
        rpm = self.scaling.output_rad_s_to_motor_rpm(self.shaft.actuator_velocity_rad_s)
        if self._data(eod.MISC_CONFIG, 0) & eod.MISC_CONFIG_PULSE_TIME_VELOCITY_BIT:
            return int(round(rpm))
        step_rpm = 60000.0 / (4 * self.scaling.encoder_lines_per_rev)
        return int(round(round(rpm / step_rpm) * step_rpm))

    @property
    def error_register(self) -> int:
        return self._error_register

    # ------------------------------------------------------------------ fault injection
    def inject_fault(self, code: int = 0x2310) -> None:
        """Raise a drive error: EMCY ``code`` (default over-current), current off, FAULT."""
        with self._lock:
            self._enter_fault(code)

    def stop_heartbeat(self) -> None:
        """Stop producing heartbeats (simulates a hung or disconnected drive)."""
        self._heartbeat_stopped = True
        if self.node is not None:
            self.node.nmt.stop_heartbeat()

    def resume_heartbeat(self) -> None:
        """Produce heartbeats again after :meth:`stop_heartbeat` (period from 0x1017)."""
        self._heartbeat_stopped = False
        if self.node is not None:
            period_ms = self._data(eod.PRODUCER_HEARTBEAT, 0)
            if period_ms > 0:
                self.node.nmt.start_heartbeat(period_ms)

    def stored(self, index: int, subindex: int = 0) -> int:
        """Value the drive holds for ``index:subindex`` (its own view, no SDO)."""
        with self._lock:
            return int(self._data(index, subindex))

    def preset(self, index: int, subindex: int, value: int) -> None:
        """Store ``value`` in the drive as if configured earlier (e.g. with EPOS Studio)."""
        with self._lock:
            self._store(index, subindex, value)

    def abort_sdo_on(self, index: int, subindex: int = 0, code: int = 0x06090030) -> None:
        """Answer every SDO read or write of ``index:subindex`` with abort ``code``."""
        self._sdo_aborts[(index, subindex)] = code

    def clear_sdo_aborts(self) -> None:
        self._sdo_aborts.clear()

    # ------------------------------------------------------------------ internals
    def _current_limit_active(self) -> bool:
        return abs(self._setpoint_ma) > self._limit_ma() and self._state is (
            DriveState.OPERATION_ENABLED
        )

    def _limit_ma(self) -> int:
        assert self.node is not None
        return self._data(eod.MOTOR_DATA, eod.MOTOR_OUTPUT_CURRENT_LIMIT_SUB)

    def _data(self, index: int, subindex: int) -> int:
        assert self.node is not None
        return self._decode(index, subindex, self.node.get_data(index, subindex))

    def _decode(self, index: int, subindex: int, data: bytes) -> int:
        # every object of the project's dictionary is an integer (epos_od.build_epos_od)
        var = self.object_dictionary[index]
        if not isinstance(var, canopen.objectdictionary.ODVariable):
            var = var[subindex]
        return int(var.decode_raw(data))

    def _send_emcy(self, code: int, register: int) -> None:
        self.emcys_sent.append(code)
        if self.node is not None and self.network is not None:
            try:
                self.node.emcy.send(code, register)
            except Exception as exc:  # bus gone: nothing to tell
                logger.warning('sim EPOS could not send EMCY 0x%04X: %s', code, exc)

    def _enter_fault(self, code: int) -> None:
        self._state = DriveState.FAULT
        self._measure_init_until_s = None
        self._setpoint_ma = 0
        self._current_ma = 0
        self._error_register = eod.emcy_error_register(code)
        self._error_history = ([code] + self._error_history)[:5]
        self._send_emcy(code, self._error_register)

    def _power_stage_update(self) -> None:
        if self._state is DriveState.OPERATION_ENABLED and self._mode == eod.MODE_CURRENT:
            limit = self._limit_ma()
            self._current_ma = max(-limit, min(limit, self._setpoint_ma))
        else:
            self._current_ma = 0

    def _apply_controlword(self, cw: int) -> None:
        previous = self._controlword
        self._controlword = cw
        state = self._state
        rising_reset = bool(cw & eod.CW_FAULT_RESET_BIT) and not previous & eod.CW_FAULT_RESET_BIT
        if state in (DriveState.FAULT, DriveState.FAULT_REACTION_ACTIVE):
            if rising_reset and self.persistent_fault is not None:
                self._enter_fault(self.persistent_fault)  # the cause is still there
            elif rising_reset and self._error_history and \
                    self._error_history[0] in eod.EMCY_NEEDS_RESET_COMMUNICATION:
                pass  # CAN passive: only NMT reset communication recovers
            elif rising_reset:
                self._state = DriveState.SWITCH_ON_DISABLED
                self._error_register = 0
                self._send_emcy(0x0000, 0)
            self._power_stage_update()
            return
        if cw & eod.CW_FAULT_RESET_BIT:
            return  # fault reset bit set outside FAULT: no state command (DSP-402)
        if cw & 0x0002 == 0:  # disable voltage
            self._state = DriveState.SWITCH_ON_DISABLED
        elif cw & 0x0006 == 0x0002:  # quick stop
            if state is DriveState.OPERATION_ENABLED:
                self._state = DriveState.QUICK_STOP_ACTIVE
            else:
                self._state = DriveState.SWITCH_ON_DISABLED
        elif cw & 0x0007 == 0x0006:  # shutdown
            if state in (
                DriveState.SWITCH_ON_DISABLED,
                DriveState.SWITCHED_ON,
                DriveState.OPERATION_ENABLED,
                DriveState.READY_TO_SWITCH_ON,
            ):
                self._state = DriveState.READY_TO_SWITCH_ON
        elif cw & 0x000F == 0x0007:  # switch on / disable operation
            if state in (DriveState.READY_TO_SWITCH_ON, DriveState.OPERATION_ENABLED,
                         DriveState.SWITCHED_ON):
                self._state = DriveState.SWITCHED_ON
        elif cw & 0x000F == 0x000F:  # enable operation
            if state in (DriveState.SWITCHED_ON, DriveState.QUICK_STOP_ACTIVE,
                         DriveState.OPERATION_ENABLED) and not self.refuse_enable:
                if state is not DriveState.OPERATION_ENABLED and not self._commutation_ok():
                    self._enter_fault(0xFF08)  # rotor angle not found: wrong motor data
                    return
                if not self._measure_init_done and self._measure_init_until_s is None:
                    self._measure_init_until_s = time.monotonic() + self.measure_init_s
                    return
                if self._measure_init_until_s is None:
                    self._state = DriveState.OPERATION_ENABLED
        self._power_stage_update()

    def _commutation_ok(self) -> bool:
        return (self._data(eod.MOTOR_DATA, eod.MOTOR_POLE_PAIRS_SUB) == self.motor_pole_pairs
                and self._data(eod.MOTOR_TYPE, 0) == self.motor_type)

    def _store(self, index: int, subindex: int, value: int) -> None:
        assert self.node is not None
        var = self.object_dictionary[index]
        if not isinstance(var, canopen.objectdictionary.ODVariable):
            var = var[subindex]
        self.node.data_store.setdefault(index, {})[subindex] = bytes(var.encode_raw(value))

    def _mappable(self, index: int, subindex: int, receive: bool) -> bool:
        var = self.object_dictionary[index]
        if not isinstance(var, canopen.objectdictionary.ODVariable):
            var = var[subindex]
        if not var.pdo_mappable:
            return False
        key = (index, subindex)
        if receive:
            return key not in _TRANSMIT_ONLY
        return key not in _RECEIVE_ONLY and not (self.eds_strict and key in _EDS_RECEIVE_ONLY)

    def _check_pdo_write(self, index: int, subindex: int, value: int) -> None:
        assert self.node is not None
        if self.node.nmt.state == 'OPERATIONAL':
            raise SdoAbortedError(0x0F00FFC0)  # maxon: wrong NMT state (remap in pre-op only)
        is_map = eod.RPDO_MAP <= index < eod.RPDO_MAP + eod.N_PDO or (
            eod.TPDO_MAP <= index < eod.TPDO_MAP + eod.N_PDO
        )
        if not is_map:
            return
        if subindex == 0:
            if value > eod.N_PDO_ENTRIES:
                raise SdoAbortedError(0x06090031)
            bits = 0
            for sub in range(1, value + 1):
                bits += self._data(index, sub) & 0xFF
            if bits > 64:
                raise SdoAbortedError(0x06040042)
        else:
            obj_index, obj_sub, bits = value >> 16, (value >> 8) & 0xFF, value & 0xFF
            if value == 0:
                return
            try:
                var = self.object_dictionary[obj_index]
                if not isinstance(var, canopen.objectdictionary.ODVariable):
                    var = var[obj_sub]
            except KeyError:
                raise SdoAbortedError(0x06040041) from None
            receive = eod.RPDO_MAP <= index < eod.RPDO_MAP + eod.N_PDO
            if not self._mappable(obj_index, obj_sub, receive) or len(var) != bits:
                raise SdoAbortedError(0x06040041)

    def _on_write(self, index: int, subindex: int, od: object, data: bytes) -> None:
        del od  # the canopen callback signature passes the OD entry; decode ourselves
        with self._lock:
            if (index, subindex) in self._sdo_aborts:
                raise SdoAbortedError(self._sdo_aborts[(index, subindex)])
            if index == eod.CONSUMER_HEARTBEAT and not self.firmware.heartbeat_consumer:
                raise SdoAbortedError(0x06020000)  # the object exists from 2030h
            value = self._decode(index, subindex, bytes(data))
            key = (index, subindex)
            if key in _DISABLED_ONLY:
                if self._state in (DriveState.OPERATION_ENABLED, DriveState.QUICK_STOP_ACTIVE):
                    raise SdoAbortedError(0x08000022)
                changed = self._data(index, subindex) != value
                if key == (eod.ENCODER, eod.ENCODER_PULSE_NUMBER_SUB) and not 16 <= value <= 7500:
                    raise SdoAbortedError(0x06090030)
                if key in _SENSOR_OBJECTS and changed:
                    # the position sensor supervision sees the changed resolution until reset
                    self._store(index, subindex, value)
                    self.sdo_writes.append((index, subindex, value))
                    self._enter_fault(0x7320)
                    return
            self.sdo_writes.append((index, subindex, value))
            if 0x1400 <= index <= 0x1BFF:
                self._check_pdo_write(index, subindex, value)
                if _is_rpdo_comm(index) and subindex == 1:
                    self._refresh_rpdo_subscriptions(index - eod.RPDO_COMM, value)
                return
            if index == eod.CONTROLWORD:
                self._apply_controlword(value)
            elif index == eod.MODES_OF_OPERATION:
                if value not in eod.VALID_MODES:
                    raise SdoAbortedError(0x06090030)
                self._mode = value
                self._power_stage_update()
            elif index == eod.CURRENT_SETPOINT:
                self._setpoint_ma = value
                self._power_stage_update()
            elif index == eod.DIGITAL_OUTPUTS and subindex == eod.DIGITAL_OUTPUTS_STATE_SUB:
                self._outputs = (self._outputs & ~self._output_mask) | (value & self._output_mask)
            elif index == eod.DIGITAL_OUTPUTS and subindex == eod.DIGITAL_OUTPUTS_MASK_SUB:
                self._output_mask = value
            elif index == eod.ERROR_HISTORY and subindex == 0:
                if value != 0:
                    raise SdoAbortedError(0x06090030)
                self._error_history = []
            elif index == eod.CONSUMER_HEARTBEAT and subindex == 1:
                time_ms, master = value & 0xFFFF, (value >> 16) & 0x7F
                self._hb_consumer = None if time_ms == 0 else (None, time_ms / 1000.0, master)
                if self.network is not None and time_ms:
                    self.network.subscribe(0x700 + master, self._on_master_heartbeat)
            elif index == eod.PRODUCER_HEARTBEAT and self._heartbeat_stopped:
                raise SdoAbortedError(0x08000020)

    def _on_read(self, index: int, subindex: int, od: object) -> int | None:
        del od
        with self._lock:
            if (index, subindex) in self._sdo_aborts:
                raise SdoAbortedError(self._sdo_aborts[(index, subindex)])
            if index == eod.CONSUMER_HEARTBEAT and not self.firmware.heartbeat_consumer:
                raise SdoAbortedError(0x06020000)
            if index == eod.VERSION:
                fw = self.firmware
                return {eod.VERSION_SOFTWARE_SUB: fw.software_version,
                        eod.VERSION_HARDWARE_SUB: fw.hardware_version,
                        eod.VERSION_APPLICATION_NUMBER_SUB: fw.application_number}.get(subindex, 0)
            if index == eod.STATUSWORD:
                return self.statusword
            if index == eod.MODES_OF_OPERATION_DISPLAY:
                return self._mode
            if index == eod.POSITION_ACTUAL:
                return self.position_quadcounts
            if index == eod.VELOCITY_ACTUAL:
                return self.velocity_rpm
            if index == eod.CURRENT_ACTUAL:
                return self._current_ma
            if index == eod.ERROR_REGISTER:
                return self._error_register
            if index == eod.DIGITAL_OUTPUTS and subindex == eod.DIGITAL_OUTPUTS_STATE_SUB:
                return self._outputs
            if index == eod.ERROR_HISTORY:
                if subindex == 0:
                    return len(self._error_history)
                if subindex <= len(self._error_history):
                    return self._error_history[subindex - 1]
                return 0
            return None

    def _refresh_rpdo_subscriptions(self, changed: int | None = None,
                                    new_cob: int | None = None) -> None:
        assert self.network is not None
        for cob in list(self._rpdo_cobs):
            self.network.unsubscribe(cob, self._on_rpdo)
        self._rpdo_cobs.clear()
        for n in range(eod.N_PDO):
            cob = new_cob if n == changed and new_cob is not None else self._data(
                eod.RPDO_COMM + n, 1
            )
            if not cob & eod.PDO_NOT_VALID:
                self._rpdo_cobs[cob & 0x7FF] = n
                self.network.subscribe(cob & 0x7FF, self._on_rpdo)

    def _mapping(self, map_index: int) -> list[tuple[int, int, int]]:
        entries = []
        for sub in range(1, self._data(map_index, 0) + 1):
            value = self._data(map_index, sub)
            entries.append((value >> 16, (value >> 8) & 0xFF, value & 0xFF))
        return entries

    def _on_rpdo(self, can_id: int, data: bytearray, timestamp: float) -> None:
        assert self.node is not None
        with self._lock:
            if self.node.nmt.state != 'OPERATIONAL' or can_id not in self._rpdo_cobs:
                return
            n = self._rpdo_cobs[can_id]
            mapping = self._mapping(eod.RPDO_MAP + n)
            if len(data) * 8 < sum(bits for _, _, bits in mapping):
                self._enter_fault(0x8210)  # PDO length error
                return
            self.rpdos_received += 1
            ttype = self._data(eod.RPDO_COMM + n, 2)
            if ttype <= 240:
                self._latched_rpdo[n] = bytes(data)
            else:
                self._apply_rpdo(n, bytes(data))

    def _apply_rpdo(self, n: int, data: bytes) -> None:
        assert self.node is not None
        offset = 0
        for index, subindex, bits in self._mapping(eod.RPDO_MAP + n):
            chunk = data[offset // 8: (offset + bits) // 8]
            offset += bits
            try:
                self.node.set_data(index, subindex, chunk)
            except SdoAbortedError as exc:
                logger.warning('sim EPOS rejected RPDO value for 0x%04X:%d: %s',
                               index, subindex, exc)

    def _on_sync(self, can_id: int, data: bytearray, timestamp: float) -> None:
        assert self.node is not None and self.network is not None
        with self._lock:
            self.syncs_received += 1
            if self.mute_tpdo or self.node.nmt.state != 'OPERATIONAL':
                return
            self._sync_count += 1
            for n, payload in sorted(self._latched_rpdo.items()):
                self._apply_rpdo(n, payload)
            self._latched_rpdo.clear()
            for n in range(eod.N_PDO):
                cob = self._data(eod.TPDO_COMM + n, 1)
                ttype = self._data(eod.TPDO_COMM + n, 2)
                if (cob & eod.PDO_NOT_VALID and self.firmware.heartbeat_consumer) \
                        or not 1 <= ttype <= 240:
                    continue
                if self._sync_count % ttype:
                    continue
                payload = b''.join(
                    self.node.get_data(index, subindex)[: bits // 8]
                    for index, subindex, bits in self._mapping(eod.TPDO_MAP + n)
                )
                self.tpdo_log.append((self._sync_count, cob & 0x7FF, payload))
                if self._rng.random() < self.firmware.tpdo_loss_probability:
                    continue  # firmware before 2033h: sporadically lost at bus load
                self._transmit_tpdo(cob & 0x7FF, payload)
            torque = self.output_torque_nm
            brake = self.brake_engaged
        self.shaft.advance(torque, brake, self.cycle_period_s)

    def _on_nmt(self, can_id: int, data: bytearray, timestamp: float) -> None:
        if len(data) < 2 or data[1] not in (0, self.node_id):
            return
        if data[0] not in (_NMT_RESET_COMMUNICATION, _NMT_RESET_NODE):
            return
        threading.Thread(target=self._reset_communication, daemon=True).start()

    def _reset_communication(self) -> None:
        """NMT reset communication: communication objects back to their defaults (the
        bridge's PDO mapping and heartbeats are gone), CAN errors cleared, boot-up, pre-op."""
        assert self.node is not None
        with self._lock:
            for index in list(self.node.data_store):
                if 0x1000 <= index <= 0x1FFF:
                    del self.node.data_store[index]
            self._hb_consumer = None
            self._latched_rpdo.clear()
            self.node.nmt.stop_heartbeat()
            if self._state is DriveState.FAULT and self._error_history and \
                    self._error_history[0] in eod.EMCY_NEEDS_RESET_COMMUNICATION:
                self._state = DriveState.SWITCH_ON_DISABLED
                self._error_register = 0
                self._error_history = self._error_history[1:]
                self._send_emcy(0x0000, 0)
            self._refresh_rpdo_subscriptions()
            self.node.nmt.send_command(_NMT_RESET_NODE)
            self.node.nmt.send_command(_NMT_ENTER_PRE_OPERATIONAL)

    def _transmit_tpdo(self, cob_id: int, payload: bytes) -> None:
        assert self.network is not None
        if self.tpdo_delay_s == 0 and self.tpdo_jitter_s == 0:
            self.network.send_message(cob_id, payload)
            return
        due = time.monotonic() + self.tpdo_delay_s + self._rng.uniform(0, self.tpdo_jitter_s)
        with self._tx_cond:
            due = max(due, self._tx_last_due_s)  # one transmit queue: frames stay in order
            self._tx_last_due_s = due
            self._tx_queue.append((due, cob_id, payload))
            self._tx_cond.notify_all()

    def _tx_loop(self) -> None:
        while not self._stop.is_set():
            with self._tx_cond:
                if not self._tx_queue:
                    self._tx_cond.wait(0.05)
                    continue
                due, cob_id, payload = self._tx_queue[0]
                wait_s = due - time.monotonic()
                if wait_s > 0:
                    self._tx_cond.wait(wait_s)
                    continue
                self._tx_queue.popleft()
            network = self.network
            if network is not None:
                try:
                    network.send_message(cob_id, payload)
                except Exception as exc:  # bus gone: the frame is lost, as on a real bus
                    logger.warning('sim EPOS TPDO 0x%03X not sent: %s', cob_id, exc)

    def _on_master_heartbeat(self, can_id: int, data: bytearray, timestamp: float) -> None:
        with self._lock:
            if self._hb_consumer is not None and (can_id - 0x700) == self._hb_consumer[2]:
                self._hb_consumer = (time.monotonic(), self._hb_consumer[1], self._hb_consumer[2])

    def _monitor_loop(self) -> None:
        while not self._stop.wait(0.002):
            with self._lock:
                until = self._measure_init_until_s
                if until is not None and time.monotonic() >= until:
                    self._measure_init_until_s = None
                    self._measure_init_done = True
                    if self._state is DriveState.SWITCHED_ON and self._controlword & 0xF == 0xF:
                        self._state = DriveState.OPERATION_ENABLED
                        self._power_stage_update()
                hb = self._hb_consumer
                if hb is None or hb[0] is None:
                    continue  # DS-301: monitoring starts with the first heartbeat received
                if time.monotonic() - hb[0] > hb[1]:
                    self._hb_consumer = (None, hb[1], hb[2])
                    if self._state in (DriveState.OPERATION_ENABLED, DriveState.SWITCHED_ON,
                                       DriveState.READY_TO_SWITCH_ON,
                                       DriveState.QUICK_STOP_ACTIVE):
                        self._enter_fault(0x8130)


def _is_rpdo_comm(index: int) -> bool:
    """True for the RPDO communication parameter records 0x1400..0x1403."""
    return eod.RPDO_COMM <= index < eod.RPDO_COMM + eod.N_PDO
