"""Project-owned object dictionary of the EPOS 24/5 (first generation) and DSP-402 helpers.

maxon's public EDS is for the 70/10 (``maxon-70_10.eds``; python-canopen needs a DOMAIN entry
removed to load it) and lists far more than the bridge needs, so the objects the bridge uses are
built here in code and shared by the master (:class:`~.epos.EposDriver`, as the
``RemoteNode`` dictionary) and the simulated drive (:class:`~.sim_epos.SimEpos`, as the
``LocalNode`` dictionary).  Object indices, types and meanings follow maxon's "EPOS Firmware
Specification" (doc 798675-03, 2010), types checked against the EDS; anything the bridge does
not use is left out on purpose.

Also here: controlword commands, statusword decoding (DSP-402 state machine), EMCY error code
names and SDO abort code names, so that every module reports the same words.
"""

from __future__ import annotations

import enum

from canopen import objectdictionary as odm
from canopen.objectdictionary import ObjectDictionary, ODRecord, ODVariable

# ------------------------------------------------------------------ object indices
DEVICE_TYPE = 0x1000
ERROR_REGISTER = 0x1001
ERROR_HISTORY = 0x1003
COB_ID_SYNC = 0x1005
COB_ID_EMCY = 0x1014
CONSUMER_HEARTBEAT = 0x1016
PRODUCER_HEARTBEAT = 0x1017
IDENTITY = 0x1018
RPDO_COMM = 0x1400
RPDO_MAP = 0x1600
TPDO_COMM = 0x1800
TPDO_MAP = 0x1A00
VERSION = 0x2003
VERSION_SOFTWARE_SUB = 1
VERSION_HARDWARE_SUB = 2
VERSION_APPLICATION_NUMBER_SUB = 3
VERSION_APPLICATION_VERSION_SUB = 4
MISC_CONFIG = 0x2008
#: 0x2008 bit 3: velocity measured from the encoder pulse time (finer than 1 quadcount / ms).
MISC_CONFIG_PULSE_TIME_VELOCITY_BIT = 0x0008
CURRENT_SETPOINT = 0x2030
DIGITAL_OUTPUTS = 0x2078
DIGITAL_OUTPUTS_STATE_SUB = 1
DIGITAL_OUTPUTS_MASK_SUB = 2
DIGITAL_OUTPUTS_POLARITY_SUB = 3
#: 0x2079 sub n: the output functionality driven on digital output n (n = 1..4).
DIGITAL_OUTPUT_CONFIG = 0x2079
#: 0x2079 function codes of the general purpose outputs A..D (= bit number in 0x2078 sub 1).
OUTPUT_FUNCTION_GENERAL_PURPOSE = {'A': 15, 'B': 14, 'C': 13, 'D': 12}
ENCODER = 0x2210
ENCODER_PULSE_NUMBER_SUB = 1
ENCODER_SENSOR_TYPE_SUB = 2
CONTROLWORD = 0x6040
STATUSWORD = 0x6041
MODES_OF_OPERATION = 0x6060
MODES_OF_OPERATION_DISPLAY = 0x6061
POSITION_ACTUAL = 0x6064
VELOCITY_ACTUAL = 0x606C
CURRENT_ACTUAL = 0x6078
MOTOR_TYPE = 0x6402
MOTOR_TYPE_NAMES = {1: 'brushed DC motor', 10: 'EC motor, sinusoidal commutation',
                    11: 'EC motor, block commutation'}
MOTOR_DATA = 0x6410
MOTOR_CONTINUOUS_CURRENT_SUB = 1
MOTOR_OUTPUT_CURRENT_LIMIT_SUB = 2
MOTOR_POLE_PAIRS_SUB = 3
MOTOR_MAX_SPEED_SUB = 4
MOTOR_THERMAL_TIME_CONSTANT_SUB = 5

