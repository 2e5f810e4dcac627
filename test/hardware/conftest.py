"""Fixtures for the hardware-layer tests: real canopen stacks on a python-can virtual bus, a raw
frame sniffer on the same channel, and a TEST-ONLY rigid shaft standing in for the plant model."""

from __future__ import annotations

import uuid
from collections.abc import Iterator

import pytest
from hw_helpers import RigidShaft, Sniffer

from csea_ros.hardware.epos import EposConfig, EposDriver
from csea_ros.hardware.sim_epos import SimEpos
from csea_ros.hardware.units import DriveScaling


@pytest.fixture
def channel() -> str:
    return f'csea-test-{uuid.uuid4().hex[:12]}'


@pytest.fixture
def sniffer(channel: str) -> Iterator[Sniffer]:
    s = Sniffer(channel)
    yield s
    s.bus.shutdown()


@pytest.fixture
def shaft() -> RigidShaft:
    return RigidShaft()


@pytest.fixture
def scaling() -> DriveScaling:
    return DriveScaling()


@pytest.fixture
def sim(channel: str, shaft: RigidShaft, scaling: DriveScaling, sniffer: Sniffer
        ) -> Iterator[SimEpos]:
    drive = SimEpos(channel, shaft, node_id=1, scaling=scaling, cycle_period_s=0.001)
    drive.start()
    yield drive
    drive.stop()


@pytest.fixture
def config(channel: str, scaling: DriveScaling) -> EposConfig:
    # Generous times: the test machine is shared and shows scheduling stalls of ~80 ms even for
    # a bare time.sleep(); the real-bus defaults of EposConfig are tighter.
    return EposConfig(channel=channel, node_id=1, scaling=scaling,
                      heartbeat_period_s=0.02, heartbeat_consumer_time_s=0.4,
                      sdo_timeout_s=0.3, state_timeout_s=0.3, feedback_timeout_s=0.25)


@pytest.fixture
def driver(config: EposConfig, sim: SimEpos) -> Iterator[EposDriver]:
    d = EposDriver(config)
    yield d
    d.close()
