"""RazorImu against the pseudo-terminal Razor (a real pty opened by pyserial)."""

from __future__ import annotations

import math
import time
from collections.abc import Iterator

import pytest

from csea_ros.hardware.razor_imu import RazorConfig, RazorImu
from csea_ros.hardware.sim_imu import SimRazor


def const_angles(t_s: float) -> tuple[float, float, float]:
    return (-142.28, -5.38, 33.52)


def ramp_angles(t_s: float) -> tuple[float, float, float]:
    return (10.0, 20.0 * t_s, -3.0)  # pitch ramps at 20 deg/s


def collect(imu: RazorImu, duration_s: float) -> list:
    samples = []
    deadline = time.monotonic() + duration_s
    while time.monotonic() < deadline:
        samples += imu.poll()
        time.sleep(0.002)
    return samples


def wait_samples(imu: RazorImu, n: int, timeout_s: float = 1.5) -> list:
    samples: list = []
    deadline = time.monotonic() + timeout_s
    while len(samples) < n and time.monotonic() < deadline:
        samples += imu.poll()
        time.sleep(0.002)
    return samples


@pytest.fixture
def sim() -> Iterator[SimRazor]:
    s = SimRazor(const_angles).start()
    yield s
    s.stop()


def open_imu(sim: SimRazor, **kwargs: object) -> RazorImu:
    imu = RazorImu(RazorConfig(port=sim.port, **kwargs))  # type: ignore[arg-type]
    assert imu.open(), imu.last_error
    return imu


def test_text_round_trip(sim: SimRazor) -> None:
    imu = open_imu(sim)
    try:
        samples = wait_samples(imu, 5)
        assert len(samples) >= 5
        s = samples[-1]
        assert (s.yaw_deg, s.pitch_deg, s.roll_deg) == (-142.28, -5.38, 33.52)
        assert s.shank_angle_rad == pytest.approx(math.radians(-5.38))
        first = samples[0].seq
        assert [x.seq for x in samples] == list(range(first, first + len(samples)))
        assert all(b.stamp_s > a.stamp_s for a, b in zip(samples, samples[1:], strict=False))
        assert sim.commands[:4] == [b'#o0', b'#ot', b'#o1', b'#s01']
        assert imu.counters.garbage == 0 and imu.counters.nan == 0
    finally:
        imu.close()
    deadline = time.monotonic() + 1.0
    while sim.commands[-1] != b'#o0' and time.monotonic() < deadline:
        time.sleep(0.005)
    assert sim.commands[-1] == b'#o0'  # streaming stopped on close


def test_binary_round_trip_and_calibration(sim: SimRazor) -> None:
    imu = open_imu(sim, binary=True, axis='roll', sign=-1, offset_rad=0.1)
    try:
        assert sim.binary
        samples = wait_samples(imu, 5)
        assert len(samples) >= 5
        s = samples[-1]
        # float32 round trip of the firmware's values
        assert s.yaw_deg == pytest.approx(-142.28, abs=1e-4)
        assert s.roll_deg == pytest.approx(33.52, abs=1e-5)
        assert s.shank_angle_rad == pytest.approx(-math.radians(33.52) + 0.1, abs=1e-6)
    finally:
        imu.close()


def test_rate_check_and_staleness(sim: SimRazor) -> None:
    imu = open_imu(sim, rate_window=10, rate_tolerance=0.3)
    try:
        collect(imu, 0.5)
        rate = imu.measured_rate_hz()
        assert rate is not None and 35.0 < rate < 65.0  # shared machine: scheduling jitter
        assert imu.rate_ok() and not imu.is_stale()
        sim.hang = True  # firmware stops streaming
        collect(imu, 0.03)  # read what was in flight (stamps are taken at read time)
        time.sleep(0.15)
        imu.poll()
        assert imu.is_stale() and not imu.rate_ok()
        est = imu.estimate()
        assert est is not None and est.stale and est.age_s > 0.1
    finally:
        imu.close()


def test_slow_stream_fails_rate_check() -> None:
    slow = SimRazor(const_angles, rate_hz=20.0).start()
    try:
        imu = open_imu(slow, rate_window=5, stale_after_s=0.2)
        collect(imu, 0.45)
        rate = imu.measured_rate_hz()
        assert rate is not None and rate < 30.0
        assert not imu.rate_ok()
        imu.close()
    finally:
        slow.stop()


def test_garbage_partial_nan_out_of_range_rejected(sim: SimRazor) -> None:
    imu = open_imu(sim)
    try:
        wait_samples(imu, 2)
        ok_before = imu.counters.frames_ok
        sim.inject_garbage(b'\x00\xff zz not a frame\r\n')
        sim.send_partial_line()  # the next frame begins before this one ended
        sim.inject_garbage(b'#YPR=-140.00,-6.00,30.00\r\n')
        sim.inject_garbage(b'#YPR=nan,1.0,2.0\r\n#YPR=0.0,95.0,0.0\r\n#YPR=1,2\r\n')
        sim.inject_garbage(b'#YPR=1.0,abc,2.0\r\n' + b'x' * 100)
        samples = wait_samples(imu, 4)
        c = imu.counters
        assert c.garbage >= 3
        assert c.partial >= 2  # the cut line and the 100-byte run without terminator
        assert c.nan == 1
        assert c.out_of_range == 1
        assert c.frames_ok >= ok_before + 4
        pitches = {s.pitch_deg for s in samples}
        assert pitches <= {-5.38, -6.0}  # only good frames got through
    finally:
        imu.close()


