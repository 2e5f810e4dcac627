"""Parameter identification of section 7.3 from measured arrays (numpy/scipy, no ROS).

Every function takes plain arrays (SI units) so that the same code serves in-process runs
(:class:`~csea_ros.model.simulation.RunLog` columns) and recorded MCAP runs.  The experiments
that produce the data are the scenarios ``config/scenarios/identify_*.yaml``.

* **Mass moment** m_p l_p,cg (Eq 7.1): the detached pendulum is clamped at several angles; per
  hold, m_p l_p,cg = tau_r / (g sin theta_p).  Combined over the holds in the least-squares
  sense, m_p l_p,cg = sum(tau_r sin theta_p) / (g sum(sin^2 theta_p)), so the holds at large
  angles (large gravity torque, small relative error) weigh most.
* **Pendulum inertia and damping** I_p, d_p (Eq 7.2, I_p theta'' + d_p theta' = -m_p l g
  sin theta): a least-squares fit of the *simulated* free oscillation to the measured angle
  (:func:`fit_free_oscillation`, scipy ``least_squares``, Levenberg-Marquardt like the thesis's
  ``lsqcurvefit``).  Why not a linear regression of Eq 7.2 on measured accelerations: the IMU
  gives the angle at 50 Hz with about 0.1 deg noise; differentiating twice multiplies that noise
  by about (2 / T)^2 = 1e4 (T = 20 ms), i.e. about 17 rad/s^2 against oscillation accelerations
  of about 2.5 rad/s^2, so accelerations would need heavy filtering whose lag biases d_p.  The
  ODE fit uses the raw samples, its residual is the sensor noise itself, and the amplitude decay
  over many periods determines the small d_p.
* **Series stiffness** k_s (Eq 7.6): static holds of the actuator-driven pendulum; the spring
  deflection theta_a - theta_p regressed on the gravity torque tau_g = m_p l g sin theta_p gives
  deflection = tau_g / k_s + offset (the intercept compensates the offset of section 7.3); only
  holds above 10 deg are used (section 7.3: small deflections are dominated by absolute errors).
* **Actuator friction** (Eq 7.3): inverse dynamics tau_fr = tau_a - I_a theta_a'' - tau_c
  (Eq 7.5 with the coupling torque tau_c: zero for the detached actuator of the velocity ramp,
  the spring torque k_s (theta_a - theta_p) with the pendulum attached), then a bounded
  least-squares fit of Eq 7.3 with every coefficient >= 0 so the compensation stays passive
  (Eq 7.4).  Velocity and acceleration come from a Savitzky-Golay filter of the encoder angle
  (a local polynomial: no lag, the quantisation of 2 pi / 640000 rad averaged over the window).
"""
from __future__ import annotations

import copy
import datetime as _dt
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from scipy.optimize import least_squares
from scipy.signal import savgol_filter

from ..model.control import friction_torque
from ..model.params import FrictionParams, load_system_params, load_yaml

__all__ = [
    'EXPERIMENTS', 'FrictionFit', 'FreeOscillationFit', 'Hold', 'IdentificationError',
    'MassMomentFit', 'friction_keys', 'identify_friction', 'identify_pendulum',
    'identify_stiffness', 'release_index', 'result_to_json',
    'StiffnessFit', 'find_holds', 'fit_free_oscillation', 'fit_friction', 'friction_samples',
    'hold_means', 'mass_moment_from_holds', 'sample_instants', 'stiffness_from_holds',
    'write_params_file',
]

G = 9.81


class IdentificationError(ValueError):
    """The data do not support the identification (too short, no holds, no motion)."""


# ---------------------------------------------------------------------------------------------
# segmentation
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Hold:
    """One static hold: sample range [start, stop) of its settled part and its desired level."""

    start: int
    stop: int
    level_rad: float
    t_start_s: float
    t_stop_s: float


