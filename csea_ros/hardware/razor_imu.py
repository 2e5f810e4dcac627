"""Driver of the SparkFun SEN-10736 9DOF Razor IMU running the Razor AHRS firmware (pyserial).

Protocol (``docs/hardware.md``; firmware ptrbrtz/razor-9dof-ahrs v1.4.2,
talked to, not copied): 57600 baud 8N1; one frame every 20 ms (50 Hz); ``#o0``/``#o1`` stop /
start streaming; ``#ot`` text frames ``#YPR=yaw,pitch,roll\\r\\n`` in degrees; ``#ob`` binary
frames of 3 x float32 little endian (yaw, pitch, roll, degrees, 12 bytes); ``#f`` one frame;
``#sXY`` answers ``#SYNCHXY\\r\\n``.  Axes X forward, Y right, Z down; order yaw, pitch, roll.

Open sequence: ``#o0`` (quiet), flush, ``#ot``/``#ob``, ``#o1``, then ``#s<token>``; everything up
to the ``#SYNCH<token>\\r\\n`` answer is discarded, so what follows is frame aligned (essential
for the binary format, which has no framing).  In binary mode, ``resync_after_bad`` consecutive
rejected frames trigger a new ``#s`` sync (alignment lost after garbage).

Robust parsing, never raising into the caller's loop: garbage, partial lines (a new ``#`` before
the line ended, or more than ``max_line_bytes`` without a terminator), non-numeric fields, NaN /
Inf, out-of-range angles (|yaw| > 180, |pitch| > 90, |roll| > 180 deg) and implausible jumps
(``max_jump_deg`` between consecutive fresh samples) are counted in
:class:`ImuCounters` and rejected.  Serial errors (unplugged adapter) set ``connected`` False.

Shank angle: ``shank_angle_rad = sign * radians(<axis>) + offset_rad``; default axis 'pitch'
(rotation about Y = right, i.e. in the sagittal plane when the board is mounted on the shank with
X along the direction of walking), sign +1, offset 0; calibrate ``offset_rad`` / ``sign`` with the
leg in a known pose.

Using 50 Hz samples in a 1 kHz loop: the DEFAULT is ``gap_fill='hold'``: :meth:`RazorImu.estimate`
returns the last accepted sample's angle together with its age, and flags it stale beyond
``stale_after_s``; the loop knows how old its knee angle is, and noise is not amplified.  With
``'extrapolate'``, the angle is advanced with the rate between the last two samples for at most
``max_extrapolation_s`` (then held), which removes the hold's lag of up to rate x 20 ms at the
price of amplified sensor noise (the rate is a 20 ms difference quotient).

Timestamps: each accepted sample gets a ``time.monotonic()`` stamp taken when its bytes were read;
if several frames arrived in one read, the earlier ones are stamped one nominal period apart
before the read time.  So poll at the control rate (or use :meth:`RazorImu.start_reader`):
bytes left unread for a long time would be stamped late.  The rate check compares the mean
interval of the last ``rate_window`` samples with the nominal 50 Hz (``rate_tolerance``
relative).

Wrong baud rate: a pty ignores the baud rate, so the tests emulate a baud mismatch the way it
shows on a real port, as a byte stream that never forms a valid frame; the driver then reports
garbage, no valid samples, stale data and a failed rate check.
"""

from __future__ import annotations

import math
import re
import struct
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field

import serial

_TEXT_RE = re.compile(rb'^#YPR=([^,]*),([^,]*),([^,]*)$')
_BINARY_FRAME = struct.Struct('<3f')
_LIMITS_DEG = (180.0, 90.0, 180.0)  # yaw, pitch, roll
_AXES = ('yaw', 'pitch', 'roll')