def test_binary_garbage_triggers_resync(sim: SimRazor) -> None:
    imu = open_imu(sim, binary=True)
    try:
        wait_samples(imu, 2)
        resyncs = imu.counters.resyncs
        sim.inject_garbage(b'\xff\xff\xff\x7f' * 3 + b'\x01')  # NaN frame, then misaligned
        wait_samples(imu, 6, timeout_s=2.0)
        assert imu.counters.nan + imu.counters.out_of_range >= 1
        assert imu.counters.resyncs > resyncs
        good = wait_samples(imu, 3)
        assert good and good[-1].pitch_deg == pytest.approx(-5.38, abs=1e-5)
    finally:
        imu.close()


def test_wrong_baud_emulated_never_yields_samples(sim: SimRazor) -> None:
    """A pty ignores the baud rate; a mismatch is emulated as the byte soup it produces."""
    imu = open_imu(sim)
    try:
        sim.wrong_baud = True
        time.sleep(0.05)
        imu.poll()
        ok = imu.counters.frames_ok
        collect(imu, 0.3)
        assert imu.counters.frames_ok == ok
        assert imu.counters.garbage + imu.counters.partial > 0
        assert imu.is_stale() and not imu.rate_ok()
    finally:
        imu.close()


def test_unplugged_reports_disconnected_never_raises(sim: SimRazor) -> None:
    imu = open_imu(sim)
    wait_samples(imu, 2)
    sim.unplug()
    for _ in range(20):
        assert imu.poll() == []
        time.sleep(0.005)
    assert not imu.connected
    assert imu.counters.serial_errors >= 1
    assert imu.is_stale()
    est = imu.estimate()
    assert est is not None and est.stale
    imu.close()  # closing an unplugged port does not raise either


def test_open_fails_cleanly_without_device() -> None:
    imu = RazorImu(RazorConfig(port='/dev/does-not-exist-razor'))
    assert imu.open() is False
    assert not imu.connected and 'serial error' in (imu.last_error or '')
    assert imu.poll() == []


def test_hold_versus_extrapolate() -> None:
    """Gap filling on exactly timed frames (pitch ramp 20 deg/s, 50 Hz) fed to the parser."""
    rate_rad_s = math.radians(20.0)
    frames = [(k * 0.02, 20.0 * k * 0.02) for k in range(4)]
    for gap_fill in ('hold', 'extrapolate'):
        imu = RazorImu(RazorConfig(port='x', gap_fill=gap_fill, max_extrapolation_s=0.04))
        imu.connected = True
        for t, pitch in frames:
            imu.feed(f'#YPR=0.00,{pitch:.2f},0.00\r\n'.encode(), t)
        last_angle = math.radians(frames[-1][1])
        est = imu.estimate(now_s=0.06 + 0.015)
        assert est is not None and est.method == gap_fill and not est.stale
        assert est.age_s == pytest.approx(0.015)
        assert est.rate_rad_s == pytest.approx(rate_rad_s, rel=1e-9)
        expected = last_angle if gap_fill == 'hold' else last_angle + rate_rad_s * 0.015
        assert est.angle_rad == pytest.approx(expected, rel=1e-9)
        late = imu.estimate(now_s=0.06 + 1.0)
        assert late is not None and late.stale
        capped = last_angle if gap_fill == 'hold' else last_angle + rate_rad_s * 0.04
        assert late.angle_rad == pytest.approx(capped, rel=1e-9)


def test_implausible_jump_rejected() -> None:
    imu = RazorImu(RazorConfig(port='x'))
    imu.connected = True
    assert len(imu.feed(b'#YPR=179.00,10.00,0.00\r\n', 0.00)) == 1
    assert len(imu.feed(b'#YPR=-179.00,12.00,0.00\r\n', 0.02)) == 1  # yaw wraps: 2 deg step
    assert imu.feed(b'#YPR=-179.00,70.00,0.00\r\n', 0.04) == []  # 58 deg in 20 ms
    assert imu.counters.jump == 1
    assert len(imu.feed(b'#YPR=-179.00,70.00,0.00\r\n', 1.0)) == 1  # after a gap: accepted


def test_config_validation_names_field() -> None:
    with pytest.raises(ValueError, match='axis'):
        RazorConfig(port='x', axis='heading')
    with pytest.raises(ValueError, match='sign'):
        RazorConfig(port='x', sign=2)
    with pytest.raises(ValueError, match='gap_fill'):
        RazorConfig(port='x', gap_fill='fuse')
    with pytest.raises(ValueError, match='offset_rad'):
        RazorConfig(port='x', offset_rad=float('nan'))