#: maxon motor's CANopen vendor id.
MAXON_VENDOR_ID = 0x000000FB
#: 0x2003 sub 2 hardware versions (firmware specification, table "Hardware versions"); the low
#: nibble is the hardware revision (6210h and 6211h are both EPOS 24/5).
HARDWARE_FAMILIES = {0x6010: 'EPOS 24/1', 0x6210: 'EPOS 24/5', 0x6410: 'EPOS 70/10',
                     0x6610: 'MCD EPOS 60 W'}
HARDWARE_EPOS_24_5 = 0x6210
#: 0x2003 sub 1 software versions where what the bridge relies on appeared (firmware
#: specification, firmware version history).
FIRMWARE_HEARTBEAT_CONSUMER = 0x2030  # consumer 0x1016; PDO COB-ID valid bit evaluated
FIRMWARE_I2T_STATUS_BIT = 0x2032  # statusword bit 11 "internal limit active"
FIRMWARE_PDO_LOSS_FIXED = 0x2033  # "sporadic losing of TxSDO, RxPDO or TxPDO" at high bus load
#: Number of PDOs of each direction on the EPOS (docs/hardware.md: 4 RPDO, 4 TPDO).
N_PDO = 4
#: Mapping entries per PDO (docs/hardware.md: up to 8 objects each).
N_PDO_ENTRIES = 8
#: Bit 31 of a PDO COB-ID: PDO not valid.
PDO_NOT_VALID = 1 << 31
#: Transmission type 1: transmit / apply on every SYNC.
TRANSMISSION_ON_SYNC = 1
#: Transmission type 255: event driven (manufacturer specific).
TRANSMISSION_EVENT = 255

# ------------------------------------------------------------------ controlword
CW_SHUTDOWN = 0x0006
CW_SWITCH_ON = 0x0007
CW_ENABLE_OPERATION = 0x000F
CW_DISABLE_VOLTAGE = 0x0000
CW_QUICK_STOP = 0x0002
CW_FAULT_RESET_BIT = 0x0080

# ------------------------------------------------------------------ modes of operation
MODE_PROFILE_POSITION = 1
MODE_PROFILE_VELOCITY = 3
MODE_HOMING = 6
MODE_POSITION = -1
MODE_VELOCITY = -2
MODE_CURRENT = -3
MODE_DIAGNOSTIC = -4
MODE_MASTER_ENCODER = -5
MODE_STEP_DIRECTION = -6
VALID_MODES = frozenset(
    {
        MODE_PROFILE_POSITION,
        MODE_PROFILE_VELOCITY,
        MODE_HOMING,
        MODE_POSITION,
        MODE_VELOCITY,
        MODE_CURRENT,
        MODE_DIAGNOSTIC,
        MODE_MASTER_ENCODER,
        MODE_STEP_DIRECTION,
    }
)


# ------------------------------------------------------------------ statusword
class DriveState(enum.Enum):
    """DSP-402 power state machine states, decoded from the statusword 0x6041."""

    NOT_READY_TO_SWITCH_ON = 'not ready to switch on'
    SWITCH_ON_DISABLED = 'switch on disabled'
    READY_TO_SWITCH_ON = 'ready to switch on'
    SWITCHED_ON = 'switched on'
    OPERATION_ENABLED = 'operation enabled'
    QUICK_STOP_ACTIVE = 'quick stop active'
    FAULT_REACTION_ACTIVE = 'fault reaction active'
    FAULT = 'fault'
    UNKNOWN = 'unknown'


#: (mask, value, state): DSP-402 statusword patterns; the EPOS patterns of docs/hardware.md agree
#: (Switch On Disabled x1xx 0000, Ready 01x 0001, Switched On 01x 0011, Enabled 01x 0111,
#: Fault x 1000).
_STATE_PATTERNS: tuple[tuple[int, int, DriveState], ...] = (
    (0x004F, 0x0000, DriveState.NOT_READY_TO_SWITCH_ON),
    (0x004F, 0x0040, DriveState.SWITCH_ON_DISABLED),
    (0x006F, 0x0021, DriveState.READY_TO_SWITCH_ON),
    (0x006F, 0x0023, DriveState.SWITCHED_ON),
    (0x006F, 0x0027, DriveState.OPERATION_ENABLED),
    (0x006F, 0x0007, DriveState.QUICK_STOP_ACTIVE),
    (0x004F, 0x000F, DriveState.FAULT_REACTION_ACTIVE),
    (0x004F, 0x0008, DriveState.FAULT),
)

