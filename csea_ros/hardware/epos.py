"""EPOS 24/5 driver (CANopen master side) on ``canopen`` over ``python-can``.

Facts used here come from maxon's "EPOS Firmware Specification" (document 798675-03, April
2010), the "EPOS Communication Guide" and the "Application Note Device Programming" (what was
checked: ``csea_ros/hardware/README.md``): DSP-402 controlword / statusword,
current mode -3 with setpoint 0x2030 in mA, motor data 0x6410, encoder lines 0x2210 sub 1,
digital outputs 0x2078, heartbeat 0x1016 / 0x1017, EMCY 0x80 + id, SYNC 0x80, PDO remap only in
pre-operational, "SDO is for configuration, PDO + SYNC for the cyclic loop".

Bring-up order (:meth:`EposDriver.bring_up`), chosen so the power stage is enabled LAST, after
mode and current limits are written AND read back:

1. connect, NMT enter pre-operational (0x000 [0x80, id]);
2. device type 0x1000 must be a DSP-402 drive; identity (0x1018 sub 1, 0x2003): refused unless
   an EPOS 24/5 (621xh) with firmware >= ``min_firmware`` (never below 2030h);
3. heartbeat: drive producer 0x1017, master producer (COB-ID 0x700 + master id) and the drive's
   consumer 0x1016 sub 1 watching the master; wait for the first drive heartbeat.  The master
   heartbeat is sent from the caller's thread (:meth:`EposDriver.keep_alive`, also called by
   ``cycle()`` and every SDO transfer), never by a timer, so a hung loop stops it;
4. motor and sensor data (0x6402, 0x6410 sub 1..3, 0x2210 sub 1) read with the power stage
   off (controlword 0), only what differs written, all verified;
5. fault reset: controlword 0x0000 then 0x0080 (rising edge of bit 7), statusword must leave FAULT
   (it also clears the 0x7320 a changed encoder resolution raises); output assignment 0x2079 and
   polarity 0x2078 sub 3 checked; modes of operation 0x6060 = -3 (current), read back 0x6061;
   digital output mask 0x2078 sub 2 and state sub 1; setpoint 0;
6. PDO mapping (transmission type 1 = on SYNC): RPDO1 = current setpoint 0x2030, controlword
   0x6040, digital outputs 0x2078 sub 1; TPDO1 = statusword 0x6041, position 0x6064;
   TPDO2 = velocity 0x606C, current 0x6078 (+ digital outputs 0x2078 sub 1 read-back when
   ``map_output_readback``; dropped when the drive refuses it, abort 0x06040041);
   PDOs 2..4 / 3..4 disabled;
7. NMT start (operational);
8. controlword Shutdown 0x06 -> Ready to Switch On, Switch On 0x07 -> Switched On, Enable
   Operation 0x0F -> Operation Enabled, each checked on the statusword with a timeout.

Cyclic exchange: this driver does NOT run a free-running SYNC producer.  :meth:`EposDriver.cycle`
sends RPDO1 then one SYNC and waits (``feedback_timeout_s``) for the TPDOs answering that SYNC.
The caller's timer (the ROS node at the control rate, or a lockstep simulation) is therefore the
SYNC source, so exactly one setpoint goes out per SYNC and the feedback belongs to a known SYNC.
The drive samples at SYNC and applies the RPDO at SYNC, so the feedback of cycle k shows the
state before setpoint k took effect (one period of delay, as on the hardware).

Faults: EMCY frames (named with :func:`~.epos_od.emcy_name`), heartbeat loss of the drive
(consumer time ``heartbeat_consumer_time_s``, checked by a monitor thread), an unexpected NMT state
in the heartbeat, a FAULT or unexpected state in the statusword, out-of-range feedback and
repeated missing feedback all latch a :class:`DriveFault`, put the driver into the SAFE STATE and
make :meth:`EposDriver.cycle` raise :class:`EposFaultError` until :meth:`EposDriver.fault_reset`
and :meth:`EposDriver.enable` succeed.

Safe state (:meth:`EposDriver.enter_safe_state`): current setpoint 0 (RPDO + SYNC, then SDO),
the registered safe-state hooks (the brake, per its policy; see :mod:`.brake`), controlword
Shutdown 0x06 (power stage off).  Each step is best effort and its outcome is recorded in
:attr:`EposDriver.safe_state_log`.  When the drive's heartbeat is lost, SDO steps are skipped (the
drive is unreachable) and the master stops its own heartbeat, so a drive that is alive but cut off
from us faults through its own consumer 0x1016 and switches its power stage off.
"""

from __future__ import annotations

import collections
import logging
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import can
import canopen
from canopen.objectdictionary import ODVariable
from canopen.sdo import SdoAbortedError, SdoCommunicationError

from csea_ros.hardware import epos_od as eod
from csea_ros.hardware.can_timing import FeedbackBudget
from csea_ros.hardware.epos_od import DriveState
from csea_ros.hardware.units import DriveScaling

logger = logging.getLogger(__name__)

_NMT_STATE_CODES = {'PRE-OPERATIONAL': 127, 'OPERATIONAL': 5, 'STOPPED': 4}
_NMT_START = 0x01
_NMT_ENTER_PRE_OPERATIONAL = 0x80
_NMT_RESET_COMMUNICATION = 0x82
#: DSP-402 device profile number in the low 16 bits of 0x1000.
_DSP402_PROFILE = 402


# ------------------------------------------------------------------ errors and records
class EposError(Exception):
    """Base class of every error the EPOS driver raises."""


class EposSdoError(EposError):
    """An SDO transfer failed: abort from the drive (``abort_code``) or no answer (None)."""

    def __init__(self, action: str, index: int, subindex: int, abort_code: int | None) -> None:
        self.action = action
        self.index = index
        self.subindex = subindex
        self.abort_code = abort_code
        if abort_code is None:
            reason = 'no SDO response (timeout)'
        else:
            reason = f'SDO abort 0x{abort_code:08X}: {eod.sdo_abort_name(abort_code)}'
        super().__init__(f'{action} 0x{index:04X}:{subindex:02X} failed: {reason}')


class EposStateError(EposError):
    """The drive did not reach a commanded state (or is not in the state an action needs)."""


class EposValueError(EposError):
    """The drive answered with a value that is out of range or differs from what was written."""


class EposIdentityError(EposValueError):
    """The drive is not one the bridge can drive safely (hardware, firmware, vendor)."""


class EposFaultError(EposError):
    """A drive fault is latched; the driver is in the safe state."""

    def __init__(self, fault: DriveFault) -> None:
        self.fault = fault
        super().__init__(f'EPOS fault ({fault.source}): {fault.description}')


@dataclass(frozen=True)
class DriveFault:
    """A latched fault: ``code`` is the EMCY code when there is one, ``source`` says who saw it
    ('emcy', 'heartbeat', 'nmt', 'statusword', 'feedback', 'command', 'bring-up')."""

    source: str
    name: str
    code: int | None = None
    stamp_s: float = field(default_factory=time.monotonic)

    @property
    def description(self) -> str:
        code = '' if self.code is None else f' (0x{self.code:04X})'
        return f'{self.name}{code}'


@dataclass(frozen=True)
class DriveFeedback:
    """One cycle's feedback, raw drive units and SI at the gear output.

    ``fresh`` is True only when TPDO1 and TPDO2 both answer THIS cycle's SYNC.  Otherwise the
    values are the newest complete pair that answered one earlier SYNC (``sync_seq`` says which;
    ``stamp_s`` is when that SYNC was sent, monotonic clock), never a mix of two SYNCs.
    """

    stamp_s: float
    fresh: bool
    statusword: int
    state: DriveState
    position_quadcounts: int
    velocity_rpm: int
    current_ma: int
    digital_outputs: int | None
    actuator_angle_rad: float
    actuator_velocity_rad_s: float
    motor_torque_nm: float
    current_limit_active: bool
    sync_seq: int = -1