def find_holds(t_s: np.ndarray, desired: np.ndarray, *, min_duration_s: float = 1.0,
               settled_fraction: float = 0.5, tolerance_rad: float = 1e-9) -> list[Hold]:
    """Intervals where the desired angle is constant for at least ``min_duration_s``; of each,
    the last ``settled_fraction`` (the transient after the step is left out)."""
    t = np.asarray(t_s, dtype=float)
    d = np.asarray(desired, dtype=float)
    if t.size < 2:
        return []
    change = np.flatnonzero(np.abs(np.diff(d)) > tolerance_rad) + 1
    edges = np.concatenate([[0], change, [t.size]])
    holds = []
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        if b - a < 2 or t[b - 1] - t[a] < min_duration_s:
            continue
        first = a + int((1.0 - settled_fraction) * (b - a))
        holds.append(Hold(int(first), int(b), float(d[a]), float(t[first]), float(t[b - 1])))
    return holds


def sample_instants(values: np.ndarray) -> np.ndarray:
    """Indices where a sample-and-hold signal (the 50 Hz IMU in the 1 kHz log) takes a new value."""
    v = np.asarray(values, dtype=float)
    if v.size == 0:
        return np.zeros(0, dtype=np.int64)
    return np.concatenate([[0], np.flatnonzero(np.diff(v) != 0.0) + 1])


def hold_means(holds: list[Hold], *signals: np.ndarray) -> np.ndarray:
    """Mean of each signal over the settled part of each hold, shape (holds, signals)."""
    return np.array([[float(np.mean(np.asarray(s)[h.start:h.stop])) for s in signals]
                     for h in holds]).reshape(len(holds), len(signals))


# ---------------------------------------------------------------------------------------------
# Eq 7.1: mass moment from static holds
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class MassMomentFit:
    mass_moment_kg_m: float  # m_p l_p,cg
    std_kg_m: float  # spread of the per-hold values (the thesis's "standard deviation")
    per_hold_kg_m: tuple[float, ...]
    angles_rad: tuple[float, ...]


def mass_moment_from_holds(theta_p: np.ndarray, reaction_torque_nm: np.ndarray, *,
                           gravity_m_per_s2: float = G,
                           min_angle_rad: float = math.radians(5.0)) -> MassMomentFit:
    """m_p l_p,cg from per-hold mean angles and reaction torques (Eq 7.1)."""
    th = np.asarray(theta_p, dtype=float)
    tau = np.asarray(reaction_torque_nm, dtype=float)
    use = np.isfinite(th) & np.isfinite(tau) & (np.abs(th) >= min_angle_rad)
    if np.count_nonzero(use) < 1:
        raise IdentificationError('Eq 7.1 needs at least one hold with |theta_p| >= '
                                  f'{math.degrees(min_angle_rad):.0f} deg')
    s = np.sin(th[use])
    per = tau[use] / (gravity_m_per_s2 * s)
    value = float(np.sum(tau[use] * s) / (gravity_m_per_s2 * np.sum(s * s)))
    return MassMomentFit(value, float(np.std(per, ddof=1)) if per.size > 1 else 0.0,
                         tuple(float(x) for x in per), tuple(float(x) for x in th[use]))


# ---------------------------------------------------------------------------------------------
# Eq 7.2: free oscillation
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class FreeOscillationFit:
    inertia_kg_m2: float  # I_p
    damping_nm_s_per_rad: float  # d_p
    initial_angle_rad: float
    initial_velocity_rad_per_s: float
    angle_offset_rad: float  # constant sensor offset (fitted, compensates a mounting error)
    residual_rms_rad: float
    inertia_std_kg_m2: float  # from the Jacobian (noise only, not the error of m_p l)
    damping_std_nm_s_per_rad: float
    samples: int
    duration_s: float


