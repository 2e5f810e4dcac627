"""Plant of the CSEA knee: actuator, series spring, brake, friction and the knee-side load.

Actuator side (reflected to the gear output):
    I_a th_a'' = tau_a - tau_s - R,   tau_s = k_s (th_a - th_ext)
with R the set-valued resistance of the brake (Coulomb, Eq 5.1) and the friction (Eq 7.3).

Knee side, two kinds (``LoadParams.kind``):

* ``pendulum``: the test bench, Eq 4.10:
  I_p th_p'' + d_p th_p' + m_p l g sin th_p = tau_s - tau_dev
* ``gait``: the orthosis of Eq 6.2 with I_ext = 0.  The leg imposes the gait torque, so the spring
  carries it, tau_s = tau_ext(t) = tau_ext,d(t) + tau_dev(t), and the knee angle follows
  algebraically, th_ext = th_a - tau_ext / k_s (Eq 4.5).  The actuator then obeys
  I_a th_a'' = tau_a - tau_ext - R.
* ``pendulum`` with ``detached`` (the identification set-ups of section 7.3): the spring is
  removed; until ``fixture_release_s`` a fixture clamps the pendulum to the actuator output
  (stiffness and damping of the fixture instead of k_s; its torque is the reaction torque tau_r
  of Eq 7.1), after that pendulum (Eq 7.2) and actuator move independently.
``tau_dev`` is the external *load* torque of Eq 6.27 (a disturbance, the experimenter's hand,
torque noise); it is passed per control period as values at the start and end of the period
and interpolated linearly in between.

End stops (``LoadParams.knee_min_rad`` / ``knee_max_rad``): outside its range the knee meets a
stiff stop.  Pendulum: the stop's torque -k_stop (th_p - lim) - d_stop th_p' (never pulling) adds
to Eq 4.10.  Massless gait leg: the knee sits where spring, stop and leg torque balance,
th_ext = (k_s th_a + k_stop lim - tau_ext) / (k_s + k_stop), and the actuator then feels the
spring torque k_s (th_a - th_ext) instead of tau_ext.

Stick/slip: at zero velocity the resistance can hold any torque up to its static capacity
C = a tau_EMB,max i_G + (alpha_0 + alpha_1); a *locked* actuator stays at rest while the net
driving torque is below C, and slips, with kinetic resistance (C_brake + tau_fr(|v|)) sgn(v),
once it exceeds C.  A slipping actuator whose velocity crosses zero within a step locks if the net
torque is then below C.  Integration: classical RK4 at a fixed sub-step.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from .control import friction_magnitude
from .params import SystemParams


@dataclass
class PlantState:
    t_s: float = 0.0
    actuator_angle: float = 0.0  # th_a, rad at the gear output
    actuator_velocity: float = 0.0
    knee_angle: float = 0.0  # th_ext (pendulum th_p), rad
    knee_velocity: float = 0.0
    brake_activation: float = 0.0  # (1 - e^{-t/t12}) a_EMB of Eq 5.1, 0..1
    locked: bool = False  # actuator held at rest by brake and/or static friction
    spring_torque: float = 0.0  # k_s (th_a - th_ext), N m on the leg
    load_torque: float = 0.0  # gait: tau_ext; pendulum: tau_dev


class Plant:
    """Fixed-step RK4 simulation of the actuator and its load with brake stick/slip."""

    def __init__(self, params: SystemParams, substeps: int = 4) -> None:
        if substeps < 1:
            raise ValueError('substeps must be >= 1')
        a = params.actuator
        ld = params.load
        self.params = params
        self.substeps = substeps
        self.inertia = a.inertia_kg_m2
        self.stiffness = a.stiffness_nm_per_rad
        self.brake_capacity = a.brake_torque_output_nm
        self.engage_tc = a.brake.engage_time_constant_s
        self.release_tc = a.brake.release_time_constant_s
        self.friction = a.friction
        self.static_friction = a.friction.static_nm
        self.has_friction = not a.friction.is_zero
        self.pendulum = ld.kind == 'pendulum'
        self.load_inertia = ld.inertia_kg_m2
        self.load_damping = ld.damping_nm_s_per_rad
        self.gravity_gain = ld.gravity_torque_gain_nm
        # Section 7.3 set-ups: spring removed; a fixture clamps the pendulum until its release.
        self.detached = self.pendulum and ld.detached
        self.fixture = (ld.fixture_stiffness_nm_per_rad, ld.fixture_damping_nm_s_per_rad,
                        ld.fixture_release_s)
        self.knee_min, self.knee_max = ld.knee_min_rad, ld.knee_max_rad
        self.stop_k, self.stop_d = ld.stop_stiffness_nm_per_rad, ld.stop_damping_nm_s_per_rad
        self.state = PlantState()

    def stop_torque(self, angle: float, velocity: float) -> float:
        """Torque of the knee's end stops on the pendulum (0 inside the range, never pulling)."""
        if angle > self.knee_max:
            return min(0.0, -self.stop_k * (angle - self.knee_max) - self.stop_d * velocity)
        if angle < self.knee_min:
            return max(0.0, self.stop_k * (self.knee_min - angle) - self.stop_d * velocity)
        return 0.0

    def gait_knee_angle(self, actuator_angle: float, load: float) -> float:
        """Knee angle of the massless leg: Eq 4.5, or the balance at an end stop."""
        k_s = self.stiffness
        free = actuator_angle - load / k_s
        if free > self.knee_max:
            return (k_s * actuator_angle + self.stop_k * self.knee_max - load) / (k_s + self.stop_k)
        if free < self.knee_min:
            return (k_s * actuator_angle + self.stop_k * self.knee_min - load) / (k_s + self.stop_k)
        return free

    def gait_spring_torque(self, actuator_angle: float, load: float) -> float:
        """What the actuator feels from the massless leg: tau_ext inside the range."""
        free = actuator_angle - load / self.stiffness
        if self.knee_min <= free <= self.knee_max:
            return load
        return self.stiffness * (actuator_angle - self.gait_knee_angle(actuator_angle, load))

    def coupling(self, t_s: float) -> tuple[float, float]:
        """(stiffness, damping) between actuator and pendulum at t: the series spring k_s, or
        for a detached pendulum the fixture before its release and nothing after."""
        if not self.detached:
            return self.stiffness, 0.0
        k, d, release = self.fixture
        return (k, d) if t_s < release else (0.0, 0.0)

    def coupling_torque(self) -> float:
        """Torque the coupling exerts on the leg now (spring, or fixture load cell, Eq 7.1)."""
        s = self.state
        k, d = self.coupling(s.t_s)
        torque = k * (s.actuator_angle - s.knee_angle)
        if d:
            torque += d * (s.actuator_velocity - s.knee_velocity)
        return torque

    # -- set-up -----------------------------------------------------------------------------
    def reset(self, actuator_angle: float, actuator_velocity: float, knee_angle: float,
              knee_velocity: float, load_torque: float = 0.0, locked: bool = False,
              brake_activation: float = 0.0, t_s: float = 0.0) -> None:
        s = PlantState(t_s, actuator_angle, 0.0 if locked else actuator_velocity, knee_angle,
                       knee_velocity, brake_activation, locked)
        s.load_torque = load_torque
        if not self.pendulum:
            s.knee_angle = self.gait_knee_angle(actuator_angle, load_torque)
        self.state = s
        s.spring_torque = self.coupling_torque()

    # -- dynamics ---------------------------------------------------------------------------
    def _resistance(self, v: float, net: float, brake: float) -> float:
        """Kinetic resistance opposing v (or, at v == 0, opposing the net torque)."""
        direction = v if v != 0.0 else net
        if direction == 0.0:
            return 0.0
        mag = brake
        if self.has_friction:
            mag += friction_magnitude(abs(v), self.friction)
        return mag if direction > 0 else -mag

    def advance(self, period_s: float, actuator_torque: float, brake_engage: bool,
                load_start: float, load_end: float) -> None:
        """Advance by one control period with the torque held (zero-order hold)."""
        if not (math.isfinite(actuator_torque) and math.isfinite(load_start)
                and math.isfinite(load_end)):
            raise ValueError('plant input must be finite')
        n = self.substeps
        h = period_s / n
        s = self.state
        k_s = self.stiffness
        for i in range(n):
            f0 = i / n
            f1 = (i + 1) / n
            load0 = load_start + (load_end - load_start) * f0
            load1 = load_start + (load_end - load_start) * f1
            self._brake(h, brake_engage)
            capacity = self.brake_capacity * s.brake_activation
            if self.pendulum:
                self._substep_pendulum(h, actuator_torque, load0, load1, capacity)
            else:
                self._substep_gait(h, actuator_torque, load0, load1, capacity)
            s.t_s += h
        s.load_torque = load_end
        if not self.pendulum:
            knee0 = s.knee_angle
            s.knee_angle = self.gait_knee_angle(s.actuator_angle, load_end)
            if s.knee_angle == s.actuator_angle - load_end / k_s:
                s.knee_velocity = s.actuator_velocity - (load_end - load_start) / period_s / k_s
            else:  # at a stop: the knee's mean rate over the period
                s.knee_velocity = (s.knee_angle - knee0) / period_s
        s.spring_torque = (k_s * (s.actuator_angle - s.knee_angle) if not self.detached
                           else self.coupling_torque())

    def _brake(self, h: float, engage: bool) -> None:
        """First-order activation of Eq 5.1 (release instantaneous unless a time constant)."""
        s = self.state
        if engage:
            s.brake_activation = (1.0 if self.engage_tc == 0.0 else
                                  1.0 - (1.0 - s.brake_activation) * math.exp(-h / self.engage_tc))
        else:
            s.brake_activation = (0.0 if self.release_tc == 0.0 else
                                  s.brake_activation * math.exp(-h / self.release_tc))

    def _substep_gait(self, h: float, tau_a: float, load0: float, load1: float,
                      capacity: float) -> None:
        s = self.state
        static = capacity + self.static_friction
        x0 = s.actuator_angle
        felt = self.gait_spring_torque
        if s.locked:
            if abs(tau_a - felt(x0, load0)) <= static:
                return
            s.locked = False
        inertia = self.inertia
        v0 = s.actuator_velocity
        loadm = 0.5 * (load0 + load1)

        def acc(x: float, v: float, load: float) -> float:
            net = tau_a - felt(x, load)
            return (net - self._resistance(v, net, capacity)) / inertia

        # Stick within the sub-step: the resistance can hold the net torque and, acting alone
        # on v0 (its first stage), stops the actuator inside this sub-step.  RK4's later stages
        # see the velocity already reversed and the resistance flipped with it, so their
        # average need not cross zero: without this the actuator crept on under an engaged
        # brake that could hold it (seen after a stop: 2 deg/s for seconds).
        if static > 0.0 and v0 != 0.0 and abs(tau_a - felt(x0, load0)) <= static:
            k1 = acc(x0, v0, load0)
            if k1 * v0 < 0.0 and abs(v0) <= h * abs(k1):
                s.actuator_angle += 0.5 * v0 * abs(v0 / k1)  # decelerates to rest
                s.actuator_velocity = 0.0
                s.locked = True
                return

        k1v = acc(x0, v0, load0)
        k2v = acc(x0 + 0.5 * h * v0, v0 + 0.5 * h * k1v, loadm)
        k3v = acc(x0 + 0.5 * h * (v0 + 0.5 * h * k1v), v0 + 0.5 * h * k2v, loadm)
        k4v = acc(x0 + h * (v0 + 0.5 * h * k2v), v0 + h * k3v, load1)
        s.actuator_angle += h * (v0 + h * (k1v + k2v + k3v) / 6.0)
        v1 = v0 + h * (k1v + 2.0 * k2v + 2.0 * k3v + k4v) / 6.0
        if static > 0.0 and ((v0 > 0.0 >= v1) or (v0 < 0.0 <= v1)) \
                and abs(tau_a - felt(s.actuator_angle, load1)) <= static:
            v1 = 0.0
            s.locked = True
        s.actuator_velocity = v1

    def _substep_pendulum(self, h: float, tau_a: float, load0: float, load1: float,
                          capacity: float) -> None:
        s = self.state
        static = capacity + self.static_friction
        k_s, d_c = self.coupling(s.t_s)  # (k_s, 0) unless detached (section 7.3)
        ia, ip = self.inertia, self.load_inertia
        dp, gg = self.load_damping, self.gravity_gain
        loadm = 0.5 * (load0 + load1)
        if s.locked and abs(tau_a - k_s * (s.actuator_angle - s.knee_angle)
                            + d_c * s.knee_velocity) > static:
            s.locked = False
        locked = s.locked
        xa = s.actuator_angle

        def deriv(ta: float, va: float, tp: float, vp: float,
                  load: float) -> tuple[float, float, float, float]:
            spring = k_s * (ta - tp)
            if d_c:
                spring += d_c * (va - vp)
            ap = (spring - dp * vp - gg * math.sin(tp) - load + self.stop_torque(tp, vp)) / ip
            if locked:
                return 0.0, 0.0, vp, ap
            net = tau_a - spring
            aa = (net - self._resistance(va, net, capacity)) / ia
            return va, aa, vp, ap

        va0, tp0, vp0 = s.actuator_velocity, s.knee_angle, s.knee_velocity
        k1 = deriv(xa, va0, tp0, vp0, load0)
        k2 = deriv(xa + 0.5 * h * k1[0], va0 + 0.5 * h * k1[1], tp0 + 0.5 * h * k1[2],
                   vp0 + 0.5 * h * k1[3], loadm)
        k3 = deriv(xa + 0.5 * h * k2[0], va0 + 0.5 * h * k2[1], tp0 + 0.5 * h * k2[2],
                   vp0 + 0.5 * h * k2[3], loadm)
        k4 = deriv(xa + h * k3[0], va0 + h * k3[1], tp0 + h * k3[2], vp0 + h * k3[3], load1)
        w = h / 6.0
        s.actuator_angle = xa + w * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
        va1 = va0 + w * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
        s.knee_angle = tp0 + w * (k1[2] + 2 * k2[2] + 2 * k3[2] + k4[2])
        s.knee_velocity = vp0 + w * (k1[3] + 2 * k2[3] + 2 * k3[3] + k4[3])
        if not locked and static > 0.0 and ((va0 > 0.0 >= va1) or (va0 < 0.0 <= va1)) \
                and abs(tau_a - k_s * (s.actuator_angle - s.knee_angle)
                        + d_c * s.knee_velocity) <= static:
            va1 = 0.0
            s.locked = True
        s.actuator_velocity = 0.0 if locked else va1

    # -- energy (for tests of passivity) ------------------------------------------------------
    def mechanical_energy(self, inertia_actuator: float | None = None) -> float:
        """Kinetic + spring + gravitational energy (pendulum) of the current state (J)."""
        s = self.state
        ia = self.inertia if inertia_actuator is None else inertia_actuator
        e = 0.5 * ia * s.actuator_velocity ** 2 + 0.5 * self.stiffness * (
            s.actuator_angle - s.knee_angle) ** 2
        if self.pendulum:
            e += 0.5 * self.load_inertia * s.knee_velocity ** 2 + self.gravity_gain * (
                1.0 - math.cos(s.knee_angle))
        return e


