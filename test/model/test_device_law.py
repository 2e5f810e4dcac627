"""The law at the device (csea_ros.model.device_law): the equation, validity, the passive
fallback, bumpless recovery, the brake guard, and controller stalls in the closed loop."""
from __future__ import annotations

import math

import numpy as np
import pytest

from csea_ros.model.control import (
    ImpedanceController,
    Measurement,
    inertia_shaping,
    tracking_input,
)
from csea_ros.model.device_law import (
    DeviceLaw,
    DeviceLawConfig,
    LawEvaluator,
    law_setpoint,
)
from csea_ros.model.fsm import FsmState
from csea_ros.model.scenario import load_scenario, parse_set
from csea_ros.model.simulation import reference_point, simulate

MS = 1_000_000


@pytest.fixture(scope='module')
def thesis():
    return load_scenario('thesis_sim')


def _law(states=(2, 2, 2), angle=(0.1, 0.1, 0.1), velocity=(0.0, 0.0, 0.0),
         ff=(1.0, 1.0, 1.0), k=200.0, d=10.0, c=-0.1) -> DeviceLaw:
    return DeviceLaw(0.01, 0.01, list(angle), list(velocity), list(ff), list(states),
                     [k] * 4, [d] * 4, [c] * 4, 296.0, 60.0)


def _config(**kw) -> DeviceLawConfig:
    base = dict(period_s=0.001, velocity_filter_cutoff_rad_per_s=0.0,
                spring_torque_filter_cutoff_rad_per_s=0.0, fallback_ramp_s=0.1,
                recovery_ramp_s=0.05, brake_engage_tolerance_rad=0.035,
                brake_engage_max_speed_rad_per_s=0.5, passive_damping_nm_s_per_rad=9.0,
                torque_limit_nm=60.0, spring_stiffness_nm_per_rad=296.0)
    base.update(kw)
    return DeviceLawConfig(**base)


def test_law_at_age_zero_is_eq_6_3_with_eq_6_19(thesis) -> None:
    """tau_ff + K e + D e' + c tau_s must equal r u_ci + (1 - r) tau_s of Eq 6.3/6.19 (the
    controller's torque is the device's function at age 0)."""
    ctl = ImpedanceController(thesis.params)
    ref = thesis.build_reference(None)
    r = ref.evaluate(np.array([0.9]))  # swing
    rp = reference_point(r, 0)
    meas = Measurement(rp.actuator[0] + 0.01, rp.actuator[1] - 0.3, rp.knee[0] - 0.02)
    ctl.fsm.state = FsmState.SWING_FLEXION
    ctl.fsm._last_contact = False
    out = ctl.step(0.9, meas, rp, False)
    assert out.fsm_state == FsmState.SWING_FLEXION
    g = ctl.gains[FsmState.SWING_FLEXION]
    u = tracking_input(g.inertia_d_kg_m2, ctl.stiffness, g.stiffness_d_nm_per_rad,
                       g.damping_d_nm_s_per_rad, rp.actuator, rp.knee[0], meas.actuator_angle,
                       meas.actuator_velocity)
    spring = ctl.stiffness * (meas.actuator_angle - meas.knee_angle)
    a, b = inertia_shaping(u, ctl.inertia, g.inertia_d_kg_m2, spring)
    assert out.torque_nm == pytest.approx(a + b, rel=1e-12, abs=1e-12)
    assert abs(a + b) > 1.0  # not a trivial zero


def test_between_knots_the_setpoint_follows_the_planned_reference(thesis) -> None:
    """A law over 0.5 s of the thesis gait (10 ms knots): the device's setpoint within 1e-6 rad
    of the reference and its feed-forward within 0.1 N m (linear interpolation of tau_ff:
    h^2/8 |tau_ff''|)."""
    from csea_ros.model.trajectory import ReferenceBuffer, segment_from_samples
    ctl = ImpedanceController(thesis.params)
    ref = thesis.build_reference(None)
    t_k = np.arange(0, 1.61, 0.01)
    r = ref.evaluate(t_k)
    buf = ReferenceBuffer()
    buf.insert(segment_from_samples(0, 10 * MS, r, np.zeros(t_k.size, bool)))
    t_ns = 700 * MS + 300_000
    rp = buf.sample(t_ns)
    ctl.fsm.state = FsmState.SWING_FLEXION
    out = ctl.step(t_ns * 1e-9, Measurement(rp.actuator[0], 0.0, rp.knee[0]), rp, False,
                   buf.knots_after(t_ns, 50), t_ns)
    law = out.law
    assert law.horizon_s == pytest.approx(0.4997, abs=1e-9)
    for age in np.arange(0.0, 0.4997, 0.0013):
        sp = law_setpoint(law, float(age))
        exact = buf.sample(t_ns + int(round(age * 1e9)))
        assert sp.angle == pytest.approx(exact.actuator[0], abs=1e-6)
        assert sp.feedforward == pytest.approx(ctl.feedforward(sp.fsm_state, exact), abs=0.1)