def _simulate_pendulum(t: np.ndarray, inertia: float, damping: float, gain: float,
                       theta0: float, omega0: float, step_s: float) -> np.ndarray:
    """theta(t) of Eq 7.2 by classical RK4 on a fixed grid from t[0], cubic Hermite
    interpolation (theta and theta' known at the grid points) at the sample times.

    With omega h <= 0.1 (h = 20 ms for the bench pendulum) the RK4 phase error after 50 periods
    is about 1e-4 rad, an order of magnitude below the IMU noise, and the frequency error about
    1e-6 relative: negligible against the identification tolerances.
    """
    n = int(math.ceil((t[-1] - t[0]) / step_s)) + 1
    h = step_s
    th, om = theta0, omega0
    a, b = damping / inertia, gain / inertia
    sin = math.sin
    ths = [th]
    oms = [om]
    for _ in range(n):
        k1t, k1o = om, -a * om - b * sin(th)
        t2, o2 = th + 0.5 * h * k1t, om + 0.5 * h * k1o
        k2t, k2o = o2, -a * o2 - b * sin(t2)
        t3, o3 = th + 0.5 * h * k2t, om + 0.5 * h * k2o
        k3t, k3o = o3, -a * o3 - b * sin(t3)
        t4, o4 = th + h * k3t, om + h * k3o
        k4t, k4o = o4, -a * o4 - b * sin(t4)
        th += h * (k1t + 2.0 * k2t + 2.0 * k3t + k4t) / 6.0
        om += h * (k1o + 2.0 * k2o + 2.0 * k3o + k4o) / 6.0
        if not (abs(th) < 1e3):
            return np.full(t.size, np.nan)
        ths.append(th)
        oms.append(om)
    g_th = np.asarray(ths)
    g_om = np.asarray(oms)
    x = (t - t[0]) / h
    i = np.clip(np.floor(x).astype(np.int64), 0, n - 1)
    u = x - i
    h00 = (1 + 2 * u) * (1 - u) ** 2
    h10 = u * (1 - u) ** 2
    h01 = u * u * (3 - 2 * u)
    h11 = u * u * (u - 1)
    return h00 * g_th[i] + h10 * h * g_om[i] + h01 * g_th[i + 1] + h11 * h * g_om[i + 1]


def fit_free_oscillation(t_s: np.ndarray, theta: np.ndarray, mass_moment_kg_m: float, *,
                         gravity_m_per_s2: float = G,
                         inertia_guess_kg_m2: float | None = None) -> FreeOscillationFit:
    """I_p and d_p of Eq 7.2 from a free oscillation (angle samples, e.g. the raw IMU).

    Fitted parameters: I_p, d_p, theta(t0), theta'(t0) and a constant angle offset; the gravity
    gain m_p l_p,cg g is given (Eq 7.1), as in the thesis.
    """
    t = np.asarray(t_s, dtype=float)
    y = np.asarray(theta, dtype=float)
    ok = np.isfinite(t) & np.isfinite(y)
    t, y = t[ok], y[ok]
    if t.size < 20 or t[-1] - t[0] < 1.0:
        raise IdentificationError('free oscillation: need at least 20 samples over 1 s')
    if not (math.isfinite(mass_moment_kg_m) and mass_moment_kg_m > 0):
        raise IdentificationError('free oscillation: m_p l_p,cg must be > 0 (Eq 7.1 first)')
    gain = mass_moment_kg_m * gravity_m_per_s2
    t = t - t[0]
    centred = y - np.mean(y)
    crossings = np.flatnonzero(np.diff(np.signbit(centred)))
    if crossings.size < 3:
        raise IdentificationError('free oscillation: fewer than two half periods in the data')
    if inertia_guess_kg_m2 is None:
        half = np.median(np.diff(t[crossings]))
        omega = math.pi / half
        inertia_guess_kg_m2 = gain / omega ** 2
    n0 = min(5, t.size - 1)
    omega0 = float(np.polyfit(t[:n0 + 1], y[:n0 + 1], 1)[0])
    x0 = np.array([inertia_guess_kg_m2, 0.01 * inertia_guess_kg_m2, y[0], omega0, 0.0])
    omega_guess = math.sqrt(gain / inertia_guess_kg_m2)
    step = min(float(np.median(np.diff(t))), 0.1 / omega_guess)

    def residual(x: np.ndarray) -> np.ndarray:
        model = _simulate_pendulum(t, x[0], x[1], gain, x[2], x[3], step) + x[4]
        r = model - y
        return np.where(np.isfinite(r), r, 1.0)

    lower = [1e-6, 0.0, -math.pi, -50.0, -0.5]
    upper = [100.0, 100.0, math.pi, 50.0, 0.5]
    x0 = np.clip(x0, lower, upper)
    x0[1] = max(x0[1], 1e-6)
    res = least_squares(residual, x0, bounds=(lower, upper), x_scale='jac', method='trf',
                        xtol=1e-12, ftol=1e-12)
    dof = max(t.size - res.x.size, 1)
    sigma2 = float(np.sum(res.fun ** 2) / dof)
    try:
        cov = np.linalg.inv(res.jac.T @ res.jac) * sigma2
        std = np.sqrt(np.abs(np.diag(cov)))
    except np.linalg.LinAlgError:
        std = np.full(res.x.size, np.nan)
    return FreeOscillationFit(float(res.x[0]), float(res.x[1]), float(res.x[2]),
                              float(res.x[3]), float(res.x[4]), math.sqrt(sigma2),
                              float(std[0]), float(std[1]), int(t.size), float(t[-1]))