#: Canonical statusword of each state as the simulated drive reports it (bit 8 "offset current
#: measured" is set on the EPOS once the power stage has calibrated, cf. the pattern in
#: docs/hardware.md).
STATUSWORD_OF_STATE: dict[DriveState, int] = {
    DriveState.NOT_READY_TO_SWITCH_ON: 0x0000,
    DriveState.SWITCH_ON_DISABLED: 0x0140,
    DriveState.READY_TO_SWITCH_ON: 0x0121,
    DriveState.SWITCHED_ON: 0x0123,
    DriveState.OPERATION_ENABLED: 0x0137,
    DriveState.QUICK_STOP_ACTIVE: 0x0117,
    DriveState.FAULT_REACTION_ACTIVE: 0x011F,
    DriveState.FAULT: 0x0108,
}

SW_VOLTAGE_ENABLED_BIT = 0x0010
SW_WARNING_BIT = 0x0080
SW_REMOTE_BIT = 0x0200
SW_INTERNAL_LIMIT_BIT = 0x0800  # EPOS: I2t current limit active


def decode_state(statusword: int) -> DriveState:
    """Decode the DSP-402 state from a statusword; UNKNOWN for out-of-range / no pattern."""
    if not isinstance(statusword, int) or not 0 <= statusword <= 0xFFFF:
        return DriveState.UNKNOWN
    for mask, value, state in _STATE_PATTERNS:
        if statusword & mask == value:
            return state
    return DriveState.UNKNOWN


def measure_init(statusword: int) -> bool:
    """Statusword "Measure Init" (x1xx xxx1 x011 0011): motor measurement during the first
    enable after power-on."""
    return statusword & 0x417F == 0x4133


def current_limit_active(statusword: int) -> bool:
    """Statusword bit 11: the EPOS I2t current limit is active (docs/hardware.md)."""
    return bool(statusword & SW_INTERNAL_LIMIT_BIT)


# ------------------------------------------------------------------ EMCY and SDO abort names
#: EPOS EMCY error codes and the error register 0x1001 the drive sets with each (firmware
#: specification, error code overview).  Unknown codes fall back to the DS-301 class.
EMCY_TABLE: dict[int, tuple[str, int]] = {
    0x0000: ('no error', 0x00),
    0x1000: ('generic error', 0x01),
    0x2310: ('over-current', 0x02),
    0x3210: ('over-voltage', 0x04),
    0x3220: ('under-voltage', 0x04),
    0x4210: ('over-temperature', 0x08),
    0x5113: ('supply voltage (+5 V) too low', 0x04),
    0x6100: ('internal software error', 0x20),
    0x6320: ('software parameter error', 0x20),
    0x7320: ('position sensor error', 0x20),
    0x8110: ('CAN overrun (objects lost)', 0x10),
    0x8111: ('CAN overrun', 0x10),
    0x8120: ('CAN passive mode', 0x10),
    0x8130: ('CAN life guard / heartbeat error', 0x10),
    0x8150: ('CAN transmit COB-ID collision', 0x10),
    0x81FD: ('CAN bus off', 0x10),
    0x81FE: ('CAN Rx queue overrun', 0x10),
    0x81FF: ('CAN Tx queue overrun', 0x10),
    0x8210: ('CAN PDO length error', 0x10),
    0x8611: ('following error', 0x20),
    0xFF01: ('Hall sensor error', 0x80),
    0xFF02: ('index processing error', 0x80),
    0xFF03: ('encoder resolution error', 0x80),
    0xFF04: ('Hall sensor not found', 0x80),
    0xFF06: ('negative limit switch', 0x80),
    0xFF07: ('positive limit switch', 0x80),
    0xFF08: ('Hall angle detection error', 0x80),
    0xFF09: ('software position limit', 0x80),
    0xFF0A: ('position sensor breach', 0x80),
    0xFF0B: ('system overloaded', 0x20),
}
EMCY_NAMES: dict[int, str] = {code: name for code, (name, _) in EMCY_TABLE.items()}
#: EMCY codes whose recovery is NMT reset communication, not a fault reset (CAN passive).
EMCY_NEEDS_RESET_COMMUNICATION = frozenset({0x8120})


