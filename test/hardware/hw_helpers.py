"""Test-only helpers of the hardware tests (unique module name: importable from the tests
without colliding with other folders' conftest modules)."""

from __future__ import annotations

import time

import can


class RigidShaft:
    """TEST-ONLY shaft: a rigid inertia at the gear output; a locked brake holds it still.

    Explicit Euler with the velocity updated first (semi-implicit), so after n steps of constant
    torque tau from rest: omega = n tau dt / J and theta = sum_k k tau dt^2 / J.
    """

    def __init__(self, inertia_kg_m2: float = 0.7475) -> None:
        self.inertia_kg_m2 = inertia_kg_m2
        self._angle_rad = 0.0
        self._velocity_rad_s = 0.0
        self.torques_nm: list[float] = []
        self.brake_log: list[bool] = []

    def advance(self, output_torque_nm: float, brake_engaged: bool, dt_s: float) -> None:
        self.torques_nm.append(output_torque_nm)
        self.brake_log.append(brake_engaged)
        if brake_engaged:
            self._velocity_rad_s = 0.0
            return
        self._velocity_rad_s += output_torque_nm / self.inertia_kg_m2 * dt_s
        self._angle_rad += self._velocity_rad_s * dt_s

    def set_state(self, angle_rad: float, velocity_rad_s: float) -> None:
        self._angle_rad = angle_rad
        self._velocity_rad_s = velocity_rad_s

    @property
    def actuator_angle_rad(self) -> float:
        return self._angle_rad

    @property
    def actuator_velocity_rad_s(self) -> float:
        return self._velocity_rad_s

    @property
    def knee_angle_rad(self) -> float:
        return self._angle_rad


class Sniffer:
    """Raw frame reader on the virtual channel (a third bus): sees every frame both ends send."""

    def __init__(self, channel: str) -> None:
        self.bus = can.Bus(interface='virtual', channel=channel)
        self.frames: list[can.Message] = []

    def drain(self, timeout_s: float = 0.02) -> list[can.Message]:
        """Collect the frames sent up to now (stops at the first newer frame or a quiet bus)."""
        start = time.time()
        deadline = time.monotonic() + 0.5
        while time.monotonic() < deadline:
            msg = self.bus.recv(timeout=timeout_s)
            if msg is None:
                break
            self.frames.append(msg)
            if msg.timestamp > start:
                break
        return self.frames

    def ids(self) -> list[int]:
        return [m.arbitration_id for m in self.drain()]

    def with_id(self, cob_id: int) -> list[bytes]:
        return [bytes(m.data) for m in self.drain() if m.arbitration_id == cob_id]

    def clear(self) -> None:
        self.drain(0.01)
        self.frames.clear()


def wait_for(cond, timeout_s: float = 1.0) -> bool:
    """Poll ``cond`` every 2 ms until it holds or ``timeout_s`` passes; its last value."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if cond():
            return True
        time.sleep(0.002)
    return cond()