def test_past_its_horizon_the_law_ramps_out_to_a_pure_damper() -> None:
    dev = LawEvaluator(_config())
    dev.command(_law(), 0)
    v = 2.0
    out = dev.step(10 * MS, 0.1, v, 0.1)  # inside the horizon (20 ms)
    assert out.valid and out.weight == 1.0
    weights = []
    for k in range(21, 200):
        out = dev.step(k * MS, 0.1, v, 0.1)
        weights.append(out.weight)
    # the weight falls by T / fallback_ramp per period: 0 after 100 periods, not before
    assert weights[0] == pytest.approx(0.99)
    assert weights[98] > 0.0 and weights[100] == 0.0
    assert np.all(np.diff(weights) <= 0)
    # then only the damping is left: tau = -D theta', it dissipates (tau theta' < 0)
    assert out.torque_nm == pytest.approx(-10.0 * v)
    assert out.torque_nm * v < 0


def test_a_fresh_law_is_blended_in_without_a_step() -> None:
    """After a fallback the torque changes per period by at most
    |tau_law - tau_passive| T / recovery_ramp (plus the law's own change)."""
    dev = LawEvaluator(_config())
    dev.command(_law(), 0)
    for k in range(300):  # far past the horizon: passive
        dev.step(k * MS, 0.0, 0.0, 0.0)
    assert dev.weight == 0.0
    big = _law(ff=(50.0, 50.0, 50.0))
    dev.command(big, 300 * MS)
    torques = [dev.step((300 + i) * MS, 0.0, 0.0, 0.0).torque_nm for i in range(19)]
    bound = (50.0 + 200.0 * 0.1) * 0.001 / 0.05
    assert max(abs(b - a) for a, b in zip([0.0, *torques], torques, strict=False)) <= \
        bound + 1e-9
    assert torques[-1] == pytest.approx(19 * bound)


def test_the_brake_locks_only_near_its_setpoint_and_slow_and_holds_once_locked() -> None:
    stance = _law(states=(1, 1, 1), angle=(0.2, 0.2, 0.2))
    dev = LawEvaluator(_config())
    dev.command(stance, 0)
    far = dev.step(1 * MS, 0.2 + math.radians(5), 0.0, 0.2)
    assert not far.brake_engage and far.torque_nm != 0.0  # held by the law instead
    fast = dev.step(2 * MS, 0.2, 1.0, 0.2)
    assert not fast.brake_engage
    near = dev.step(3 * MS, 0.2 + math.radians(1), 0.1, 0.2)
    assert near.brake_engage and near.torque_nm == 0.0
    # once it holds it keeps holding while the plan says stance, also past the horizon
    held = dev.step(500 * MS, 0.2 + math.radians(10), 0.0, 0.2)
    assert held.brake_engage and not held.valid
    dev.command(_law(states=(2, 2, 2), angle=(0.2, 0.2, 0.2)), 501 * MS)
    assert not dev.step(502 * MS, 0.2, 0.0, 0.2).brake_engage


def test_a_command_without_a_law_goes_passive_and_an_older_law_is_ignored() -> None:
    dev = LawEvaluator(_config())
    dev.command(_law(), 10 * MS)
    dev.command(_law(ff=(9.0, 9.0, 9.0)), 5 * MS)  # out of order: ignored
    assert dev.step(10 * MS, 0.1, 0.0, 0.1).law_torque.feedforward == 1.0
    dev.command(None, 11 * MS)
    out = dev.step(11 * MS, 0.1, 0.0, 0.1)
    assert not out.valid and out.weight < 1.0