def emcy_error_register(code: int) -> int:
    """Error register 0x1001 the EPOS sets with EMCY ``code`` (generic 0x01 if not listed)."""
    return EMCY_TABLE.get(code, ('', 0x01))[1]


_EMCY_CLASSES: tuple[tuple[int, int, str], ...] = (
    (0xF000, 0x2000, 'current'),
    (0xF000, 0x3000, 'voltage'),
    (0xF000, 0x4000, 'temperature'),
    (0xFF00, 0x5000, 'device hardware'),
    (0xF000, 0x6000, 'device software'),
    (0xFF00, 0x7000, 'additional modules'),
    (0xF000, 0x8000, 'monitoring'),
    (0xFF00, 0x9000, 'external error'),
    (0xFF00, 0xFF00, 'device specific'),
)


def emcy_name(code: int) -> str:
    """Human-readable name of an EMCY error code (exact EPOS name or its DS-301 class)."""
    if code in EMCY_NAMES:
        return EMCY_NAMES[code]
    for mask, value, name in _EMCY_CLASSES:
        if code & mask == value:
            return f'{name} error 0x{code:04X}'
    return f'unknown error 0x{code:04X}'


#: DS-301 SDO abort codes.
SDO_ABORT_NAMES: dict[int, str] = {
    0x05030000: 'toggle bit not alternated',
    0x05040000: 'SDO protocol timed out',
    0x05040001: 'command specifier not valid or unknown',
    0x06010000: 'unsupported access to an object',
    0x06010001: 'attempt to read a write-only object',
    0x06010002: 'attempt to write a read-only object',
    0x06020000: 'object does not exist in the object dictionary',
    0x06040041: 'object cannot be mapped to the PDO',
    0x06040042: 'number and length of objects exceed PDO length',
    0x06060000: 'access failed due to a hardware error',
    0x06070010: 'data type does not match, length of service parameter does not match',
    0x06090011: 'subindex does not exist',
    0x06090030: 'value range of parameter exceeded',
    0x06090031: 'value of parameter written too high',
    0x06090032: 'value of parameter written too low',
    0x08000000: 'general error',
    0x08000020: 'data cannot be transferred or stored to the application',
    0x08000021: 'data cannot be transferred because of local control',
    0x08000022: 'data cannot be transferred because of the present device state',
    # maxon specific (firmware specification, SDO abort codes)
    0x0F00FFC0: 'the device is in wrong NMT state',
    0x0F00FFBF: 'the RS232 command is illegal',
    0x0F00FFBE: 'the password is wrong',
    0x0F00FFBC: 'the device is not in service mode',
}


def sdo_abort_name(code: int) -> str:
    """Name of an SDO abort code."""
    return SDO_ABORT_NAMES.get(code, f'unknown abort code 0x{code:08X}')


# ------------------------------------------------------------------ dictionary builder
def _var(
    name: str,
    index: int,
    subindex: int,
    data_type: int,
    access: str,
    default: int = 0,
    pdo_mappable: bool = False,
    minimum: int | None = None,
    maximum: int | None = None,
) -> ODVariable:
    var = ODVariable(name, index, subindex)
    var.data_type = data_type
    var.access_type = access
    var.default = default
    var.pdo_mappable = pdo_mappable
    var.min = minimum
    var.max = maximum
    return var


