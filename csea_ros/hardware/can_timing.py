"""Timing budget of one SYNC round trip (RPDO + SYNC out, TPDO1 + TPDO2 back) on the CAN bus.

The feedback timeout of :class:`~.epos.EposDriver` follows from this budget instead of being
picked to fit the control period.  Frame times are the CAN 2.0A worst case (11-bit identifier,
maximum bit stuffing, 3 bit interframe space): ``8 n + 47 + floor((34 + 8 n - 1) / 4)`` bits for
``n`` data bytes (the well-known bound of Tindell / Davis et al. for standard frames).  The drive,
adapter and host terms are NOT in maxon's public documents: they are parameters with defaults
that say what they assume, to be replaced by what ``csea-bridge check`` measures on the rig.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


def frame_bits_worst_case(data_bytes: int) -> int:
    """Bits on the wire of a standard-identifier data frame, worst-case stuffing, with IFS."""
    if not 0 <= data_bytes <= 8:
        raise ValueError(f'a CAN frame carries 0..8 data bytes, got {data_bytes!r}')
    return 8 * data_bytes + 47 + (34 + 8 * data_bytes - 1) // 4


@dataclass(frozen=True)
class FeedbackBudget:
    """What has to happen between ``cycle()`` sending the RPDO and both TPDOs being in Python.

    Attributes:
        bitrate: CAN bitrate (bit/s).
        rpdo_bytes: RPDO1 length (0x2030 + 0x6040 + 0x2078:01 = 6 bytes).
        tpdo_bytes: data lengths of the TPDOs answering one SYNC (TPDO1 6, TPDO2 6 or 8).
        other_frames: frames of other senders that may win arbitration in the window
            (the master heartbeat, the drive heartbeat; 1 byte each).
        drive_response_s: SYNC received -> first TPDO queued on the EPOS.  Not published by
            maxon; 0.5 ms assumed until measured.
        adapter_latency_s: CAN adapter receive -> kernel/driver (USB adapters batch frames per
            USB frame: 1 ms at full speed, 125 us at high speed); 0.5 ms assumed.
        host_wakeup_s: python-can notifier thread and the waiting loop thread to run (CPython,
            no real-time kernel); 0.3 ms assumed.
        margin: factor on the sum, for what the terms do not cover.
    """

    bitrate: int = 1_000_000
    rpdo_bytes: int = 6
    tpdo_bytes: tuple[int, ...] = (6, 8)
    other_frames: int = 2
    drive_response_s: float = 0.0005
    adapter_latency_s: float = 0.0005
    host_wakeup_s: float = 0.0003
    margin: float = 1.5

    def __post_init__(self) -> None:
        if not isinstance(self.bitrate, int) or self.bitrate <= 0:
            raise ValueError(f'FeedbackBudget.bitrate must be a positive integer, '
                             f'got {self.bitrate!r}')
        for name in ('drive_response_s', 'adapter_latency_s', 'host_wakeup_s'):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
                raise ValueError(f'FeedbackBudget.{name} must be >= 0 and finite, '
                                 f'got {value!r}')
        if not self.margin >= 1.0:
            raise ValueError(f'FeedbackBudget.margin must be >= 1, got {self.margin!r}')

    def _frame_s(self, data_bytes: int) -> float:
        return frame_bits_worst_case(data_bytes) / self.bitrate

    @property
    def wire_s(self) -> float:
        """Bus time of the frames of one round trip: the hard lower bound of any timeout."""
        frames = [self.rpdo_bytes, 0, *self.tpdo_bytes] + [1] * self.other_frames
        return sum(self._frame_s(n) for n in frames)

    @property
    def total_s(self) -> float:
        """Feedback timeout that follows from the budget."""
        return self.margin * (self.wire_s + self.drive_response_s + self.adapter_latency_s
                              + self.host_wakeup_s)

    def describe(self) -> list[str]:
        """The budget, one term a line (for logs and the commissioning check)."""
        us = 1e6
        lines = [f'RPDO1 ({self.rpdo_bytes} B) + SYNC (0 B)'
                 f': {(self._frame_s(self.rpdo_bytes) + self._frame_s(0)) * us:.0f} us']
        lines += [f'TPDO ({n} B): {self._frame_s(n) * us:.0f} us' for n in self.tpdo_bytes]
        lines += [f'{self.other_frames} other 1-byte frame(s): '
                  f'{self.other_frames * self._frame_s(1) * us:.0f} us',
                  f'drive SYNC response (assumed): {self.drive_response_s * us:.0f} us',
                  f'CAN adapter latency (assumed): {self.adapter_latency_s * us:.0f} us',
                  f'host wake-up (assumed): {self.host_wakeup_s * us:.0f} us',
                  f'x margin {self.margin:g} = {self.total_s * us:.0f} us']
        return lines
