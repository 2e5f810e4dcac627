"""A simulated Razor AHRS on a pseudo-terminal, for tests and the in-process simulation.

``os.openpty()`` gives a master/slave pair; the slave is put into raw mode (``tty.setraw``: no
echo, no CR/LF translation) and its name (:attr:`SimRazor.port`) is what
:class:`~.razor_imu.RazorImu` opens with pyserial (``docs/hardware.md``:
a pty works for text and binary round trips; ``loop://`` only echoes).  The simulator keeps its
own handle on the slave so the master side does not see EIO while no client is attached.

Behaviour of the firmware it imitates (protocol only): starts in text mode with streaming on,
one frame per ``1 / rate_hz`` (50 Hz), commands ``#o0`` ``#o1`` ``#ot`` ``#ob`` ``#f`` ``#sXY``
(answer ``#SYNCHXY\\r\\n``); text ``#YPR=%.2f,%.2f,%.2f\\r\\n``, binary 3 x float32 LE.

Angles come from ``angle_source(t_s) -> (yaw_deg, pitch_deg, roll_deg)`` with ``t_s`` seconds
since start (wall clock); optional Gaussian noise ``noise_deg`` from a seeded
``numpy.random.Generator``.

Fault hooks: :meth:`SimRazor.inject_garbage`, :meth:`SimRazor.send_partial_line`,
:attr:`SimRazor.hang` (stop streaming, ignore commands), :attr:`SimRazor.wrong_baud` (random bytes
at the frame rate instead of frames: what a baud-rate mismatch looks like),
:meth:`SimRazor.unplug` (close the pty: the client sees a hang-up).
"""

from __future__ import annotations

import os
import select
import struct
import threading
import time
import tty
from collections.abc import Callable

import numpy as np

AngleSource = Callable[[float], tuple[float, float, float]]


class SimRazor:
    """Pseudo-terminal Razor AHRS.

    Args:
        angle_source: yaw, pitch, roll in degrees as a function of time since start (s).
        rate_hz: frame rate (50 Hz like the firmware).
        noise_deg: standard deviation of Gaussian noise added to each angle.
        seed: seed of the noise generator.
        binary: start in binary mode (the firmware starts in text mode).
    """

    def __init__(self, angle_source: AngleSource, rate_hz: float = 50.0, noise_deg: float = 0.0,
                 seed: int = 0, binary: bool = False) -> None:
        if not rate_hz > 0:
            raise ValueError(f'rate_hz must be > 0, got {rate_hz!r}')
        if not noise_deg >= 0:
            raise ValueError(f'noise_deg must be >= 0, got {noise_deg!r}')
        self.angle_source = angle_source
        self.rate_hz = float(rate_hz)
        self.noise_deg = float(noise_deg)
        self._rng = np.random.default_rng(seed)
        self.binary = binary
        self.streaming = True
        #: When True: no frames and no answers (firmware hung).
        self.hang = False
        #: When True: random bytes at the frame rate instead of frames (baud mismatch).
        self.wrong_baud = False
        self.frames_sent = 0
        self.commands: list[bytes] = []
        self._master_fd: int | None = None
        self._slave_fd: int | None = None
        self.port = ''
        self._cmd = bytearray()
        self._write_lock = threading.Lock()
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._t0 = 0.0

    # ------------------------------------------------------------------ lifecycle
    def start(self) -> SimRazor:
        master, slave = os.openpty()
        tty.setraw(slave)
        tty.setraw(master)
        self._master_fd, self._slave_fd = master, slave
        self.port = os.ttyname(slave)
        self._t0 = time.monotonic()
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, daemon=True, name='sim-razor')
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=1.0)
            self._thread = None
        self._close_fds()

    def unplug(self) -> None:
        """Close both ends of the pty, as if the USB adapter were pulled."""
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=1.0)
        self._thread = None
        self._close_fds()

    def __enter__(self) -> SimRazor:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def _close_fds(self) -> None:
        for fd in (self._master_fd, self._slave_fd):
            if fd is not None:
                try:
                    os.close(fd)
                except OSError:
                    pass
        self._master_fd = self._slave_fd = None

    # ------------------------------------------------------------------ fault hooks
    def inject_garbage(self, data: bytes | None = None, n: int = 16) -> None:
        """Write ``data`` (or ``n`` random bytes) into the stream now."""
        self._send(data if data is not None else self._rng.integers(0, 256, n, dtype=np.uint8)
                   .tobytes())

    def send_partial_line(self) -> None:
        """Write the first half of a text frame without its terminator."""
        line = self._text_frame(self._angles())
        self._send(line[: len(line) // 2])

    # ------------------------------------------------------------------ internals
    def _send(self, data: bytes) -> None:
        fd = self._master_fd
        if fd is None:
            return
        with self._write_lock:
            try:
                os.write(fd, data)
            except OSError:
                pass

    def _angles(self) -> tuple[float, float, float]:
        yaw, pitch, roll = self.angle_source(time.monotonic() - self._t0)
        if self.noise_deg > 0:
            n = self._rng.normal(0.0, self.noise_deg, 3)
            yaw, pitch, roll = yaw + n[0], pitch + n[1], roll + n[2]
        return float(yaw), float(pitch), float(roll)

    @staticmethod
    def _text_frame(angles: tuple[float, float, float]) -> bytes:
        yaw, pitch, roll = angles
        return f'#YPR={yaw:.2f},{pitch:.2f},{roll:.2f}\r\n'.encode()

    def _frame(self) -> bytes:
        angles = self._angles()
        if self.binary:
            return struct.pack('<3f', *angles)
        return self._text_frame(angles)

    def _handle_commands(self, data: bytes) -> None:
        self._cmd += data
        while True:
            start = self._cmd.find(b'#')
            if start < 0:
                self._cmd.clear()
                return
            del self._cmd[:start]
            if len(self._cmd) < 2:
                return
            letter = self._cmd[1:2]
            if letter == b'o':
                if len(self._cmd) < 3:
                    return
                arg = self._cmd[2:3]
                del self._cmd[:3]
                self.commands.append(b'#o' + arg)
                if arg == b'0':
                    self.streaming = False
                elif arg == b'1':
                    self.streaming = True
                elif arg == b't':
                    self.binary = False
                elif arg == b'b':
                    self.binary = True
            elif letter == b'f':
                del self._cmd[:2]
                self.commands.append(b'#f')
                self._send(self._frame())
                self.frames_sent += 1
            elif letter == b's':
                if len(self._cmd) < 4:
                    return
                token = bytes(self._cmd[2:4])
                del self._cmd[:4]
                self.commands.append(b'#s' + token)
                self._send(b'#SYNCH' + token + b'\r\n')
            else:
                del self._cmd[:1]  # unknown: skip the '#'

    def _run(self) -> None:
        period = 1.0 / self.rate_hz
        next_frame = time.monotonic() + period
        while not self._stop.is_set():
            fd = self._master_fd
            if fd is None:
                return
            timeout = max(0.0, min(next_frame - time.monotonic(), 0.005))
            try:
                readable, _, _ = select.select([fd], [], [], timeout)
                if readable:
                    data = os.read(fd, 256)
                    if data and not self.hang:
                        self._handle_commands(data)
            except OSError:
                return
            now = time.monotonic()
            if now >= next_frame:
                next_frame += period
                if next_frame < now:  # fell behind (loaded machine): skip, do not burst
                    next_frame = now + period
                if self.hang:
                    continue
                if self.wrong_baud:
                    self._send(self._rng.integers(0, 256, 24, dtype=np.uint8).tobytes())
                elif self.streaming:
                    self._send(self._frame())
                    self.frames_sent += 1