def _record(name: str, index: int, members: list[ODVariable]) -> ODRecord:
    rec = ODRecord(name, index)
    highest = max(m.subindex for m in members)
    rec.add_member(_var('Highest sub-index supported', index, 0, odm.UNSIGNED8, 'ro', highest))
    for m in members:
        rec.add_member(m)
    return rec


def build_epos_od(node_id: int) -> ObjectDictionary:
    """Build the project's EPOS 24/5 object dictionary for ``node_id`` (1..127).

    Defaults are the state of a drive straight out of reset: PDOs mapped differently from what
    the bridge needs (event driven, statusword only), so a missing remap shows up in tests.
    """
    if not 1 <= node_id <= 127:
        raise ValueError(f'node_id must be in 1..127, got {node_id!r}')
    od = ObjectDictionary()
    od.node_id = node_id
    u8, u16, u32 = odm.UNSIGNED8, odm.UNSIGNED16, odm.UNSIGNED32
    i8, i16, i32 = odm.INTEGER8, odm.INTEGER16, odm.INTEGER32

    od.add_object(_var('Device type', DEVICE_TYPE, 0, u32, 'ro', 0x00020192))
    od.add_object(_var('Error register', ERROR_REGISTER, 0, u8, 'ro', 0))
    hist = odm.ODArray('Error history', ERROR_HISTORY)
    hist.add_member(_var('Number of errors', ERROR_HISTORY, 0, u8, 'rw', 0))
    for sub in range(1, 6):
        hist.add_member(_var(f'Error history {sub}', ERROR_HISTORY, sub, u32, 'ro', 0))
    od.add_object(hist)
    od.add_object(_var('COB-ID SYNC', COB_ID_SYNC, 0, u32, 'rw', 0x80))
    od.add_object(_var('COB-ID EMCY', COB_ID_EMCY, 0, u32, 'ro', 0x80 + node_id))
    cons = odm.ODArray('Consumer heartbeat time', CONSUMER_HEARTBEAT)
    cons.add_member(_var('Number of entries', CONSUMER_HEARTBEAT, 0, u8, 'ro', 1))
    cons.add_member(_var('Consumer heartbeat time 1', CONSUMER_HEARTBEAT, 1, u32, 'rw', 0))
    od.add_object(cons)
    od.add_object(_var('Producer heartbeat time', PRODUCER_HEARTBEAT, 0, u16, 'rw', 0))
    od.add_object(
        _record(
            'Identity',
            IDENTITY,
            [
                _var('Vendor ID', IDENTITY, 1, u32, 'ro', MAXON_VENDOR_ID),
                _var('Product code', IDENTITY, 2, u32, 'ro', 0),
                _var('Revision number', IDENTITY, 3, u32, 'ro', 0),
                _var('Serial number', IDENTITY, 4, u32, 'ro', 0),
            ],
        )
    )

    for n in range(N_PDO):
        for comm, mapping, base, kind in (
            (RPDO_COMM, RPDO_MAP, 0x200, 'Receive'),
            (TPDO_COMM, TPDO_MAP, 0x180, 'Transmit'),
        ):
            cob_default = base + 0x100 * n + node_id
            if n > 0:
                cob_default |= PDO_NOT_VALID
            members = [
                _var('COB-ID', comm + n, 1, u32, 'rw', cob_default),
                _var('Transmission type', comm + n, 2, u8, 'rw', TRANSMISSION_EVENT),
            ]
            if kind == 'Transmit':
                members.append(_var('Inhibit time', comm + n, 3, u16, 'rw', 0))
            od.add_object(_record(f'{kind} PDO {n + 1} parameter', comm + n, members))
            default_map = (STATUSWORD << 16 | 16) if kind == 'Transmit' else (
                CONTROLWORD << 16 | 16
            )
            mrec = ODRecord(f'{kind} PDO {n + 1} mapping', mapping + n)
            mrec.add_member(
                _var('Number of mapped objects', mapping + n, 0, u8, 'rw', 1 if n == 0 else 0)
            )
            for sub in range(1, N_PDO_ENTRIES + 1):
                mrec.add_member(
                    _var(
                        f'Mapping entry {sub}',
                        mapping + n,
                        sub,
                        u32,
                        'rw',
                        default_map if (n == 0 and sub == 1) else 0,
                    )
                )
            od.add_object(mrec)

    od.add_object(
        _record(
            'Version',
            VERSION,
            [
                _var('Software version', VERSION, 1, u16, 'ro', FIRMWARE_PDO_LOSS_FIXED),
                _var('Hardware version', VERSION, 2, u16, 'ro', HARDWARE_EPOS_24_5),
                _var('Application number', VERSION, 3, u16, 'ro', 0),
                _var('Application version', VERSION, 4, u16, 'ro', 0),
                _var('Internal object', VERSION, 5, u16, 'ro', 0),
            ],
        )
    )
    od.add_object(_var('Miscellaneous configuration', MISC_CONFIG, 0, u16, 'rw', 0))
    od.add_object(
        _record(
            'Configuration of digital outputs',
            DIGITAL_OUTPUT_CONFIG,
            [_var(f'Configuration of digital output {n}', DIGITAL_OUTPUT_CONFIG, n, u16, 'rw',
                  16 - n) for n in range(1, 5)],
        )
    )
    od.add_object(_var('Motor type', MOTOR_TYPE, 0, u16, 'rw', 10))
    od.add_object(
        _var('Current mode setting value', CURRENT_SETPOINT, 0, i16, 'rw', 0, pdo_mappable=True)
    )
    od.add_object(
        _record(
            'Digital outputs',
            DIGITAL_OUTPUTS,
            [
                _var('Digital outputs state', DIGITAL_OUTPUTS, 1, u16, 'rw', 0, True),
                _var('Digital outputs mask', DIGITAL_OUTPUTS, 2, u16, 'rw', 0),
                _var('Digital outputs polarity', DIGITAL_OUTPUTS, 3, u16, 'rw', 0),
            ],
        )
    )
    od.add_object(
        _record(
            'Incremental encoder 1',
            ENCODER,
            [
                _var('Encoder pulse number', ENCODER, 1, u16, 'rw', 500, minimum=16, maximum=7500),
                _var('Position sensor type', ENCODER, 2, u16, 'rw', 1),
            ],
        )
    )
    od.add_object(_var('Controlword', CONTROLWORD, 0, u16, 'rw', 0, pdo_mappable=True))
    od.add_object(_var('Statusword', STATUSWORD, 0, u16, 'ro', 0, pdo_mappable=True))
    od.add_object(
        _var('Modes of operation', MODES_OF_OPERATION, 0, i8, 'rw', MODE_PROFILE_POSITION)
    )
    od.add_object(
        _var(
            'Modes of operation display',
            MODES_OF_OPERATION_DISPLAY,
            0,
            i8,
            'ro',
            MODE_PROFILE_POSITION,
        )
    )
    od.add_object(_var('Position actual value', POSITION_ACTUAL, 0, i32, 'ro', 0, True))
    od.add_object(_var('Velocity actual value', VELOCITY_ACTUAL, 0, i32, 'ro', 0, True))
    od.add_object(_var('Current actual value', CURRENT_ACTUAL, 0, i16, 'ro', 0, True))
    od.add_object(
        _record(
            'Motor data',
            MOTOR_DATA,
            [
                _var('Continuous current limit', MOTOR_DATA, 1, u16, 'rw', 5000),
                _var('Output current limit', MOTOR_DATA, 2, u16, 'rw', 10000),
                _var('Pole pair number', MOTOR_DATA, 3, u8, 'rw', 1),
                _var('Maximal speed in current mode', MOTOR_DATA, 4, u16, 'rw', 25000),
                _var('Thermal time constant winding', MOTOR_DATA, 5, u16, 'rw', 40),
            ],
        )
    )
    return od
