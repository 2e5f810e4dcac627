"""Feedback timing and SYNC matching: the simulated drive answers SYNC after a delay with jitter,
the driver must return feedback of its own SYNC or flag it stale, never a mix of two SYNCs."""

from __future__ import annotations

import struct

import pytest
from hw_helpers import RigidShaft

from csea_ros.hardware.can_timing import FeedbackBudget, frame_bits_worst_case
from csea_ros.hardware.epos import EposConfig, EposDriver, EposStateError
from csea_ros.hardware.sim_epos import FirmwareProfile, SimEpos
from csea_ros.hardware.units import DriveScaling

TPDO1, TPDO2 = 0x181, 0x281


def sim_answers(sim: SimEpos) -> dict[int, tuple[int, int, int, int]]:
    """(statusword, position, velocity, current) the drive sent for each SYNC number."""
    t1: dict[int, tuple[int, int]] = {}
    t2: dict[int, tuple[int, int]] = {}
    for n, cob, payload in list(sim.tpdo_log):
        if cob == TPDO1:
            t1[n] = struct.unpack_from('<Hi', payload)
        elif cob == TPDO2:
            t2[n] = struct.unpack_from('<ih', payload)
    return {n: t1[n] + t2[n] for n in t1 if n in t2}


def run_cycles(driver: EposDriver, n: int, torque_nm: float) -> list:
    out = []
    for _ in range(n):
        try:
            out.append(driver.cycle(torque_nm))
        except EposStateError:  # nothing complete yet: allowed only before any feedback
            assert not any(fb is not None for fb in out)
            out.append(None)
    return out


def check_matching(feedback: list, answers: dict[int, tuple[int, int, int, int]]) -> tuple[int,
                                                                                          int]:
    """Each fresh feedback equals its own SYNC's answer; each stale one equals ONE earlier
    SYNC's answer (no mix).  Returns (fresh, stale) counts."""
    fresh = stale = 0
    for i, fb in enumerate(feedback):
        if fb is None:
            continue
        got = (fb.statusword, fb.position_quadcounts, fb.velocity_rpm, fb.current_ma)
        own = i + 1  # the drive numbers SYNCs from 1 after NMT start; bring-up sends none
        if fb.fresh:
            fresh += 1
            assert got == answers[own], f'cycle {i}: fresh feedback not from its own SYNC'
        else:
            stale += 1
            assert any(answers.get(n) == got for n in range(1, own)), \
                f'cycle {i}: stale feedback is not the answer to one earlier SYNC'
    return fresh, stale


@pytest.fixture
def moving_shaft() -> RigidShaft:
    # moving and accelerating: position and velocity differ at every SYNC
    shaft = RigidShaft()
    shaft.set_state(0.0, 0.5)
    return shaft


def test_tpdo_delay_inside_budget_gives_fresh_feedback(channel: str, moving_shaft: RigidShaft
                                                       ) -> None:
    delay_s = 0.002
    sim = SimEpos(channel, moving_shaft, tpdo_delay_s=delay_s).start()
    # the budget knows the drive's response; 0.1 s host term for this shared test machine
    budget = FeedbackBudget(drive_response_s=delay_s, host_wakeup_s=0.1)
    cfg = EposConfig(channel=channel, heartbeat_consumer_time_s=0.4, feedback_budget=budget)
    assert cfg.feedback_timeout_s == pytest.approx(budget.total_s)
    drv = EposDriver(cfg)
    try:
        drv.bring_up()
        feedback = run_cycles(drv, 30, 20.0)
        assert feedback[0] is not None  # no "no feedback yet" on the first cycle
        fresh, stale = check_matching(feedback, sim_answers(sim))
        assert fresh == 30 and stale == 0
        assert drv.fault is None
    finally:
        drv.close()
        sim.stop()


def test_jitter_feedback_is_from_its_own_sync_or_stale(channel: str, moving_shaft: RigidShaft
                                                       ) -> None:
    # delay + jitter straddle the timeout: some answers are in time, some late
    sim = SimEpos(channel, moving_shaft, tpdo_delay_s=0.001, tpdo_jitter_s=0.006, seed=7).start()
    cfg = EposConfig(channel=channel, heartbeat_consumer_time_s=0.4, feedback_timeout_s=0.003,
                     tpdo_lost_after_s=0.2, max_missed_feedback=10_000)
    drv = EposDriver(cfg)
    try:
        drv.bring_up()
        feedback = run_cycles(drv, 200, 20.0)
        fresh, stale = check_matching(feedback, sim_answers(sim))
        assert fresh > 0 and stale > 0  # both cases exercised
        assert drv.feedback_counters['late'] > 0
    finally:
        drv.close()
        sim.stop()


def test_lost_tpdos_never_shift_or_mix_the_feedback(channel: str, moving_shaft: RigidShaft
                                                    ) -> None:
    """Frames lost as on firmware before 2033h ("sporadic losing of TxPDO"): the cycle that
    lost one is stale, the next ones are fresh again, and nothing pairs two SYNCs."""
    lossy = FirmwareProfile(0x2033, tpdo_loss_probability=0.05)
    sim = SimEpos(channel, moving_shaft, firmware=lossy, seed=3).start()
    cfg = EposConfig(channel=channel, heartbeat_consumer_time_s=0.4, feedback_timeout_s=0.01,
                     max_missed_feedback=10_000)
    drv = EposDriver(cfg)
    try:
        drv.bring_up()
        feedback = run_cycles(drv, 300, 5.0)
        fresh, stale = check_matching(feedback, sim_answers(sim))
        assert drv.feedback_counters['lost'] > 0 and stale > 0
        # each lost frame costs its own cycle only (5 % of 2 frames: ~10 % of the cycles; a
        # shift after a loss would make every later cycle stale)
        assert stale <= 3 * drv.feedback_counters['lost']
        assert all(fb.fresh for fb in feedback[-20:]) or fresh > 0.8 * len(feedback)
    finally:
        drv.close()
        sim.stop()


def test_feedback_timeout_follows_from_the_budget(channel: str) -> None:
    # worst-case standard frames: 0 B 55 bit, 1 B 65, 6 B 115, 8 B 135
    assert [frame_bits_worst_case(n) for n in (0, 1, 6, 8)] == [55, 65, 115, 135]
    budget = FeedbackBudget()
    # RPDO1 6 B + SYNC + TPDO1 6 B + TPDO2 8 B + two heartbeats at 1 Mbit/s
    assert budget.wire_s == pytest.approx((115 + 55 + 115 + 135 + 2 * 65) * 1e-6)
    assert budget.total_s == pytest.approx(1.5 * (550e-6 + 0.0005 + 0.0005 + 0.0003))
    cfg = EposConfig(channel=channel, interface='socketcan', scaling=DriveScaling())
    assert cfg.feedback_timeout_s == pytest.approx(budget.total_s)
    with pytest.raises(ValueError, match='feedback_timeout_s'):
        EposConfig(channel=channel, interface='socketcan', feedback_timeout_s=0.0004)
    # at 125 kbit/s the same frames need 4.4 ms: a 3 ms timeout cannot work
    with pytest.raises(ValueError, match='feedback_timeout_s'):
        EposConfig(channel=channel, interface='socketcan', bitrate=125_000,
                   feedback_timeout_s=0.003)
