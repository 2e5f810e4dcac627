"""A CAN bus between processes of one machine: each frame one UDP datagram to an IPv4
multicast group, confined to the loopback interface (python-can interface ``csea_udp``).

Why not one of python-can's own transports: the kernel here has no ``vcan`` (no ``AF_CAN``
sockets: ``socketcan`` cannot open), python-can's ``virtual`` bus links buses of one process
only, and its ``udp_multicast`` joins the group on every interface and sends through the
default route's interface (eth0, hop limit 1: frames would leave the machine), needs msgpack
and hands each bus its own frames back.  This bus is the same idea restricted to loopback:

* the group is joined on 127.0.0.1 and sent through 127.0.0.1 (``IP_MULTICAST_IF``) with
  TTL 0, which the kernel delivers to the sockets of this host and never puts on a wire;
* every bus (process or thread) bound to the group's port gets every frame, as on a CAN
  bus; a bus does not receive its own frames (each sends from a socket of its own, and frames
  from that socket's port are dropped), as python-can's ``receive_own_messages=False``;
* a frame is 16 bytes (big endian): arbitration id (32 bit), flags (extended, remote, error
  frame), DLC, 8 data bytes, 2 reserved; classic CAN only (no FD).

The channel is ``GROUP:PORT`` or ``PORT`` (default group 239.255.67.83; write the group in a
params file or a ``-p``, where a bare port would be read as an integer).  Two graphs on one
machine need different ports: ``csea-run`` takes a free one per run.  Delivery is what UDP on
loopback gives: in order and lossless in practice unless a receiver's socket buffer overflows
(a stalled process), which a real CAN controller's receive FIFO would do too.
"""
from __future__ import annotations

import errno
import select
import socket
import struct
import time
from typing import Any

import can

INTERFACE = 'csea_udp'
DEFAULT_GROUP = '239.255.67.83'  # IPv4 organisation-local scope (RFC 2365)
_FRAME = struct.Struct('!IBB8sxx')
_EXTENDED, _REMOTE, _ERROR = 1, 2, 4
_LOOPBACK = '127.0.0.1'


def parse_channel(channel: Any) -> tuple[str, int]:
    """``PORT`` or ``GROUP:PORT`` -> (group, port); ValueError naming what is wrong."""
    text = str(channel).strip()
    group, _, port_text = text.rpartition(':')
    group = group or DEFAULT_GROUP
    try:
        port = int(port_text)
    except ValueError:
        raise ValueError(f'{INTERFACE} channel {channel!r}: expected PORT or GROUP:PORT') \
            from None
    if not 1 <= port <= 65535:
        raise ValueError(f'{INTERFACE} channel {channel!r}: port must be 1..65535')
    try:
        first = socket.inet_aton(group)[0]
    except OSError:
        raise ValueError(f'{INTERFACE} channel {channel!r}: {group!r} is not an IPv4 '
                         'address') from None
    if not 224 <= first <= 239:
        raise ValueError(f'{INTERFACE} channel {channel!r}: {group} is not a multicast group '
                         '(224.0.0.0/4)')
    return group, port


def free_port() -> int:
    """A UDP port no socket of this machine is bound to now (for a run's own bus)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind((_LOOPBACK, 0))
        return int(s.getsockname()[1])


def encode(msg: can.Message) -> bytes:
    if msg.is_fd:
        raise can.CanOperationError(f'{INTERFACE}: CAN FD frames are not supported')
    flags = ((_EXTENDED if msg.is_extended_id else 0) | (_REMOTE if msg.is_remote_frame else 0)
             | (_ERROR if msg.is_error_frame else 0))
    data = bytes(msg.data)
    if len(data) > 8:
        raise can.CanOperationError(f'{INTERFACE}: more than 8 data bytes')
    return _FRAME.pack(int(msg.arbitration_id), flags, int(msg.dlc), data.ljust(8, b'\0'))


def decode(datagram: bytes, channel: str) -> can.Message | None:
    """The frame of a datagram, or None for one that is not a frame (wrong size, DLC > 8)."""
    if len(datagram) != _FRAME.size:
        return None
    can_id, flags, dlc, data = _FRAME.unpack(datagram)
    if dlc > 8:
        return None
    return can.Message(timestamp=time.time(), arbitration_id=can_id,
                       is_extended_id=bool(flags & _EXTENDED),
                       is_remote_frame=bool(flags & _REMOTE),
                       is_error_frame=bool(flags & _ERROR), dlc=dlc,
                       data=data[:dlc] if not flags & _REMOTE else None, channel=channel)


class UdpCanBus(can.BusABC):
    """python-can bus ``csea_udp`` (see the module docstring).  ``bitrate`` and other keyword
    arguments of a real interface are accepted and ignored (the transport has no bit time)."""

    def __init__(self, channel: Any = None, can_filters: Any = None, **kwargs: Any) -> None:
        if channel is None:
            raise can.CanInitializationError(f'{INTERFACE}: a channel (PORT or GROUP:PORT) is '
                                             'needed')
        try:
            self.group, self.port = parse_channel(channel)
        except ValueError as exc:
            raise can.CanInitializationError(str(exc)) from None
        self.channel_info = f'{INTERFACE} {self.group}:{self.port} on loopback'
        self._rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            rx = self._rx
            rx.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            rx.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEPORT, 1)
            rx.bind((self.group, self.port))  # only datagrams to the group, not to the port
            rx.setsockopt(socket.IPPROTO_IP, socket.IP_ADD_MEMBERSHIP,
                          socket.inet_aton(self.group) + socket.inet_aton(_LOOPBACK))
            rx.setblocking(False)
            tx = self._tx
            tx.bind((_LOOPBACK, 0))
            tx.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_IF, socket.inet_aton(_LOOPBACK))
            tx.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL, 0)
            tx.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_LOOP, 1)
            self._own = tx.getsockname()
        except OSError as exc:
            self._rx.close()
            self._tx.close()
            raise can.CanInitializationError(f'{INTERFACE} {channel!r}: {exc}') from exc
        super().__init__(channel=channel, can_filters=can_filters, **kwargs)

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        end = None if timeout is None else time.monotonic() + timeout
        while True:
            try:
                datagram, sender = self._rx.recvfrom(64)
            except BlockingIOError:
                left = None if end is None else end - time.monotonic()
                if left is not None and left <= 0:
                    return None, False
                try:
                    ready, _, _ = select.select([self._rx], [], [], left)
                except (OSError, ValueError) as exc:  # closed by shutdown()
                    raise can.CanOperationError(f'{INTERFACE}: {exc}') from None
                if not ready:
                    return None, False
                continue
            except OSError as exc:
                raise can.CanOperationError(f'{INTERFACE}: receive failed: {exc}') from None
            if sender == self._own:
                continue  # our own frame (a CAN controller does not receive its own)
            msg = decode(datagram, str(self.channel_info))
            if msg is not None:
                return msg, False

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        data = encode(msg)
        try:
            self._tx.sendto(data, (self.group, self.port))
        except OSError as exc:
            if exc.errno in (errno.ENOBUFS, errno.EAGAIN):
                raise can.CanOperationError(f'{INTERFACE}: transmit buffer full') from None
            raise can.CanOperationError(f'{INTERFACE}: send failed: {exc}') from None

    def fileno(self) -> int:
        return self._rx.fileno()

    def shutdown(self) -> None:
        super().shutdown()
        for s in (self._rx, self._tx):
            try:
                s.close()
            except OSError:
                pass
