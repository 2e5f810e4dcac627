"""``csea-bridge check`` against the simulated drive: it reports and never writes."""

from __future__ import annotations

from pathlib import Path

from hw_helpers import RigidShaft, Sniffer

from csea_ros.cli.bridge import main
from csea_ros.hardware.epos_od import DriveState
from csea_ros.hardware.sim_epos import SimEpos

PARAMS = str(Path(__file__).resolve().parents[2] / 'config' / 'nodes' / 'hardware_bridge.yaml')


def run(channel: str, *extra: str) -> list[str]:
    return ['check', '--params-file', PARAMS, '--interface', 'virtual', '--channel', channel,
            *extra]


def assert_no_writes(sniffer: Sniffer, sim: SimEpos | None) -> None:
    frames = sniffer.drain()
    downloads = [m for m in frames if m.arbitration_id == 0x601 and m.data[0] & 0xE0 == 0x20]
    assert downloads == []  # no SDO download at all
    assert [m for m in frames if m.arbitration_id in (0x000, 0x080, 0x201, 0x77F)] == []
    if sim is not None:
        assert sim.sdo_writes == [] and sim.state is DriveState.SWITCH_ON_DISABLED
        assert sim.nmt_state == 'PRE-OPERATIONAL'


def test_check_factory_fresh_drive(channel: str, sniffer: Sniffer, capsys) -> None:
    sim = SimEpos(channel, RigidShaft()).start()
    try:
        rc = main(run(channel))
    finally:
        sim.stop()
    out = capsys.readouterr().out
    assert rc == 0, out
    assert 'EPOS 24/5 (hardware 0x6211), firmware 2033h' in out
    assert 'pole pairs' in out and 'drive 1  expected 8  WOULD WRITE 8' in out
    assert 'drive 500  expected 1000  WOULD WRITE 1000' in out
    assert 'digital output 1 function' in out and 'drive 15  expected 15  ok' in out
    assert 'velocity 0x606C resolution: 15 rpm' in out
    assert 'TPDO2 COB-ID' in out and 'remapped at bring-up' in out
    assert 'verdict: the bridge can drive this drive' in out
    assert 'bring-up would change: pole pairs 1 -> 8' in out
    assert 'SDO round trip (10 reads of 0x6041)' in out
    assert_no_writes(sniffer, sim)


def test_check_says_what_it_would_refuse(channel: str, sniffer: Sniffer, capsys) -> None:
    sim = SimEpos(channel, RigidShaft(), firmware='2024h').start()
    sim.preset(0x2078, 3, 0x8000)
    try:
        rc = main(run(channel))
    finally:
        sim.stop()
    out = capsys.readouterr().out
    assert rc == 1
    assert 'would REFUSE' in out
    assert 'refused: firmware 2024h has no heartbeat consumer 0x1016' in out
    assert 'refused: output polarity (within mask): drive 32768, expected 0' in out
    assert_no_writes(sniffer, sim)


def test_check_without_drive(channel: str, sniffer: Sniffer, capsys) -> None:
    assert main(run(channel)) == 1
    assert 'drive did not answer the check' in capsys.readouterr().out
    assert_no_writes(sniffer, None)


def test_check_bad_input(capsys) -> None:
    assert main(['check', '--interface', 'virtual', '--channel', 'x', '--pole-pairs', '0']) == 2
    assert 'motor_pole_pairs' in capsys.readouterr().err