@dataclass(frozen=True)
class EposConfig:
    """Configuration of :class:`EposDriver` (validated; ValueError names the field).

    Attributes:
        channel: python-can channel ('can0' for socketcan, any name for 'virtual').
        interface: python-can interface name.
        bitrate: CAN bitrate in bit/s (ignored by 'virtual').
        node_id: the drive's node id.
        master_node_id: node id the master's heartbeat uses (COB-ID 0x700 + id).
        scaling: unit conversion, see :class:`~.units.DriveScaling`.
        heartbeat_period_s: drive producer time (0x1017) and master producer period.
        heartbeat_consumer_time_s: loss detection time on both sides (0x1016, master monitor).
        sdo_timeout_s: SDO response timeout.
        state_timeout_s: timeout of each controlword transition.
        feedback_timeout_s: how long :meth:`EposDriver.cycle` waits for the TPDOs; None = the
            ``feedback_budget`` total.  Below the budget's bus time it is refused.
        feedback_budget: bus, drive and host timing of one SYNC round trip
            (:class:`~.can_timing.FeedbackBudget`).
        tpdo_lost_after_s: a TPDO still missing this long after its SYNC counts as lost (so
            later frames are matched to later SYNCs); must exceed any real TPDO latency.
            None = max(20 ms, 2 x feedback_timeout_s).
        max_missed_feedback: consecutive cycles without fresh feedback before a fault.
        digital_output_mask: 0x2078 sub 2, outputs the master may change (A..D = 0xF000).
        map_output_readback: map 0x2078 sub 1 into TPDO2 to confirm the outputs every cycle.
        max_speed_rpm: feedback above this motor speed is rejected as out of range.
        motor_type: 0x6402 (10 = EC motor sinusoidal commutation; factory default 10).
        motor_pole_pairs: 0x6410 sub 3 (EC 45 flat: 8; factory default 1).
        min_firmware: lowest 0x2003 software version accepted (2033h: no sporadic PDO loss;
            never below 2030h, which brought the heartbeat consumer 0x1016).
        output_assignment: (digital output, function) pairs 0x2079 must hold; function 15 =
            general purpose A (factory: output 1 = A, 2 = B, 3 = C, 4 = D).
        output_polarity: 0x2078 sub 3 expected within ``digital_output_mask`` (1 = inverted).
        measure_init_timeout_s: how long Enable Operation may stay in "Measure Init" (motor
            measurement at the first enable after power-on) on top of ``state_timeout_s``.
    """

    channel: str
    interface: str = 'virtual'
    bitrate: int = 1_000_000
    node_id: int = 1
    master_node_id: int = 0x7F
    scaling: DriveScaling = field(default_factory=DriveScaling)
    heartbeat_period_s: float = 0.02
    heartbeat_consumer_time_s: float = 0.1
    sdo_timeout_s: float = 0.3
    state_timeout_s: float = 0.3
    feedback_timeout_s: float | None = None
    feedback_budget: FeedbackBudget | None = None
    tpdo_lost_after_s: float | None = None
    max_missed_feedback: int = 3
    digital_output_mask: int = 0xF000
    map_output_readback: bool = True
    max_speed_rpm: int = 25000
    motor_type: int = 10
    motor_pole_pairs: int = 8
    min_firmware: int = eod.FIRMWARE_PDO_LOSS_FIXED
    output_assignment: tuple[tuple[int, int], ...] = ((1, 15),)
    output_polarity: int = 0x0000
    measure_init_timeout_s: float = 2.0

    def __post_init__(self) -> None:
        if not isinstance(self.channel, str) or not self.channel:
            raise ValueError(f'EposConfig.channel must be a non-empty string, got {self.channel!r}')
        for name in ('node_id', 'master_node_id'):
            value = getattr(self, name)
            if not isinstance(value, int) or not 1 <= value <= 127:
                raise ValueError(f'EposConfig.{name} must be in 1..127, got {value!r}')
        if self.node_id == self.master_node_id:
            raise ValueError('EposConfig.master_node_id must differ from node_id')
        if self.feedback_budget is None:
            object.__setattr__(self, 'feedback_budget', FeedbackBudget(
                bitrate=self.bitrate if self.interface != 'virtual' else 1_000_000,
                tpdo_bytes=(6, 8 if self.map_output_readback else 6)))
        assert self.feedback_budget is not None
        if self.feedback_timeout_s is None:
            object.__setattr__(self, 'feedback_timeout_s', self.feedback_budget.total_s)
        if self.tpdo_lost_after_s is None and isinstance(self.feedback_timeout_s, (int, float)):
            object.__setattr__(self, 'tpdo_lost_after_s', max(0.02, 2 * self.feedback_timeout_s))
        for name in ('heartbeat_period_s', 'heartbeat_consumer_time_s', 'sdo_timeout_s',
                     'state_timeout_s', 'feedback_timeout_s', 'tpdo_lost_after_s'):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
                raise ValueError(f'EposConfig.{name} must be positive and finite, got {value!r}')
        if not 0.001 <= self.heartbeat_period_s <= 65.535:
            raise ValueError('EposConfig.heartbeat_period_s must be in [1 ms, 65.535 s] '
                             f'(UNSIGNED16 ms), got {self.heartbeat_period_s!r}')
        if self.heartbeat_consumer_time_s <= self.heartbeat_period_s:
            raise ValueError('EposConfig.heartbeat_consumer_time_s must exceed '
                             'heartbeat_period_s')
        assert self.feedback_timeout_s is not None and self.tpdo_lost_after_s is not None
        if self.feedback_timeout_s < self.feedback_budget.wire_s:
            raise ValueError(f'EposConfig.feedback_timeout_s {self.feedback_timeout_s!r} s is '
                             'shorter than the frames of one SYNC round trip need on the bus '
                             f'({self.feedback_budget.wire_s * 1e6:.0f} us)')
        if self.tpdo_lost_after_s < self.feedback_timeout_s:
            raise ValueError('EposConfig.tpdo_lost_after_s must be >= feedback_timeout_s')
        if not isinstance(self.max_missed_feedback, int) or self.max_missed_feedback < 1:
            raise ValueError('EposConfig.max_missed_feedback must be an integer >= 1, '
                             f'got {self.max_missed_feedback!r}')
        if not isinstance(self.digital_output_mask, int) or not 0 <= self.digital_output_mask \
                <= 0xFFFF:
            raise ValueError('EposConfig.digital_output_mask must be a 16-bit value, '
                             f'got {self.digital_output_mask!r}')
        if not isinstance(self.bitrate, int) or self.bitrate <= 0:
            raise ValueError(f'EposConfig.bitrate must be a positive integer, got {self.bitrate!r}')
        if self.motor_type not in eod.MOTOR_TYPE_NAMES:
            raise ValueError(f'EposConfig.motor_type must be one of '
                             f'{sorted(eod.MOTOR_TYPE_NAMES)}, got {self.motor_type!r}')
        if not isinstance(self.motor_pole_pairs, int) or not 1 <= self.motor_pole_pairs <= 255:
            raise ValueError('EposConfig.motor_pole_pairs must be in 1..255, '
                             f'got {self.motor_pole_pairs!r}')
        if not isinstance(self.min_firmware, int) or \
                self.min_firmware < eod.FIRMWARE_HEARTBEAT_CONSUMER:
            raise ValueError('EposConfig.min_firmware must be >= 0x2030 (heartbeat consumer), '
                             f'got {self.min_firmware!r}')
        for pin, function in self.output_assignment:
            if not 1 <= pin <= 4 or not 0 <= function <= 15:
                raise ValueError('EposConfig.output_assignment entries must be (output 1..4, '
                                 f'function 0..15), got {(pin, function)!r}')
        if not 0 <= self.output_polarity <= 0xFFFF:
            raise ValueError('EposConfig.output_polarity must be a 16-bit value')
        if not self.measure_init_timeout_s >= 0:
            raise ValueError('EposConfig.measure_init_timeout_s must be >= 0')
        if not isinstance(self.max_speed_rpm, int) or self.max_speed_rpm <= 0:
            raise ValueError('EposConfig.max_speed_rpm must be a positive integer, '
                             f'got {self.max_speed_rpm!r}')