def release_index(theta_a: np.ndarray, theta_p: np.ndarray,
                  threshold_rad: float = math.radians(3.0)) -> int | None:
    """First sample at which the released pendulum has left the clamp (|theta_p - theta_a|
    above the threshold), or None.  Falling from 30 deg it needs about 0.1 s to get there, so
    data before the release should end some tenths of a second earlier."""
    gap = np.abs(np.asarray(theta_p, dtype=float) - np.asarray(theta_a, dtype=float))
    idx = np.flatnonzero(gap > threshold_rad)
    return int(idx[0]) if idx.size else None


# ---------------------------------------------------------------------------------------------
# Eq 7.6: series stiffness
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class StiffnessFit:
    stiffness_nm_per_rad: float
    offset_rad: float  # deflection at zero gravity torque (compensated)
    stiffness_std_nm_per_rad: float  # standard error of the regression
    holds_used: int
    holds_total: int


def stiffness_from_holds(theta_a: np.ndarray, theta_p: np.ndarray, mass_moment_kg_m: float, *,
                         gravity_m_per_s2: float = G,
                         min_angle_rad: float = math.radians(10.0)) -> StiffnessFit:
    """k_s by Eq 7.6 from per-hold mean actuator and pendulum angles (linear regression of the
    deflection on tau_g, holds with |theta_p| above ``min_angle_rad``)."""
    ta = np.asarray(theta_a, dtype=float)
    tp = np.asarray(theta_p, dtype=float)
    use = np.isfinite(ta) & np.isfinite(tp) & (np.abs(tp) > min_angle_rad)
    n = int(np.count_nonzero(use))
    if n < 3:
        raise IdentificationError(f'Eq 7.6 needs at least 3 holds above '
                                  f'{math.degrees(min_angle_rad):.0f} deg, got {n}')
    tau_g = mass_moment_kg_m * gravity_m_per_s2 * np.sin(tp[use])
    deflection = ta[use] - tp[use]
    a = np.column_stack([tau_g, np.ones(n)])
    coef, *_ = np.linalg.lstsq(a, deflection, rcond=None)
    slope, offset = float(coef[0]), float(coef[1])
    if not slope > 0:
        raise IdentificationError('Eq 7.6: the deflection does not grow with the gravity '
                                  'torque (no spring, or no motion?)')
    resid = deflection - a @ coef
    s2 = float(np.sum(resid ** 2) / max(n - 2, 1))
    var_slope = s2 / float(np.sum((tau_g - tau_g.mean()) ** 2))
    k = 1.0 / slope
    return StiffnessFit(k, offset, k * k * math.sqrt(var_slope), n, int(ta.size))


# ---------------------------------------------------------------------------------------------
# Eq 7.3 / 7.5: friction
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class FrictionFit:
    friction: FrictionParams
    residual_rms_nm: float
    samples: int
    velocity_range_rad_per_s: tuple[float, float]
    bins: dict[str, list[float]] = field(default_factory=dict)  # binned data, for plots