@dataclass(frozen=True)
class RazorConfig:
    """Configuration of :class:`RazorImu`; ValueError names a bad field.

    Attributes:
        port: serial device ('/dev/ttyUSB0', or the pty name of the simulator).
        baudrate: 57600 for the Razor AHRS firmware.
        binary: binary frames (``#ob``) instead of text (``#ot``).
        axis: Razor angle used for the shank: 'yaw', 'pitch' (default) or 'roll'.
        sign: +1 or -1, direction of the shank angle.
        offset_rad: calibration offset added after the sign.
        nominal_rate_hz: frame rate of the firmware (50 Hz).
        rate_tolerance: allowed relative deviation of the measured rate.
        rate_window: samples used by the rate check.
        stale_after_s: older samples are stale (default 5 frame periods).
        gap_fill: 'hold' (default) or 'extrapolate', see the module docstring.
        max_extrapolation_s: extrapolation horizon with gap_fill='extrapolate'.
        sync_timeout_s: time allowed for the ``#SYNCH`` answer.
        max_line_bytes: a text line longer than this without terminator is discarded.
        resync_after_bad: consecutive bad binary frames before a new sync.
        max_jump_deg: an angle changing more than this from the previous accepted (non-stale)
            sample is rejected as implausible (45 deg per 20 ms = 2250 deg/s, far above a
            knee's few hundred deg/s); this is what catches misaligned binary frames.
    """

    port: str
    baudrate: int = 57600
    binary: bool = False
    axis: str = 'pitch'
    sign: int = 1
    offset_rad: float = 0.0
    nominal_rate_hz: float = 50.0
    rate_tolerance: float = 0.2
    rate_window: int = 25
    stale_after_s: float = 0.1
    gap_fill: str = 'hold'
    max_extrapolation_s: float = 0.04
    sync_timeout_s: float = 0.5
    max_line_bytes: int = 64
    resync_after_bad: int = 3
    max_jump_deg: float = 45.0

    def __post_init__(self) -> None:
        if not isinstance(self.port, str) or not self.port:
            raise ValueError(f'RazorConfig.port must be a device name, got {self.port!r}')
        if self.axis not in _AXES:
            raise ValueError(f'RazorConfig.axis must be one of {_AXES}, got {self.axis!r}')
        if self.sign not in (1, -1):
            raise ValueError(f'RazorConfig.sign must be +1 or -1, got {self.sign!r}')
        if self.gap_fill not in ('hold', 'extrapolate'):
            raise ValueError("RazorConfig.gap_fill must be 'hold' or 'extrapolate', "
                             f'got {self.gap_fill!r}')
        for name in ('nominal_rate_hz', 'rate_tolerance', 'stale_after_s',
                     'max_extrapolation_s', 'sync_timeout_s', 'max_jump_deg'):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
                raise ValueError(f'RazorConfig.{name} must be positive and finite, got {value!r}')
        if not isinstance(self.offset_rad, (int, float)) or not math.isfinite(self.offset_rad):
            raise ValueError(f'RazorConfig.offset_rad must be finite, got {self.offset_rad!r}')
        for name in ('baudrate', 'rate_window', 'max_line_bytes', 'resync_after_bad'):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 2:
                raise ValueError(f'RazorConfig.{name} must be an integer >= 2, got {value!r}')


@dataclass(frozen=True)
class ImuSample:
    """One accepted frame: Razor angles (deg) and the derived shank angle (rad)."""

    stamp_s: float
    seq: int
    yaw_deg: float
    pitch_deg: float
    roll_deg: float
    shank_angle_rad: float


@dataclass(frozen=True)
class ShankEstimate:
    """Shank angle for the control loop at time ``now``: value, age of the sample used, and
    whether it is usable (``stale`` False) under the configured gap-fill method."""

    angle_rad: float
    rate_rad_s: float
    age_s: float
    stale: bool
    method: str
    sample_seq: int


@dataclass
class ImuCounters:
    """What the parser saw; all rejections are counted, none raises."""

    frames_ok: int = 0
    garbage: int = 0
    partial: int = 0
    nan: int = 0
    out_of_range: int = 0
    jump: int = 0
    resyncs: int = 0
    serial_errors: int = 0
    unexpected_replies: list[bytes] = field(default_factory=list)