@dataclass(frozen=True)
class DriveIdentity:
    """What the drive says it is: 0x1018 sub 1 and 0x2003 sub 1..4."""

    vendor_id: int
    software_version: int
    hardware_version: int
    application_number: int
    application_version: int

    @property
    def hardware_name(self) -> str:
        return eod.HARDWARE_FAMILIES.get(self.hardware_version & 0xFFF0,
                                         f'unknown hardware 0x{self.hardware_version:04X}')

    def describe(self) -> str:
        return (f'{self.hardware_name} (hardware 0x{self.hardware_version:04X}), firmware '
                f'{self.software_version:04X}h, application {self.application_number:04X}h/'
                f'{self.application_version:04X}h, vendor 0x{self.vendor_id:08X}')


@dataclass(frozen=True)
class ConfigCheck:
    """One configuration object: what the bridge expects, what the drive holds, and whether the
    bridge writes it (``writable``, while disabled) or refuses the drive when it differs."""

    name: str
    index: int
    subindex: int
    expected: int | None
    actual: int | None
    writable: bool

    @property
    def differs(self) -> bool:
        return self.expected is not None and self.actual != self.expected

    def describe(self, write_verb: str = 'WOULD WRITE') -> str:
        where = f'0x{self.index:04X}:{self.subindex:02X}'
        exp = '-' if self.expected is None else str(self.expected)
        if not self.differs:
            verdict = 'ok' if self.expected is not None else 'not checked'
        elif self.writable:
            verdict = f'{write_verb} {exp}'
        else:
            verdict = 'REFUSED (change it on the drive / in EPOS Studio)'
        return f'{self.name:<32} {where}  drive {self.actual}  expected {exp}  {verdict}'


SafeStateHook = Callable[[], None]


class _PendingSync:
    """A SYNC sent and not yet answered (or given up) by both TPDOs."""

    __slots__ = ('seq', 'sent_s', 'values', 'resolved')

    def __init__(self, seq: int, sent_s: float) -> None:
        self.seq = seq
        self.sent_s = sent_s
        self.values: list[tuple[int, ...] | None] = [None, None]
        self.resolved = [False, False]  # frame received or known lost

    def missing(self) -> int:
        return self.resolved.count(False)