@pytest.mark.parametrize('bad', ['nan', 'length', 'state', 'damping', 'spacing'])
def test_a_bad_law_is_refused(bad: str) -> None:
    law = _law()
    if bad == 'nan':
        law.feedforward[1] = math.nan
    elif bad == 'length':
        law.velocity = [0.0]
    elif bad == 'state':
        law.fsm_state[2] = 7
    elif bad == 'damping':
        law.damping = [-1.0] * 4
    else:
        law.first_spacing_s = 0.0
    with pytest.raises(ValueError):
        law.validate()


# -- controller stalls in the closed loop (in process, the same model as the nodes) ----------

def _knee_error_deg(log, after_s: float = 1.3) -> float:
    k = int(after_s / log.period_s)
    return float(np.degrees(np.max(np.abs(log['knee_angle'][k:] - log['knee_angle_d'][k:]))))


@pytest.fixture(scope='module')
def eight_cycles():
    return load_scenario('thesis_sim', parse_set(['cycles=8']))


@pytest.fixture(scope='module')
def nominal(eight_cycles):
    return _knee_error_deg(simulate(eight_cycles))


@pytest.mark.parametrize('pause_s', [0.1, 0.2, 0.5])
def test_a_controller_stall_inside_the_horizon_costs_no_tracking(eight_cycles, nominal,
                                                                 pause_s: float) -> None:
    """Six stalls 1.37 s apart (different gait phases), each shorter than the law's 0.5 s
    horizon: the device tracks the planned law, so the knee error stays within 0.05 deg of the
    unpaused run (the planned setpoint differs from the reference by < 1e-6 rad, the
    feed-forward by < 0.1 N m, i.e. < 0.1 / k_t = 0.05 deg)."""
    log = simulate(eight_cycles, outages=[(1.0 + 1.37 * i, pause_s) for i in range(6)])
    assert _knee_error_deg(log) <= nominal + 0.05


def test_without_the_horizon_the_same_stalls_throw_the_knee(eight_cycles) -> None:
    """The control case: a law of knot 0 only (command_horizon_s = 0: what a command that
    carries a torque sample amounts to) goes passive at once, and the imposed gait torque
    (up to 40 N m on I_a = 0.0991 kg m^2) throws the knee by far more than 1.5 deg in 0.2 s."""
    sc = load_scenario('thesis_sim', parse_set(['cycles=8',
                                                'params.controller.command_horizon_s=0']))
    log = simulate(sc, outages=[(1.0 + 1.37 * i, 0.2) for i in range(6)])
    assert _knee_error_deg(log) > 10.0


def test_a_stall_past_the_horizon_falls_back_passively_and_recovers(eight_cycles) -> None:
    """1 s stalls: 0.5 s of plan, then the passive fallback; the knee stays inside its end
    stops, no brake engages far off, the torque changes per period at most by the device's
    rate limit (2 tau_limit T / recovery_ramp_s) away from the brake's own switches, and within
    one gait cycle after each stall tracking is nominal again."""
    stalls = [(1.0 + 2.6 * i, 1.0) for i in range(4)]
    log = simulate(eight_cycles, outages=stalls)
    lo, hi = eight_cycles.params.load.knee_min_rad, eight_cycles.params.load.knee_max_rad
    assert lo < float(np.min(log['knee_angle'])) and float(np.max(log['knee_angle'])) < hi
    err_a = np.abs(log['actuator_angle'] - log['actuator_angle_d'])
    engage = np.flatnonzero(np.diff(log['brake_engage']) > 0.5) + 1
    assert engage.size >= 4 and float(np.max(err_a[engage])) < math.radians(2.0)
    c = eight_cycles.params.controller
    period = c.period_s
    # the blend's rate limit: the full range 2 tau_limit within the recovery ramp
    max_step = 2 * eight_cycles.params.actuator.torque_limit_nm * period / c.recovery_ramp_s
    # every period away from the brake's switches (the FSM's own): at most the rate limit, or
    # the law's own nominal change (0.56 N m here)
    steps = np.abs(np.diff(log['torque_command']))
    brake = log['brake_engage']
    assert float(np.max(steps[brake[1:] == brake[:-1]])) <= max_step + 1e-9
    for start, length in stalls:
        end = int((start + length) / period)
        one_cycle = end + int(1.3 / period)
        later = err_a[one_cycle:one_cycle + 300]
        if later.size:
            assert float(np.max(later)) < math.radians(1.5)