def _wrapped_deg(diff_deg: float) -> float:
    """Angle difference wrapped to [-180, 180) (yaw and roll wrap at +-180 deg)."""
    return (diff_deg + 180.0) % 360.0 - 180.0


class RazorImu:
    """Razor AHRS over a serial port.  Call :meth:`poll` from the loop (non-blocking) or
    :meth:`start_reader` for a background thread; read with :meth:`latest` / :meth:`estimate`.

    Args:
        config: see :class:`RazorConfig`.
        serial_factory: opens the port (default ``serial.Serial``), injectable for tests.
        clock: monotonic clock.
    """

    def __init__(self, config: RazorConfig,
                 serial_factory: Callable[..., serial.Serial] | None = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.config = config
        self._factory = serial_factory or serial.Serial
        self._clock = clock
        self._serial: serial.Serial | None = None
        self._buf = bytearray()
        self._lock = threading.Lock()
        self._samples: deque[ImuSample] = deque(maxlen=max(config.rate_window, 2))
        self._seq = 0
        self._bad_in_row = 0
        self._sync_counter = 0
        self._awaiting_sync: bytes | None = None
        self._reader: threading.Thread | None = None
        self._stop = threading.Event()
        self.counters = ImuCounters()
        self.connected = False
        self.last_error: str | None = None

    # ------------------------------------------------------------------ open / close
    def open(self) -> bool:
        """Open the port, select the format, start streaming and sync.

        Returns True when the sync answer arrived; False (and ``connected`` False, with
        ``last_error``) on any failure; never raises for device problems.
        """
        try:
            self._serial = self._factory(self.config.port, baudrate=self.config.baudrate,
                                         bytesize=8, parity='N', stopbits=1, timeout=0)
            self._write(b'#o0')
            time.sleep(0.03)  # let a frame in progress finish
            self._serial.reset_input_buffer()
            self._write(b'#ob' if self.config.binary else b'#ot')
            self._write(b'#o1')
            self.connected = True
            return self.sync()
        except (OSError, serial.SerialException) as exc:
            self._serial_failed(exc)
            return False

    def sync(self) -> bool:
        """Send ``#s<token>`` and discard input up to ``#SYNCH<token>\\r\\n``; True if seen."""
        if self._serial is None:
            return False
        self._sync_counter = (self._sync_counter + 1) % 100
        token = f'{self._sync_counter:02d}'.encode()
        reply = b'#SYNCH' + token + b'\r\n'
        try:
            self._write(b'#s' + token)
            deadline = self._clock() + self.config.sync_timeout_s
            data = bytearray()
            while self._clock() < deadline:
                chunk = self._serial.read(self._serial.in_waiting or 1)
                if chunk:
                    data += chunk
                    pos = data.find(reply)
                    if pos >= 0:
                        with self._lock:
                            self._buf = bytearray(data[pos + len(reply):])
                            self._bad_in_row = 0
                        self.counters.resyncs += 1
                        return True
                else:
                    time.sleep(0.001)
        except (OSError, serial.SerialException) as exc:
            self._serial_failed(exc)
            return False
        self.last_error = f'no #SYNCH{token.decode()} answer within {self.config.sync_timeout_s} s'
        return False

    def close(self) -> None:
        """Stop the reader, stop streaming (best effort) and close the port."""
        self.stop_reader()
        if self._serial is not None:
            try:
                self._write(b'#o0')
                self._serial.close()
            except (OSError, serial.SerialException):
                pass
        self._serial = None
        self.connected = False

    def __enter__(self) -> RazorImu:
        self.open()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def request_frame(self) -> None:
        """Ask for one frame (``#f``), e.g. with streaming off."""
        try:
            self._write(b'#f')
        except (OSError, serial.SerialException) as exc:
            self._serial_failed(exc)

    def set_streaming(self, on: bool) -> None:
        """``#o1`` / ``#o0``."""
        try:
            self._write(b'#o1' if on else b'#o0')
        except (OSError, serial.SerialException) as exc:
            self._serial_failed(exc)

    def _write(self, data: bytes) -> None:
        if self._serial is None:
            raise serial.SerialException('port not open')
        self._serial.write(data)
        self._serial.flush()

    def _serial_failed(self, exc: BaseException) -> None:
        self.counters.serial_errors += 1
        self.connected = False
        self.last_error = f'serial error: {exc}'

    # ------------------------------------------------------------------ reading
    def poll(self) -> list[ImuSample]:
        """Read what is available (non-blocking), parse it and return the accepted samples."""
        if self._serial is None or not self.connected:
            return []
        try:
            # read at least 1 byte: with timeout=0 this returns at once when idle, and raises on
            # a hung-up port (unplugged), which in_waiting alone would not reveal
            data = self._serial.read(self._serial.in_waiting or 1)
        except (OSError, serial.SerialException, TypeError) as exc:
            self._serial_failed(exc)
            return []
        if not data:
            return []
        return self.feed(data, self._clock())

    def feed(self, data: bytes, read_time_s: float) -> list[ImuSample]:
        """Parse raw bytes read at ``read_time_s`` (public so recorded streams can be replayed)."""
        with self._lock:
            self._buf += data
            frames = self._split_binary() if self.config.binary else self._split_text()
            accepted = []
            period = 1.0 / self.config.nominal_rate_hz
            for k, angles in enumerate(frames):
                if angles is None:
                    continue
                stamp = read_time_s - (len(frames) - 1 - k) * period
                sample = self._accept(angles, stamp)
                if sample is not None:
                    accepted.append(sample)
            need_resync = self.config.binary and self._bad_in_row >= self.config.resync_after_bad
        if need_resync:
            self._bad_in_row = 0
            self.sync()
        return accepted

    def _split_text(self) -> list[tuple[float, float, float] | None]:
        out: list[tuple[float, float, float] | None] = []
        while True:
            end = self._buf.find(b'\n')
            if end < 0:
                if len(self._buf) > self.config.max_line_bytes:
                    self.counters.partial += 1
                    start = self._buf.rfind(b'#')
                    self._buf = self._buf[start:] if start > 0 else bytearray()
                    if len(self._buf) > self.config.max_line_bytes:
                        self._buf = bytearray()
                return out
            line = bytes(self._buf[:end]).rstrip(b'\r')
            del self._buf[: end + 1]
            if not line:
                continue
            start = line.rfind(b'#YPR=')
            if start > 0:  # a frame began before the previous one ended
                self.counters.partial += 1
                line = line[start:]
            elif start < 0:
                if line.startswith(b'#SYNCH'):
                    self.counters.unexpected_replies.append(line)
                else:
                    self.counters.garbage += 1
                continue
            out.append(self._parse_text(line))

    def _parse_text(self, line: bytes) -> tuple[float, float, float] | None:
        match = _TEXT_RE.match(line)
        if match is None:
            self.counters.garbage += 1
            return None
        try:
            values = tuple(float(g) for g in match.groups())
        except ValueError:
            self.counters.garbage += 1
            return None
        return values  # type: ignore[return-value]

    def _split_binary(self) -> list[tuple[float, float, float] | None]:
        out: list[tuple[float, float, float] | None] = []
        while len(self._buf) >= _BINARY_FRAME.size:
            values = _BINARY_FRAME.unpack_from(self._buf)
            del self._buf[: _BINARY_FRAME.size]
            out.append(values)
        return out

    def _accept(self, angles: tuple[float, float, float], stamp_s: float) -> ImuSample | None:
        if not all(math.isfinite(a) for a in angles):
            self.counters.nan += 1
            self._bad_in_row += 1
            return None
        if any(abs(a) > lim for a, lim in zip(angles, _LIMITS_DEG, strict=True)):
            self.counters.out_of_range += 1
            self._bad_in_row += 1
            return None
        prev = self._samples[-1] if self._samples else None
        if prev is not None and stamp_s - prev.stamp_s <= self.config.stale_after_s:
            steps = (
                _wrapped_deg(angles[0] - prev.yaw_deg),
                angles[1] - prev.pitch_deg,
                _wrapped_deg(angles[2] - prev.roll_deg),
            )
            if any(abs(d) > self.config.max_jump_deg for d in steps):
                self.counters.jump += 1
                self._bad_in_row += 1
                return None
        self._bad_in_row = 0
        yaw, pitch, roll = angles
        raw = {'yaw': yaw, 'pitch': pitch, 'roll': roll}[self.config.axis]
        self._seq += 1
        sample = ImuSample(
            stamp_s=stamp_s,
            seq=self._seq,
            yaw_deg=yaw,
            pitch_deg=pitch,
            roll_deg=roll,
            shank_angle_rad=self.config.sign * math.radians(raw) + self.config.offset_rad,
        )
        self._samples.append(sample)
        self.counters.frames_ok += 1
        return sample

    # ------------------------------------------------------------------ background reader
    def start_reader(self, period_s: float = 0.002) -> None:
        """Poll in a daemon thread every ``period_s`` (use either this or :meth:`poll`)."""
        if self._reader is not None:
            return
        self._stop.clear()

        def run() -> None:
            while not self._stop.wait(period_s):
                self.poll()

        self._reader = threading.Thread(target=run, daemon=True, name='razor-imu-reader')
        self._reader.start()

    def stop_reader(self) -> None:
        if self._reader is not None:
            self._stop.set()
            self._reader.join(timeout=1.0)
            self._reader = None

    # ------------------------------------------------------------------ results
    def latest(self) -> ImuSample | None:
        """Last accepted sample (None before the first)."""
        with self._lock:
            return self._samples[-1] if self._samples else None

    def age_s(self, now_s: float | None = None) -> float:
        """Age of the last accepted sample (inf before the first)."""
        last = self.latest()
        if last is None:
            return math.inf
        return (self._clock() if now_s is None else now_s) - last.stamp_s

    def is_stale(self, now_s: float | None = None) -> bool:
        """No sample within ``stale_after_s`` or disconnected."""
        return not self.connected or self.age_s(now_s) > self.config.stale_after_s

    def measured_rate_hz(self) -> float | None:
        """Mean frame rate over the recent samples (None with fewer than two)."""
        with self._lock:
            if len(self._samples) < 2:
                return None
            span = self._samples[-1].stamp_s - self._samples[0].stamp_s
            n = len(self._samples) - 1
        return n / span if span > 0 else None

    def rate_ok(self, now_s: float | None = None) -> bool:
        """Measured rate within ``rate_tolerance`` of the nominal rate and data not stale."""
        rate = self.measured_rate_hz()
        if rate is None or self.is_stale(now_s):
            return False
        nominal = self.config.nominal_rate_hz
        return abs(rate - nominal) <= self.config.rate_tolerance * nominal

    def estimate(self, now_s: float | None = None) -> ShankEstimate | None:
        """Shank angle for a control step at ``now_s`` (see 'Using 50 Hz samples ...')."""
        now = self._clock() if now_s is None else now_s
        with self._lock:
            if not self._samples:
                return None
            last = self._samples[-1]
            prev = self._samples[-2] if len(self._samples) > 1 else None
        dt = last.stamp_s - prev.stamp_s if prev is not None else 0.0
        rate = (last.shank_angle_rad - prev.shank_angle_rad) / dt if prev and dt > 0 else 0.0
        age = now - last.stamp_s
        angle = last.shank_angle_rad
        method = self.config.gap_fill
        if method == 'extrapolate':
            angle += rate * min(max(age, 0.0), self.config.max_extrapolation_s)
        return ShankEstimate(angle_rad=angle, rate_rad_s=rate, age_s=age,
                             stale=self.is_stale(now), method=method, sample_seq=last.seq)