# ------------------------------------------------------------------ the driver
class EposDriver:
    """Master-side driver of one EPOS in current mode; implements
    :class:`~.interfaces.DigitalOutputPort` for the brake.

    Typical use::

        drive = EposDriver(EposConfig(channel='can0', interface='socketcan'))
        drive.bring_up()
        while running:
            fb = drive.cycle(output_torque_nm)   # one RPDO + SYNC, returns DriveFeedback
        drive.shutdown()
    """

    def __init__(self, config: EposConfig, read_only: bool = False) -> None:
        #: read_only: SDO uploads only (commissioning check): every write, NMT command and
        #: heartbeat is refused, the safe state does nothing, close() sends no frame.
        self.read_only = read_only
        self.config = config
        self.scaling = config.scaling
        self.network: canopen.Network | None = None
        self.node: canopen.RemoteNode | None = None
        self._io_lock = threading.RLock()
        self._fb_cond = threading.Condition()
        # SYNC matching (the EPOS has no SYNC counter, DS-301 V4.02): the SYNCs sent and not
        # yet answered by both TPDOs, oldest first; see _match_tpdo
        self._sync_seq = 0
        self._pending: collections.deque[_PendingSync] = collections.deque()
        #: newest SYNC answered by both TPDOs: (seq, sent_s, tpdo1 values, tpdo2 values)
        self._complete: tuple[int, float, tuple[int, ...], tuple[int, ...]] | None = None
        self._resync = False
        #: Frames that came after their cycle gave up, SYNCs whose TPDO never came, frames
        #: that matched no SYNC (a sign of a frame later than ``tpdo_lost_after_s``).
        self.feedback_counters = {'late': 0, 'lost': 0, 'stray': 0}
        self._waiting_seq: int | None = None
        self._controlword = 0
        self._outputs = 0
        self._outputs_readback: int | None = None
        self._enabled = False
        self._cyclic = False
        self._missed_feedback = 0
        self._fault: DriveFault | None = None
        self._fault_handled = threading.Event()
        self._safe_state_hooks: list[SafeStateHook] = []
        self._hb_last_s: float | None = None
        self._hb_state: int | None = None
        self._expected_nmt: int | None = None
        self._expected_nmt_since_s = 0.0
        self._reachable = True
        self._tpdo_callbacks_added = False
        # master heartbeat: sent from the caller's thread (keep_alive), never by a timer
        self._master_hb_on = False
        self._master_hb_next_s = 0.0
        self._monitor: threading.Thread | None = None
        self._stop = threading.Event()
        self._wake = threading.Event()
        #: Identity read at bring-up (None before).
        self.identity: DriveIdentity | None = None
        #: Motor / sensor configuration as found at the last bring-up (before any write).
        self.config_checks: list[ConfigCheck] = []
        #: Objects written at the last bring-up because the drive held another value.
        self.config_written: list[ConfigCheck] = []
        #: 0x2078 sub 1 is in TPDO2 (False: the drive refused it, read-back by SDO only).
        self.output_readback_mapped = False
        #: Resolution of 0x606C: 60000 / (4 lines) rpm, 1 rpm with 0x2008 bit 3.
        self.velocity_resolution_rpm: float | None = None
        self._has_i2t_bit = True
        self._configuring = False
        self._needs_reset_communication = False
        self._bootup = threading.Event()
        #: One line per safe-state step: what was done and whether it worked.
        self.safe_state_log: list[str] = []
        #: All faults seen, oldest first.
        self.fault_history: list[DriveFault] = []
        self.in_safe_state = False

    # ------------------------------------------------------------------ properties
    @property
    def fault(self) -> DriveFault | None:
        """The latched fault, or None."""
        return self._fault

    @property
    def enabled(self) -> bool:
        """True while the drive is in Operation Enabled under our control and no fault."""
        return self._enabled and self._fault is None

    @property
    def last_heartbeat_age_s(self) -> float | None:
        """Seconds since the drive's last heartbeat (None before the first)."""
        return None if self._hb_last_s is None else time.monotonic() - self._hb_last_s

    def add_safe_state_hook(self, hook: SafeStateHook) -> None:
        """Register ``hook`` to run in the safe state after the current is zeroed and before
        the power stage is switched off (the brake driver registers itself here)."""
        self._safe_state_hooks.append(hook)

    # ------------------------------------------------------------------ connection
    def connect(self) -> None:
        """Open the CAN bus and attach the drive as a ``RemoteNode`` (no traffic yet)."""
        if self.network is not None:
            return
        cfg = self.config
        kwargs: dict[str, Any] = {'interface': cfg.interface, 'channel': cfg.channel}
        if cfg.interface != 'virtual':
            kwargs['bitrate'] = cfg.bitrate
        budget = cfg.feedback_budget
        assert budget is not None and cfg.feedback_timeout_s is not None
        if cfg.feedback_timeout_s < budget.total_s:
            logger.warning('EPOS %d: feedback_timeout_s %.2f ms is below the SYNC round-trip '
                           'budget %.2f ms (%s): expect stale feedback', cfg.node_id,
                           cfg.feedback_timeout_s * 1e3, budget.total_s * 1e3,
                           '; '.join(budget.describe()))
        bus = can.Bus(**kwargs)
        self.network = canopen.Network(bus)
        # notifier wake-up period: bounds how long disconnect() waits (default 1 s)
        self.network.NOTIFIER_CYCLE = 0.1
        self.network.connect()
        self.node = canopen.RemoteNode(cfg.node_id, eod.build_epos_od(cfg.node_id))
        self._tpdo_callbacks_added = False  # a new node after close(): callbacks again
        self.node.sdo.RESPONSE_TIMEOUT = cfg.sdo_timeout_s
        self.network.add_node(self.node)
        self.node.emcy.add_callback(self._on_emcy)
        self.node.nmt.add_heartbeat_callback(self._on_heartbeat)
        self._stop.clear()
        self._monitor = threading.Thread(target=self._monitor_loop, daemon=True,
                                         name=f'epos-{cfg.node_id}-monitor')
        self._monitor.start()

    def close(self) -> None:
        """Orderly shutdown if needed, then leave the bus.  Safe to call twice."""
        if self.network is None:
            return
        try:
            self.shutdown()
        except EposError as exc:
            logger.warning('EPOS shutdown incomplete: %s', exc)
        self._stop.set()
        self._wake.set()
        if self._monitor is not None and self._monitor is not threading.current_thread():
            self._monitor.join(timeout=1.0)
        self._stop_master_heartbeat()
        self.network.disconnect()
        self.network = None
        self.node = None

    def __enter__(self) -> EposDriver:
        self.connect()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ SDO helpers
    def _var(self, index: int, subindex: int) -> ODVariable:
        assert self.node is not None
        obj = self.node.object_dictionary[index]
        if not isinstance(obj, ODVariable):
            obj = obj[subindex]
        return obj

    def sdo_read(self, index: int, subindex: int = 0) -> int:
        """Read an object by SDO and decode it with the project dictionary."""
        if self.node is None:
            raise EposStateError('not connected')
        var = self._var(index, subindex)
        self.keep_alive()
        try:
            with self._io_lock:  # one SDO transfer at a time (monitor thread, callers)
                data = self.node.sdo.upload(index, subindex)
        except SdoAbortedError as exc:
            raise EposSdoError('read', index, subindex, exc.code) from exc
        except SdoCommunicationError as exc:
            raise EposSdoError('read', index, subindex, None) from exc
        if len(data) * 8 != len(var):
            raise EposValueError(f'read 0x{index:04X}:{subindex:02X}: {len(data)} bytes, '
                                 f'expected {len(var) // 8}')
        return int(var.decode_raw(data))

    def sdo_write(self, index: int, subindex: int, value: int) -> None:
        """Write an object by SDO (expedited), encoded with the project dictionary."""
        if self.node is None:
            raise EposStateError('not connected')
        if self.read_only:
            raise EposStateError(f'read-only driver: write 0x{index:04X}:{subindex:02X} refused')
        var = self._var(index, subindex)
        self.keep_alive()
        try:
            with self._io_lock:
                self.node.sdo.download(index, subindex, var.encode_raw(value))
        except SdoAbortedError as exc:
            raise EposSdoError('write', index, subindex, exc.code) from exc
        except SdoCommunicationError as exc:
            raise EposSdoError('write', index, subindex, None) from exc

    def _write_verified(self, index: int, subindex: int, value: int,
                        readback: tuple[int, int] | None = None) -> None:
        self.sdo_write(index, subindex, value)
        ri, rs = readback or (index, subindex)
        got = self.sdo_read(ri, rs)
        if got != value:
            raise EposValueError(f'0x{ri:04X}:{rs:02X} reads {got}, expected {value}')

    def read_statusword(self) -> tuple[int, DriveState]:
        """Statusword by SDO and its decoded state."""
        word = self.sdo_read(eod.STATUSWORD)
        return word, eod.decode_state(word)

    def _write_controlword(self, value: int) -> None:
        self.sdo_write(eod.CONTROLWORD, 0, value)
        self._controlword = value

    def _wait_state(self, wanted: DriveState, what: str) -> None:
        deadline = time.monotonic() + self.config.state_timeout_s
        measure_init_seen = False
        word, state = self.read_statusword()
        while state is not wanted:
            if state is DriveState.FAULT:
                raise EposStateError(f'{what}: drive in FAULT (statusword 0x{word:04X})')
            if eod.measure_init(word) and not measure_init_seen:
                # first enable after power-on: the drive measures the motor first
                measure_init_seen = True
                deadline = max(deadline, time.monotonic() + self.config.measure_init_timeout_s)
            if time.monotonic() > deadline:
                raise EposStateError(
                    f'{what}: drive did not reach {wanted.value!r} within '
                    f'{self.config.state_timeout_s:.3f} s (statusword 0x{word:04X} = '
                    f'{state.value})'
                )
            time.sleep(0.002)
            word, state = self.read_statusword()

    # ------------------------------------------------------------------ bring-up
    def bring_up(self) -> None:
        """Configure and enable the drive (see the module docstring for the order).

        On any failure the driver enters the safe state, latches a 'bring-up' fault and
        re-raises the error (EposSdoError, EposStateError or EposValueError).
        """
        if self.read_only:
            raise EposStateError('read-only driver: no bring-up')
        self.connect()
        try:
            with self._io_lock:
                self._configure()
                self.enable()
        except EposError as exc:
            self._latch_fault(DriveFault('bring-up', str(exc)))
            self.enter_safe_state(f'bring-up failed: {exc}')
            raise

    def _configure(self) -> None:
        assert self.network is not None and self.node is not None
        cfg = self.config
        self._fault = None
        self._fault_handled.clear()
        self.in_safe_state = False
        self._cyclic = False
        self._enabled = False
        self._reachable = True
        self._set_expected_nmt(None)
        self.node.nmt.send_command(_NMT_ENTER_PRE_OPERATIONAL)
        device_type = self.sdo_read(eod.DEVICE_TYPE)
        if device_type & 0xFFFF != _DSP402_PROFILE:
            raise EposValueError(f'device type 0x{device_type:08X} is not a DSP-402 drive')
        self.identity = self.read_identity()
        self._check_identity(self.identity)
        # heartbeat both ways
        period_ms = int(round(cfg.heartbeat_period_s * 1000))
        consumer_ms = int(round(cfg.heartbeat_consumer_time_s * 1000))
        self._hb_last_s = None
        self._write_verified(eod.PRODUCER_HEARTBEAT, 0, period_ms)
        self._start_master_heartbeat()
        self._write_verified(eod.CONSUMER_HEARTBEAT, 1, (cfg.master_node_id << 16) | consumer_ms)
        # DS-301: the consumer starts watching with the first heartbeat it receives: send one now
        self._master_hb_next_s = 0.0
        self.keep_alive()
        deadline = time.monotonic() + cfg.heartbeat_consumer_time_s
        while self._hb_last_s is None:
            if time.monotonic() > deadline:
                raise EposStateError('no heartbeat from the drive within '
                                     f'{cfg.heartbeat_consumer_time_s:.3f} s')
            time.sleep(0.002)
            self.keep_alive()
        self._set_expected_nmt(_NMT_STATE_CODES['PRE-OPERATIONAL'])
        # motor and sensor data: power stage off, compare, write only what differs, verify;
        # then the fault reset, which also clears the 0x7320 a changed resolution raises
        self._write_controlword(eod.CW_DISABLE_VOLTAGE)
        self._configuring = True
        try:
            self._apply_motor_config()
        finally:
            self._configuring = False
        self.fault_reset_drive()
        output_checks = self.read_output_checks()
        wrong = [c for c in output_checks if c.differs]
        if wrong:
            raise EposValueError('digital output configuration differs from EposConfig (the '
                                 "brake output would not do what the bridge believes): "
                                 + '; '.join(c.describe() for c in wrong))
        # mode, outputs
        self._write_verified(eod.MODES_OF_OPERATION, 0, eod.MODE_CURRENT,
                             readback=(eod.MODES_OF_OPERATION_DISPLAY, 0))
        self._write_verified(eod.DIGITAL_OUTPUTS, eod.DIGITAL_OUTPUTS_MASK_SUB,
                             cfg.digital_output_mask)
        self.sdo_write(eod.DIGITAL_OUTPUTS, eod.DIGITAL_OUTPUTS_STATE_SUB, self._outputs)
        self._outputs_readback = self.sdo_read(eod.DIGITAL_OUTPUTS, eod.DIGITAL_OUTPUTS_STATE_SUB)
        self.sdo_write(eod.CURRENT_SETPOINT, 0, 0)
        self._configure_pdos()
        self._reset_sync_matching()
        self.node.nmt.send_command(_NMT_START)
        self._set_expected_nmt(_NMT_STATE_CODES['OPERATIONAL'])
        self._cyclic = True

    # ------------------------------------------------------------------ identity / config
    def read_identity(self) -> DriveIdentity:
        """Vendor id 0x1018 sub 1 and version 0x2003 sub 1..4 (SDO, any NMT state but stopped)."""
        return DriveIdentity(
            vendor_id=self.sdo_read(eod.IDENTITY, 1),
            software_version=self.sdo_read(eod.VERSION, eod.VERSION_SOFTWARE_SUB),
            hardware_version=self.sdo_read(eod.VERSION, eod.VERSION_HARDWARE_SUB),
            application_number=self.sdo_read(eod.VERSION, eod.VERSION_APPLICATION_NUMBER_SUB),
            application_version=self.sdo_read(eod.VERSION, eod.VERSION_APPLICATION_VERSION_SUB),
        )

    def identity_problems(self, ident: DriveIdentity) -> list[str]:
        """Why the bridge cannot drive this drive safely (empty: it can)."""
        problems = []
        if ident.vendor_id != eod.MAXON_VENDOR_ID:
            problems.append(f'vendor 0x{ident.vendor_id:08X} is not maxon motor')
        if ident.hardware_version & 0xFFF0 != eod.HARDWARE_EPOS_24_5:
            problems.append(f'{ident.hardware_name} (hardware 0x{ident.hardware_version:04X}) '
                            'is not an EPOS 24/5 (621xh): motor data and limits are for the 24/5')
        if ident.application_number != 0:
            problems.append(f'application specific firmware {ident.application_number:04X}h '
                            'installed: its behaviour is not the documented one')
        sw = ident.software_version
        if sw < eod.FIRMWARE_HEARTBEAT_CONSUMER:
            problems.append(f'firmware {sw:04X}h has no heartbeat consumer 0x1016 (from 2030h): '
                            'the drive could not switch itself off when the master hangs')
        elif sw < self.config.min_firmware:
            problems.append(f'firmware {sw:04X}h is older than {self.config.min_firmware:04X}h '
                            '(2033h fixed sporadic losing of RxPDO/TxPDO at higher bus load; '
                            '2032h brought statusword bit 11); update the firmware or lower '
                            'EposConfig.min_firmware knowingly')
        return problems

    def _check_identity(self, ident: DriveIdentity) -> None:
        problems = self.identity_problems(ident)
        if problems:
            raise EposIdentityError(f'refusing {ident.describe()}: ' + '; '.join(problems))
        self._has_i2t_bit = ident.software_version >= eod.FIRMWARE_I2T_STATUS_BIT
        logger.info('EPOS %d: %s', self.config.node_id, ident.describe())

    def _motor_targets(self) -> list[tuple[str, int, int, int]]:
        cfg, sc = self.config, self.scaling
        return [
            ('motor type', eod.MOTOR_TYPE, 0, cfg.motor_type),
            ('pole pairs', eod.MOTOR_DATA, eod.MOTOR_POLE_PAIRS_SUB, cfg.motor_pole_pairs),
            ('continuous current limit (mA)', eod.MOTOR_DATA, eod.MOTOR_CONTINUOUS_CURRENT_SUB,
             int(sc.continuous_current_limit_ma)),
            ('output current limit (mA)', eod.MOTOR_DATA, eod.MOTOR_OUTPUT_CURRENT_LIMIT_SUB,
             int(sc.output_current_limit_ma)),
            ('encoder lines per turn', eod.ENCODER, eod.ENCODER_PULSE_NUMBER_SUB,
             int(sc.encoder_lines_per_rev)),
        ]

    def read_motor_checks(self) -> list[ConfigCheck]:
        """Motor and sensor data: the drive's values against the configuration (no writes)."""
        checks = [ConfigCheck(name, index, sub, expected, self.sdo_read(index, sub), True)
                  for name, index, sub, expected in self._motor_targets()]
        checks.append(ConfigCheck('position sensor type', eod.ENCODER,
                                  eod.ENCODER_SENSOR_TYPE_SUB, None,
                                  self.sdo_read(eod.ENCODER, eod.ENCODER_SENSOR_TYPE_SUB), False))
        checks.append(ConfigCheck('max speed in current mode (rpm)', eod.MOTOR_DATA,
                                  eod.MOTOR_MAX_SPEED_SUB, None,
                                  self.sdo_read(eod.MOTOR_DATA, eod.MOTOR_MAX_SPEED_SUB), False))
        checks.append(ConfigCheck('miscellaneous configuration', eod.MISC_CONFIG, 0, None,
                                  self.sdo_read(eod.MISC_CONFIG, 0), False))
        return checks

    def read_output_checks(self) -> list[ConfigCheck]:
        """Output assignment 0x2079 and polarity 0x2078 sub 3 against the configuration."""
        cfg = self.config
        checks = [ConfigCheck(f'digital output {pin} function', eod.DIGITAL_OUTPUT_CONFIG, pin,
                              function, self.sdo_read(eod.DIGITAL_OUTPUT_CONFIG, pin), False)
                  for pin, function in cfg.output_assignment]
        polarity = self.sdo_read(eod.DIGITAL_OUTPUTS, eod.DIGITAL_OUTPUTS_POLARITY_SUB)
        checks.append(ConfigCheck('output polarity (within mask)', eod.DIGITAL_OUTPUTS,
                                  eod.DIGITAL_OUTPUTS_POLARITY_SUB,
                                  cfg.output_polarity & cfg.digital_output_mask,
                                  polarity & cfg.digital_output_mask, False))
        return checks

    def _apply_motor_config(self) -> None:
        checks = self.read_motor_checks()
        self.config_checks = checks
        self.config_written = [c for c in checks if c.differs and c.writable]
        for check in self.config_written:
            logger.warning('EPOS %d: %s', self.config.node_id, check.describe('writing'))
            self.sdo_write(check.index, check.subindex, check.expected)  # type: ignore[arg-type]
        for check in checks:
            if check.expected is None:
                continue
            got = self.sdo_read(check.index, check.subindex)
            if got != check.expected:
                raise EposValueError(f'{check.name} 0x{check.index:04X}:{check.subindex:02X} '
                                     f'reads {got} after writing {check.expected}')
        misc = next(c.actual for c in checks if c.index == eod.MISC_CONFIG)
        lines = self.scaling.encoder_lines_per_rev
        assert misc is not None
        self.velocity_resolution_rpm = (
            1.0 if misc & eod.MISC_CONFIG_PULSE_TIME_VELOCITY_BIT else 60000.0 / (4 * lines))

    def _set_expected_nmt(self, state: int | None) -> None:
        self._expected_nmt = state
        self._expected_nmt_since_s = time.monotonic()

    def _configure_pdos(self) -> None:
        assert self.node is not None
        layout: dict[str, dict[int, list[tuple[int, int]]]] = {
            'rpdo': {1: [(eod.CURRENT_SETPOINT, 0), (eod.CONTROLWORD, 0),
                         (eod.DIGITAL_OUTPUTS, eod.DIGITAL_OUTPUTS_STATE_SUB)]},
            'tpdo': {1: [(eod.STATUSWORD, 0), (eod.POSITION_ACTUAL, 0)],
                     2: [(eod.VELOCITY_ACTUAL, 0), (eod.CURRENT_ACTUAL, 0)]},
        }
        readback = self.config.map_output_readback
        if readback:
            layout['tpdo'][2].append((eod.DIGITAL_OUTPUTS, eod.DIGITAL_OUTPUTS_STATE_SUB))
        try:
            self._write_pdo_layout(layout)
        except EposSdoError as exc:
            if not (readback and exc.abort_code == 0x06040041
                    and exc.index == eod.TPDO_COMM + 1):
                raise
            # the EDS has 0x2078 sub 1 receive-only: confirm the outputs by SDO instead
            logger.warning('EPOS %d: 0x2078:01 not TPDO-mappable (%s); output read-back by SDO '
                           'only', self.config.node_id, exc)
            layout['tpdo'][2].pop()
            readback = False
            self._write_pdo_layout(layout)
        self.output_readback_mapped = readback
        if not self._tpdo_callbacks_added:
            for n in (1, 2):
                self.node.tpdo[n].add_callback(self._make_tpdo_callback(n - 1))
            self._tpdo_callbacks_added = True

    def _write_pdo_layout(self, layout: dict[str, dict[int, list[tuple[int, int]]]]) -> None:
        assert self.node is not None
        node_id = self.config.node_id
        comm_index = eod.RPDO_COMM
        try:
            for kind, base in (('rpdo', 0x200), ('tpdo', 0x180)):
                maps = getattr(self.node, kind)
                for n in range(1, eod.N_PDO + 1):
                    comm_index = (eod.RPDO_COMM if kind == 'rpdo' else eod.TPDO_COMM) + n - 1
                    pdo_map = maps[n]
                    pdo_map.clear()
                    pdo_map.cob_id = base + 0x100 * (n - 1) + node_id
                    entries = layout[kind].get(n)
                    pdo_map.enabled = entries is not None
                    pdo_map.trans_type = eod.TRANSMISSION_ON_SYNC if entries else None
                    for index, subindex in entries or []:
                        pdo_map.add_variable(index, subindex)
                    pdo_map.save()
        except SdoAbortedError as exc:  # index: the PDO being configured (comm. record)
            raise EposSdoError('PDO mapping', comm_index, 0, exc.code) from exc
        except SdoCommunicationError as exc:
            raise EposSdoError('PDO mapping', comm_index, 0, None) from exc

    def _make_tpdo_callback(self, slot: int) -> Callable[[object], None]:
        def on_tpdo(pdo_map: object) -> None:
            values = tuple(int(var.raw) for var in pdo_map)  # type: ignore[attr-defined]
            with self._fb_cond:
                self._match_tpdo(slot, values, time.monotonic())
                self._fb_cond.notify_all()
        return on_tpdo

    def _match_tpdo(self, slot: int, values: tuple[int, ...], now: float) -> None:
        """Assign one TPDO frame (slot 0 = TPDO1, 1 = TPDO2) to the SYNC it answers.

        The drive answers SYNCs in order and, per SYNC, sends TPDO1 before TPDO2 (one transmit
        queue).  So a frame belongs to the oldest SYNC still lacking that TPDO; a TPDO2 for a
        SYNC without its TPDO1 means that TPDO1 was lost, a TPDO1 for a later SYNC means the
        TPDO2s of the earlier ones were lost.  A SYNC with a frame still missing after
        ``tpdo_lost_after_s`` is given up when a newer one waits (whole answer lost).
        """
        pending = self._pending
        lost_after = self.config.tpdo_lost_after_s
        assert lost_after is not None
        while len(pending) > 1 and now - pending[0].sent_s > lost_after:
            self.feedback_counters['lost'] += pending.popleft().missing()
        target = next((p for p in pending if not p.resolved[slot]), None)
        if target is None:
            # answers no SYNC we sent: an earlier match was wrong, distrust the next cycle
            self.feedback_counters['stray'] += 1
            self._resync = True
            return
        if slot == 1 and not target.resolved[0]:
            target.resolved[0] = True  # its TPDO1 would have come first: lost
            self.feedback_counters['lost'] += 1
        if slot == 0:
            for older in pending:
                if older is target:
                    break
                if not older.resolved[1]:
                    older.resolved[1] = True  # its TPDO2 would have come before this: lost
                    self.feedback_counters['lost'] += 1
        target.values[slot] = values
        target.resolved[slot] = True
        if target.seq != self._waiting_seq:
            self.feedback_counters['late'] += 1
        first, second = target.values
        if first is not None and second is not None and (
                self._complete is None or target.seq > self._complete[0]):
            self._complete = (target.seq, target.sent_s, first, second)
        while pending and all(pending[0].resolved):
            pending.popleft()

    def fault_reset_drive(self) -> None:
        """Controlword 0x0000 then 0x0080 (rising edge of bit 7); statusword must leave FAULT."""
        self._write_controlword(eod.CW_DISABLE_VOLTAGE)
        self._write_controlword(eod.CW_FAULT_RESET_BIT)
        deadline = time.monotonic() + self.config.state_timeout_s
        word, state = self.read_statusword()
        while state in (DriveState.FAULT, DriveState.FAULT_REACTION_ACTIVE):
            if time.monotonic() > deadline:
                raise EposStateError(f'fault reset: drive stays in FAULT (statusword 0x{word:04X})')
            time.sleep(0.002)
            word, state = self.read_statusword()
        self._write_controlword(eod.CW_DISABLE_VOLTAGE)

    def enable(self) -> None:
        """Shutdown -> Switch On -> Enable Operation, each verified on the statusword."""
        with self._io_lock:
            if self._fault is not None:
                raise EposFaultError(self._fault)
            self.sdo_write(eod.CURRENT_SETPOINT, 0, 0)
            self._write_controlword(eod.CW_SHUTDOWN)
            self._wait_state(DriveState.READY_TO_SWITCH_ON, 'Shutdown (0x06)')
            self._write_controlword(eod.CW_SWITCH_ON)
            self._wait_state(DriveState.SWITCHED_ON, 'Switch On (0x07)')
            self._write_controlword(eod.CW_ENABLE_OPERATION)
            self._wait_state(DriveState.OPERATION_ENABLED, 'Enable Operation (0x0F)')
            self._enabled = True
            self._cyclic = self._expected_nmt == _NMT_STATE_CODES['OPERATIONAL']
            self._missed_feedback = 0
            self.in_safe_state = False

    def fault_reset(self) -> None:
        """Clear a latched fault: reset the drive's fault (bit 7 edge) and the driver's latch.
        Call :meth:`enable` afterwards to resume; raises if the drive is unreachable."""
        with self._io_lock:
            if self._needs_reset_communication:
                self._reset_communication_and_configure()
                return
            if self._fault is not None and self._fault.source == 'heartbeat':
                self._start_master_heartbeat()
            self.fault_reset_drive()
            self.sdo_read(eod.ERROR_REGISTER)
            self._reachable = True
            self._fault = None
            self._fault_handled.clear()
            self._missed_feedback = 0

    def _reset_communication_and_configure(self) -> None:
        """CAN passive (0x8120) is left only by NMT reset communication, which also drops the
        PDO mapping and the heartbeats: so a full configuration follows (not enabled)."""
        assert self.node is not None
        self._set_expected_nmt(None)
        self._bootup.clear()
        self.node.nmt.send_command(_NMT_RESET_COMMUNICATION)
        self.safe_state_log.append('NMT reset communication sent (CAN passive recovery)')
        if not self._bootup.wait(self.config.state_timeout_s):
            raise EposStateError('no boot-up frame after NMT reset communication within '
                                 f'{self.config.state_timeout_s:.3f} s')
        self._needs_reset_communication = False
        self._configure()
        self._missed_feedback = 0

    # ------------------------------------------------------------------ heartbeat
    def keep_alive(self) -> None:
        """Send the master heartbeat if one is due.  Call it from the control loop every
        period (``cycle()`` and every SDO transfer call it too).

        The heartbeat is deliberately NOT a timer: ``network.send_periodic`` on socketcan hands
        the frame to the kernel's broadcast manager, which keeps sending while Python hangs,
        and the drive would go on applying the last 0x2030 setpoint.  Sent from the loop, a
        stalled loop silences the heartbeat and the drive's consumer (0x1016) switches the
        power stage off within the consumer time.
        """
        if not self._master_hb_on or self.network is None or self.read_only:
            return
        now = time.monotonic()
        if now < self._master_hb_next_s:
            return
        period = self.config.heartbeat_period_s
        # a late call does not queue a burst: the next one is one period after this one
        self._master_hb_next_s = max(self._master_hb_next_s + period, now + 0.5 * period)
        try:
            self.network.send_message(0x700 + self.config.master_node_id, bytes([5]))
        except can.CanError as exc:  # bus gone: the drive's consumer will act
            logger.warning('EPOS %d: master heartbeat not sent: %s', self.config.node_id, exc)

    def _start_master_heartbeat(self) -> None:
        self._master_hb_on = True
        self._master_hb_next_s = 0.0
        self.keep_alive()

    def _stop_master_heartbeat(self) -> None:
        self._master_hb_on = False

    def _on_heartbeat(self, nmt_state: int) -> None:
        if nmt_state == 0:
            self._bootup.set()
        self._hb_last_s = time.monotonic()
        self._hb_state = nmt_state
        expected = self._expected_nmt
        since_s = time.monotonic() - self._expected_nmt_since_s
        settling = since_s < 3 * self.config.heartbeat_period_s
        if (expected is not None and nmt_state != expected and self._fault is None
                and not settling):
            names = {0: 'boot-up', 4: 'STOPPED', 5: 'OPERATIONAL', 127: 'PRE-OPERATIONAL'}
            self._latch_fault(DriveFault(
                'nmt', f'drive NMT state {names.get(nmt_state, nmt_state)} in heartbeat, '
                f'expected {names.get(expected, expected)}'))

    def _on_emcy(self, emcy: canopen.emcy.EmcyError) -> None:
        if emcy.code & 0xFF00 == 0:
            logger.info('EPOS %d: EMCY error reset', self.config.node_id)
            return
        if self._configuring and emcy.code == 0x7320:
            # expected after changing the encoder resolution; the fault reset that follows
            # the configuration clears it (and enable() checks the state again)
            logger.info('EPOS %d: EMCY 0x7320 after a sensor configuration change',
                        self.config.node_id)
            return
        if emcy.code in eod.EMCY_NEEDS_RESET_COMMUNICATION:
            self._needs_reset_communication = True
        self._latch_fault(DriveFault('emcy', eod.emcy_name(emcy.code), emcy.code))

    def report_fault(self, source: str, name: str, code: int | None = None) -> None:
        """Latch a fault seen outside the driver (e.g. 'bus': CAN bus-off reported by the CAN
        controller).  Like any fault: safe state (by the monitor thread), ``cycle()`` raises
        until :meth:`fault_reset` and :meth:`enable`."""
        self._latch_fault(DriveFault(source, name, code))

    def _latch_fault(self, fault: DriveFault) -> None:
        self.fault_history.append(fault)
        if self._fault is None:
            logger.error('EPOS %d fault: %s', self.config.node_id, fault.description)
            self._fault = fault
            self._enabled = False
            self._wake.set()

    def _monitor_loop(self) -> None:
        cfg = self.config
        period = min(cfg.heartbeat_consumer_time_s / 10.0, 0.01)
        while not self._stop.is_set():
            self._wake.wait(period)
            self._wake.clear()
            if self._stop.is_set():
                return
            last = self._hb_last_s
            if (self._expected_nmt is not None and last is not None and self._fault is None
                    and time.monotonic() - last > cfg.heartbeat_consumer_time_s):
                self._latch_fault(DriveFault(
                    'heartbeat', f'heartbeat lost (none for {cfg.heartbeat_consumer_time_s:.3f} s)',
                    None))
            fault = self._fault
            if fault is not None and not self._fault_handled.is_set():
                self._fault_handled.set()
                try:
                    self.enter_safe_state(f'fault: {fault.description}')
                except Exception as exc:  # never let the monitor die
                    logger.exception('safe state failed: %s', exc)

    # ------------------------------------------------------------------ cyclic
    def cycle(self, output_torque_nm: float) -> DriveFeedback:
        """Send the torque (as current) for this period, SYNC, and return the feedback.

        Raises EposFaultError when a fault is latched (the driver is then in the safe state),
        EposStateError when the drive is not enabled.  A non-finite torque is refused: it
        latches a 'command' fault (safe state) and raises EposFaultError.
        """
        if not math.isfinite(output_torque_nm):
            self._latch_fault(DriveFault('command', f'non-finite torque command '
                                         f'{output_torque_nm!r} N m'))
            self._handle_fault_now()
        return self.cycle_current(self.scaling.output_torque_nm_to_setpoint_ma(output_torque_nm))

    def cycle_current(self, current_ma: int) -> DriveFeedback:
        """Like :meth:`cycle` with the current setpoint in mA (clamped to the peak limit)."""
        if self._fault is not None:
            self._handle_fault_now()
        if not self._enabled or not self._cyclic:
            raise EposStateError('drive not enabled: call bring_up() / enable() first')
        limit = int(self.scaling.output_current_limit_ma)
        setpoint = max(-limit, min(limit, int(current_ma)))
        self.keep_alive()
        timeout_s = self.config.feedback_timeout_s
        assert timeout_s is not None
        with self._io_lock:
            self._send_rpdo(setpoint)
            complete, fresh = self._sync_and_wait(timeout_s)
            with self._fb_cond:
                fresh = fresh and not self._resync
                self._resync = False
        if fresh:
            self._missed_feedback = 0
        else:
            self._missed_feedback += 1
            if self._missed_feedback >= self.config.max_missed_feedback:
                self._latch_fault(DriveFault(
                    'feedback', f'no TPDO for {self._missed_feedback} consecutive cycles'))
                self._handle_fault_now()
            if complete is None:
                raise EposStateError('no feedback received from the drive yet')
        assert complete is not None
        feedback = self._decode_feedback(complete, fresh)
        self._validate_feedback(feedback)
        return feedback

    def sample_feedback(self) -> DriveFeedback | None:
        """The encoder in a drive fault: a SYNC without a setpoint and the TPDOs it answers
        (the drive keeps its PDOs in NMT operational whatever its device state).  None when the
        drive is not reachable (no or a lost heartbeat, not connected) or did not answer."""
        if self.network is None or self._hb_last_s is None or self.read_only or (
                self._fault is not None and self._fault.source == 'heartbeat'):
            return None
        timeout_s = self.config.feedback_timeout_s
        assert timeout_s is not None
        self.keep_alive()
        try:
            with self._io_lock:
                complete, fresh = self._sync_and_wait(timeout_s)
        except can.CanError:
            return None
        if complete is None or not fresh:
            return None
        feedback = self._decode_feedback(complete, True)
        # only plausibility: the device state is known to be a fault (no new latch from here)
        if abs(feedback.velocity_rpm) > self.config.max_speed_rpm:
            return None
        return feedback

    def _sync_and_wait(self, timeout_s: float) -> tuple[Any, bool]:
        """One SYNC, then wait up to ``timeout_s`` for the TPDOs that answer it: (the newest
        complete feedback, whether it answers this SYNC).  Caller holds the io lock."""
        seq = self._transmit_sync(waiting=True)
        deadline = time.monotonic() + timeout_s
        with self._fb_cond:
            while self._complete is None or self._complete[0] != seq:
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    break
                self._fb_cond.wait(remaining)
            self._waiting_seq = None
            complete = self._complete
            return complete, complete is not None and complete[0] == seq

    def _transmit_sync(self, waiting: bool = False) -> int:
        """Send one SYNC and register it as awaiting TPDO1 and TPDO2; returns its number."""
        assert self.network is not None
        with self._fb_cond:
            self._sync_seq += 1
            seq = self._sync_seq
            now = time.monotonic()
            self._prune_pending(now)
            self._pending.append(_PendingSync(seq, now))
            self._waiting_seq = seq if waiting else None
        self.network.sync.transmit()
        return seq

    def _prune_pending(self, now: float) -> None:
        """Forget SYNCs whose TPDOs are overdue beyond ``tpdo_lost_after_s`` (lost frames)."""
        lost_after = self.config.tpdo_lost_after_s
        assert lost_after is not None
        while self._pending and now - self._pending[0].sent_s > lost_after:
            self.feedback_counters['lost'] += self._pending.popleft().missing()

    def _reset_sync_matching(self) -> None:
        with self._fb_cond:
            self._pending.clear()
            self._complete = None
            self._resync = False

    def _send_rpdo(self, setpoint_ma: int) -> None:
        assert self.node is not None
        rpdo = self.node.rpdo[1]
        rpdo[0].raw = setpoint_ma
        rpdo[1].raw = self._controlword
        rpdo[2].raw = self._outputs
        rpdo.transmit()

    def _decode_feedback(self, complete: tuple[int, float, tuple[int, ...], tuple[int, ...]],
                         fresh: bool) -> DriveFeedback:
        seq, sent_s, (statusword, position), tpdo2 = complete
        velocity, current = tpdo2[0], tpdo2[1]
        outputs = tpdo2[2] if len(tpdo2) > 2 else self._outputs_readback
        if len(tpdo2) > 2 and fresh:
            self._outputs_readback = outputs
        sc = self.scaling
        return DriveFeedback(
            stamp_s=sent_s,
            fresh=fresh,
            statusword=statusword,
            state=eod.decode_state(statusword),
            position_quadcounts=position,
            velocity_rpm=velocity,
            current_ma=current,
            digital_outputs=outputs,
            actuator_angle_rad=sc.quadcounts_to_output_rad(position),
            actuator_velocity_rad_s=sc.motor_rpm_to_output_rad_s(velocity),
            motor_torque_nm=sc.current_ma_to_output_torque_nm(current),
            current_limit_active=self._has_i2t_bit and eod.current_limit_active(statusword),
            sync_seq=seq,
        )

    def _validate_feedback(self, fb: DriveFeedback) -> None:
        fault: DriveFault | None = None
        limit = self.scaling.output_current_limit_ma
        if fb.state is DriveState.FAULT or fb.state is DriveState.FAULT_REACTION_ACTIVE:
            fault = DriveFault('statusword', f'drive reports FAULT (statusword '
                               f'0x{fb.statusword:04X})')
        elif fb.state is not DriveState.OPERATION_ENABLED and fb.fresh:
            fault = DriveFault('statusword', f'drive left Operation Enabled: {fb.state.value} '
                               f'(statusword 0x{fb.statusword:04X})')
        elif abs(fb.current_ma) > 1.1 * limit:
            fault = DriveFault('feedback', f'current actual {fb.current_ma} mA beyond the '
                               f'limit {limit} mA')
        elif abs(fb.velocity_rpm) > self.config.max_speed_rpm:
            fault = DriveFault('feedback', f'velocity actual {fb.velocity_rpm} rpm beyond '
                               f'{self.config.max_speed_rpm} rpm')
        if fault is not None:
            self._latch_fault(fault)
            self._handle_fault_now()

    def _handle_fault_now(self) -> None:
        """Enter the safe state in the caller's thread (if the monitor has not) and raise."""
        fault = self._fault
        assert fault is not None
        if not self._fault_handled.is_set():
            self._fault_handled.set()
            self.enter_safe_state(f'fault: {fault.description}')
        raise EposFaultError(fault)

    # ------------------------------------------------------------------ digital outputs
    def set_digital_outputs(self, state_bits: int, mask_bits: int) -> None:
        """Change the output bits in ``mask_bits`` (0x2078 sub 1 layout).  While cyclic, the new
        word goes out with the next RPDO; otherwise it is written by SDO now."""
        if not 0 <= state_bits <= 0xFFFF or not 0 <= mask_bits <= 0xFFFF:
            raise ValueError('digital output bits must be 16-bit values')
        if mask_bits & ~self.config.digital_output_mask:
            raise ValueError(f'output bits 0x{mask_bits:04X} are outside the configured mask '
                             f'0x{self.config.digital_output_mask:04X}')
        previous = self._outputs
        self._outputs = (self._outputs & ~mask_bits) | (state_bits & mask_bits)
        if self._cyclic and not self.output_readback_mapped and self._outputs != previous:
            self._outputs_readback = None  # no cyclic read-back: unknown until read by SDO
        if (self.node is not None and not self._cyclic and self._hb_last_s is not None
                and self._reachable):
            with self._io_lock:
                self.sdo_write(eod.DIGITAL_OUTPUTS, eod.DIGITAL_OUTPUTS_STATE_SUB, self._outputs)
                self._outputs_readback = self.sdo_read(eod.DIGITAL_OUTPUTS,
                                                       eod.DIGITAL_OUTPUTS_STATE_SUB)

    def digital_outputs_readback(self) -> int | None:
        """Output word last reported by the drive (TPDO2 or SDO), None if unknown."""
        return self._outputs_readback

    @property
    def digital_outputs_commanded(self) -> int:
        return self._outputs

    # ------------------------------------------------------------------ safe state / shutdown
    def enter_safe_state(self, reason: str) -> None:
        """Current 0, safe-state hooks (brake policy), controlword Shutdown.  Best effort."""
        if self.read_only:  # never enabled anything; a check must not write
            self.safe_state_log.append(f'read-only: safe state not applied ({reason})')
            return
        with self._io_lock:
            self.safe_state_log.append(f'enter safe state: {reason}')
            self._enabled = False
            heartbeat_lost = self._fault is not None and self._fault.source == 'heartbeat'
            # before the first heartbeat we have not enabled the power stage, and a drive that
            # never answered would only cost SDO timeouts here
            reachable = not heartbeat_lost and self._hb_last_s is not None
            self._reachable = reachable
            if not reachable and self._hb_last_s is None:
                self.safe_state_log.append('no heartbeat from the drive yet: SDO steps skipped')
            if heartbeat_lost:
                self._stop_master_heartbeat()
                self.safe_state_log.append('drive heartbeat lost: master heartbeat stopped so '
                                           "the drive's consumer (0x1016) disables it")
            if self._cyclic and self.node is not None and self.network is not None:
                try:
                    self._controlword = eod.CW_SHUTDOWN
                    self._send_rpdo(0)
                    self._transmit_sync()
                    self.safe_state_log.append('RPDO current 0 + Shutdown sent')
                except Exception as exc:
                    self.safe_state_log.append(f'RPDO current 0 failed: {exc}')
            self._cyclic = False
            steps: list[tuple[str, Callable[[], None]]] = []
            if reachable:
                steps.append(('SDO current setpoint 0',
                              lambda: self.sdo_write(eod.CURRENT_SETPOINT, 0, 0)))
            for hook in self._safe_state_hooks:
                steps.append((f'hook {getattr(hook, "__qualname__", hook)}', hook))
            if reachable:
                steps.append(('controlword Shutdown 0x06',
                              lambda: self._write_controlword(eod.CW_SHUTDOWN)))
            for name, step in steps:
                try:
                    step()
                    self.safe_state_log.append(f'{name}: ok')
                except Exception as exc:
                    self.safe_state_log.append(f'{name}: FAILED ({exc})')
            self.in_safe_state = True

    def shutdown(self) -> None:
        """Orderly disable: current 0, brake per policy, Shutdown, NMT pre-operational."""
        if self.node is None or self._hb_last_s is None or self.read_only:
            return
        with self._io_lock:
            self.enter_safe_state('shutdown')
            self._set_expected_nmt(None)
            if self._reachable:
                try:  # stop the drive watching us before our heartbeat stops
                    self.sdo_write(eod.CONSUMER_HEARTBEAT, 1, 0)
                    self.safe_state_log.append('drive heartbeat consumer 0x1016 off: ok')
                except EposError as exc:
                    self.safe_state_log.append(f'drive heartbeat consumer off: FAILED ({exc})')
                self.node.nmt.send_command(_NMT_ENTER_PRE_OPERATIONAL)
                self.safe_state_log.append('NMT pre-operational sent')
            self._stop_master_heartbeat()
            self._hb_last_s = None