class Sensors:
    """Encoder quantisation and harmonic-drive ripple, IMU sample rate and noise (section 6.5).

    Velocity: the exact actuator velocity when the encoder is ideal, else the backward
    difference of the quantised angle over the control period (what section 6.5 filters).
    The knee angle is sampled at the IMU rate and held in between (a 50 Hz IMU in a 1 kHz loop).
    """

    def __init__(self, params: SystemParams, rng, period_s: float) -> None:
        sp = params.sensors
        self.step = sp.encoder_step_rad
        self.ripple = sp.hd_ripple_amplitude_rad
        self.ripple_gain = 2.0 * params.actuator.gear_ratio
        self.imu_period = 0.0 if sp.imu_rate_hz == 0.0 else 1.0 / sp.imu_rate_hz
        self.imu_noise = sp.imu_noise_std_rad
        self.rng = rng
        self.period = period_s
        self._last_angle: float | None = None
        self._next_imu_s = 0.0
        self._imu_value = 0.0
        self.imu_fresh = False  # the last measure() took a new IMU sample

    def encoder_angle(self, true_angle: float) -> float:
        a = true_angle
        if self.ripple:
            a += self.ripple * math.sin(self.ripple_gain * true_angle)
        if self.step:
            a = round(a / self.step) * self.step
        return a

    def measure(self, state: PlantState) -> tuple[float, float, float]:
        """(actuator angle, actuator velocity, knee angle) as the controller sees them;
        ``imu_fresh`` tells whether the knee angle is a new IMU sample or the held one."""
        angle = self.encoder_angle(state.actuator_angle)
        if self.step == 0.0 and self.ripple == 0.0:
            velocity = state.actuator_velocity
        elif self._last_angle is None:
            velocity = state.actuator_velocity  # the first sample has no predecessor
        else:
            velocity = (angle - self._last_angle) / self.period
        self._last_angle = angle
        self.imu_fresh = self.imu_period == 0.0 or state.t_s + 1e-12 >= self._next_imu_s
        if self.imu_fresh:
            noise = self.rng.normal(0.0, self.imu_noise) if self.imu_noise else 0.0
            self._imu_value = state.knee_angle + noise
            if self.imu_period:
                self._next_imu_s += self.imu_period
        return angle, velocity, self._imu_value