def friction_samples(t_s: np.ndarray, theta_a: np.ndarray, tau_a: np.ndarray,
                     inertia_kg_m2: float, coupling_torque_nm: np.ndarray | None = None, *,
                     window_s: float = 0.1) -> tuple[np.ndarray, np.ndarray]:
    """(velocity, friction torque) per sample by inverse dynamics,
    tau_fr = tau_a - I_a theta_a'' - tau_c (Eq 7.5)."""
    t = np.asarray(t_s, dtype=float)
    th = np.asarray(theta_a, dtype=float)
    if t.size < 10:
        raise IdentificationError('friction: too few samples')
    dt = float(np.median(np.diff(t)))
    win = max(5, int(round(window_s / dt)) | 1)
    if win >= t.size:
        raise IdentificationError('friction: the run is shorter than the filter window')
    vel = savgol_filter(th, win, 3, deriv=1, delta=dt)
    acc = savgol_filter(th, win, 3, deriv=2, delta=dt)
    tau = np.asarray(tau_a, dtype=float) - inertia_kg_m2 * acc
    if coupling_torque_nm is not None:
        tau = tau - np.asarray(coupling_torque_nm, dtype=float)
    return vel, tau


def _bin(v: np.ndarray, tau: np.ndarray, edges: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    which = np.digitize(v, edges) - 1
    vb, tb = [], []
    for b in range(edges.size - 1):
        sel = which == b
        if np.count_nonzero(sel) >= 5:
            vb.append(float(np.median(v[sel])))
            tb.append(float(np.median(tau[sel])))
    return np.array(vb), np.array(tb)


def fit_friction(velocity: np.ndarray, friction_torque_nm: np.ndarray, *,
                 min_speed_rad_per_s: float = 0.05, bins: int = 120) -> FrictionFit:
    """Eq 7.3 fitted to inverse-dynamics data, all five coefficients bounded to >= 0 (Eq 7.4)
    and the decay rates to <= 1 / ``min_speed_rad_per_s``.

    Samples below ``min_speed_rad_per_s`` are left out (stick-slip: the velocity is not the
    one the friction sees).  The data are binned by velocity (median per bin) so that the slow
    and the fast parts of a ramp weigh alike and outliers do not.
    """
    v = np.asarray(velocity, dtype=float)
    tau = np.asarray(friction_torque_nm, dtype=float)
    ok = np.isfinite(v) & np.isfinite(tau) & (np.abs(v) >= min_speed_rad_per_s)
    v, tau = v[ok], tau[ok]
    if v.size < 50:
        raise IdentificationError('friction: fewer than 50 samples above '
                                  f'{min_speed_rad_per_s} rad/s')
    vmax = float(np.max(np.abs(v)))
    edges = np.linspace(-vmax, vmax, 2 * bins + 1)
    vb, tb = _bin(v, tau, edges)
    vb_ok = np.abs(vb) >= min_speed_rad_per_s
    vb, tb = vb[vb_ok], tb[vb_ok]
    if vb.size < 6:
        raise IdentificationError('friction: the velocity range is too narrow for Eq 7.3')
    speed, sign = np.abs(vb), np.sign(vb)

    def model(x: np.ndarray, s: np.ndarray) -> np.ndarray:
        return x[0] + x[1] * np.exp(-x[3] * s) + x[2] * (1.0 - np.exp(-x[4] * s))

    def residual(x: np.ndarray) -> np.ndarray:
        return model(x, speed) * sign - tb

    mag = np.abs(tb)
    slow = mag[speed <= np.quantile(speed, 0.1)]
    x0 = np.array([0.1 * float(np.median(slow)), 0.9 * float(np.median(slow)),
                   max(float(np.max(mag)) - float(np.median(slow)), 0.1), 1.0, 1.0])
    # Bounds: every coefficient >= 0 (passivity, Eq 7.4); the decay rates beta_1, beta_2 at most
    # 1 / min_speed, so neither exponential can do all its work below the slowest measured speed,
    # where no data constrain it (unbounded, a fit may put a large alpha_1 with a huge beta_1
    # there: invisible in the data, but a large compensation torque near standstill).
    beta_max = 1.0 / min_speed_rad_per_s
    upper = np.array([np.inf, np.inf, np.inf, beta_max, beta_max])
    x0[3:] = np.minimum(x0[3:], 0.5 * beta_max)
    best: Any = None  # scipy's OptimizeResult of the lowest cost
    for scale in (1.0, 0.3, 1.9):  # a few starts: Eq 7.3 has flat directions on short ranges
        start = x0.copy()
        start[3:] = np.minimum(start[3:] * scale, 0.99 * beta_max)
        res = least_squares(residual, start, bounds=(np.zeros(5), upper),
                            method='trf', x_scale='jac', xtol=1e-12, ftol=1e-12, max_nfev=5000)
        if best is None or res.cost < best.cost:
            best = res
    x = best.x
    fr = FrictionParams(coulomb_nm=float(x[0]), breakaway_nm=float(x[1]), viscous_nm=float(x[2]),
                        breakaway_decay_s_per_rad=float(x[3]),
                        viscous_rate_s_per_rad=float(x[4]))
    fr.validate('friction')
    rms = float(np.sqrt(np.mean((friction_torque(v, fr) - tau) ** 2)))
    return FrictionFit(fr, rms, int(v.size), (float(np.min(np.abs(v))), vmax),
                       {'velocity_rad_per_s': vb.tolist(), 'friction_nm': tb.tolist()})


# ---------------------------------------------------------------------------------------------
# the parameter file
# ---------------------------------------------------------------------------------------------
def write_params_file(out_path: str | Path, identified: dict[str, Any], *,
                      base: str | Path | None = None, sources: list[str] | None = None) -> Path:
    """Write a parameter file with the schema of ``config/params/test_bench.yaml``.

    ``identified`` maps dotted keys (``load.mass_moment_kg_m``, ``load.inertia_kg_m2``,
    ``load.damping_nm_s_per_rad``, ``actuator.stiffness_nm_per_rad``,
    ``actuator.friction.coulomb_nm`` ...) to values; everything else comes from ``base``
    (default: the test bench file).  The result is validated by loading it with
    :func:`~csea_ros.model.params.load_system_params`.
    """
    from ..paths import config_dir
    base_path = Path(base) if base is not None else config_dir() / 'params' / 'test_bench.yaml'
    doc = copy.deepcopy(load_yaml(base_path)) or {}
    for key, value in identified.items():
        node = doc
        parts = key.split('.')
        for part in parts[:-1]:
            node = node.setdefault(part, {})
        node[parts[-1]] = float(value)
    out = Path(out_path)
    out.parent.mkdir(parents=True, exist_ok=True)
    stamp = _dt.datetime.now(_dt.UTC).strftime('%Y-%m-%d %H:%M UTC')
    lines = [f'# Identified by csea-analyze identify (thesis section 7.3) on {stamp}.',
             f'# Base: {base_path.name}; identified keys: {", ".join(sorted(identified))}.']
    lines += [f'# Source run: {s}' for s in sources or []]
    text = '\n'.join(lines) + '\n' + yaml.safe_dump(doc, sort_keys=False)
    tmp = out.with_suffix(out.suffix + '.tmp')
    tmp.write_text(text, encoding='utf-8')
    try:
        load_system_params(tmp)  # raises ParameterError if the result is not a valid set
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    tmp.replace(out)
    return out


def friction_keys(fr: FrictionParams) -> dict[str, float]:
    """Dotted parameter-file keys of a friction fit."""
    return {f'actuator.friction.{k}': v for k, v in asdict(fr).items()}


# ---------------------------------------------------------------------------------------------
# the three experiments, from run columns (names of csea_ros.model.simulation.LOG_COLUMNS)
# ---------------------------------------------------------------------------------------------
EXPERIMENTS = ('pendulum', 'stiffness', 'friction')


def _col(cols: Any, name: str) -> np.ndarray:
    if name not in cols:
        raise IdentificationError(f'the run has no {name!r} data')
    return np.asarray(cols[name], dtype=float)


def identify_pendulum(cols: Any, *, gravity_m_per_s2: float = G,
                      settle_before_release_s: float = 0.5) -> dict[str, Any]:
    """Eq 7.1 from the clamped holds and Eq 7.2 from the free oscillation after the release,
    from one ``identify_pendulum`` run.  The reaction torque of the fixture (the load cell) is
    the ``spring_torque`` column (the coupling torque on the leg)."""
    t = _col(cols, 't_s')
    th_a = _col(cols, 'actuator_angle_measured')
    th_p = _col(cols, 'knee_angle_measured')
    rel = release_index(th_a, th_p)
    if rel is None:
        raise IdentificationError('no release found: the pendulum never left the clamp '
                                  '(is this an identify_pendulum run?)')
    dt = float(np.median(np.diff(t)))
    cut = max(rel - int(round(settle_before_release_s / dt)), 0)
    holds = find_holds(t[:cut], _col(cols, 'knee_angle_d')[:cut])
    if not holds:
        raise IdentificationError('no static hold before the release')
    means = hold_means(holds, th_p, _col(cols, 'spring_torque'))
    mm = mass_moment_from_holds(means[:, 0], means[:, 1], gravity_m_per_s2=gravity_m_per_s2)
    idx = sample_instants(th_p)
    idx = idx[idx > rel]
    if idx.size < 20:
        raise IdentificationError('too little free oscillation after the release')
    fo = fit_free_oscillation(t[idx], th_p[idx], mm.mass_moment_kg_m,
                              gravity_m_per_s2=gravity_m_per_s2)
    return {'experiment': 'pendulum', 'release_s': float(t[rel]), 'mass_moment': mm,
            'free_oscillation': fo,
            'keys': {'load.mass_moment_kg_m': mm.mass_moment_kg_m,
                     'load.inertia_kg_m2': fo.inertia_kg_m2,
                     'load.damping_nm_s_per_rad': fo.damping_nm_s_per_rad}}


def identify_stiffness(cols: Any, mass_moment_kg_m: float, *, gravity_m_per_s2: float = G,
                       min_angle_rad: float = math.radians(10.0)) -> dict[str, Any]:
    """Eq 7.6 from the holds of an ``identify_stiffness`` run (encoder and IMU angles)."""
    t = _col(cols, 't_s')
    holds = find_holds(t, _col(cols, 'knee_angle_d'))
    if not holds:
        raise IdentificationError('no static hold in the run')
    means = hold_means(holds, _col(cols, 'actuator_angle_measured'),
                       _col(cols, 'knee_angle_measured'))
    fit = stiffness_from_holds(means[:, 0], means[:, 1], mass_moment_kg_m,
                               gravity_m_per_s2=gravity_m_per_s2, min_angle_rad=min_angle_rad)
    return {'experiment': 'stiffness', 'stiffness': fit, 'mass_moment_kg_m': mass_moment_kg_m,
            'holds': [(h.t_start_s, h.t_stop_s, h.level_rad) for h in holds],
            'keys': {'actuator.stiffness_nm_per_rad': fit.stiffness_nm_per_rad}}


def identify_friction(cols: Any, inertia_kg_m2: float, *, stiffness_nm_per_rad: float = 0.0,
                      min_speed_rad_per_s: float = 0.05) -> dict[str, Any]:
    """Eq 7.3 by inverse dynamics (Eq 7.5) from an ``identify_friction`` run (detached: no
    coupling torque) or, with ``stiffness_nm_per_rad`` > 0, from a run with the pendulum on the
    spring (coupling torque k_s (theta_a - theta_p) from the measured angles)."""
    t = _col(cols, 't_s')
    th_a = _col(cols, 'actuator_angle_measured')
    coupling = None
    if stiffness_nm_per_rad > 0:
        coupling = stiffness_nm_per_rad * (th_a - _col(cols, 'knee_angle_measured'))
    v, tau = friction_samples(t, th_a, _col(cols, 'torque_command'), inertia_kg_m2, coupling)
    fit = fit_friction(v, tau, min_speed_rad_per_s=min_speed_rad_per_s)
    return {'experiment': 'friction', 'friction': fit, 'keys': friction_keys(fit.friction)}


def result_to_json(result: dict[str, Any]) -> dict[str, Any]:
    """A JSON-serialisable copy of an ``identify_*`` result."""
    def conv(v: Any) -> Any:
        if hasattr(v, '__dataclass_fields__'):
            return {k: conv(x) for k, x in asdict(v).items()}
        if isinstance(v, dict):
            return {k: conv(x) for k, x in v.items()}
        if isinstance(v, (list, tuple)):
            return [conv(x) for x in v]
        if isinstance(v, np.generic):
            return v.item()
        return v
    return conv(result)
