"""Series and parallel stiffness without actuator inertia (Eq 4.4-4.7, Table 4.3).

With I_a = 0 the actuator angle follows from the spring, theta_a = theta_ext + tau_ext / k_s
(Eq 4.5), and the actuator power is (Eq 4.7)

    P_a = [k_s (theta_a - theta_ext) + k_p (theta_a - theta_a,0)] (theta_ext' + tau_ext' / k_s).

Why the solver finds the global optimum (the thesis's fmincon finds local ones):

* with the compliance u = 1 / k_s fixed, P_a is affine in (k_p, c) with c = k_p theta_a,0, and the
  thesis's bounds k_p >= 0, -2 pi < theta_a,0 < 2 pi are the convex cone |c| <= 2 pi k_p.  E_gc
  (integral of |affine|), E_gc,+ (integral of max(affine, 0)) and P_max (max of affines) are
  therefore convex there and one linear programme (HiGHS) gives the exact optimum per k_s;
* the remaining one-dimensional search over k_s is a dense logarithmic grid refined by a bounded
  scalar search around the best grid point;
* for the SEA alone (k_p = 0) all three objectives are convex in u itself, so the bounded search
  over u is exact;
* E_gc,rec does not depend on any parameter: over a periodic cycle the springs return what they
  store, so E_gc,rec = integral tau_ext theta_ext' dt (the knee's net work) for every
  (k_s, k_p, theta_a,0).  The thesis's -7.79e7 J/kg is an artefact of its numerical derivatives;
* E_gc,- is concave in (k_p, c), so its minimum lies on a vertex of the search box, and it is
  unbounded below (k_p -> infinity or k_s -> 0): we report the value on the box's edge and say so.
Everything is per kg of body mass (torque per kg), as in Table 4.3.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..model.reference import actuator_trajectory
from .gait_input import CycleSamples
from .objectives import objectives

THETA0_BOUND_RAD = 2.0 * math.pi  # Table 4.3: -2 pi < theta_a,0 < 2 pi


@dataclass(frozen=True)
class NoInertiaBounds:
    """Search box (per kg).  The thesis bounds k_s, k_p > 0 only; an upper bound is needed for the
    objectives that are unbounded below, and tells the report where the edge is."""

    stiffness_min_nm_per_kg_rad: float = 1e-2
    stiffness_max_nm_per_kg_rad: float = 1e4
    parallel_max_nm_per_kg_rad: float = 1e4
    grid_points: int = 61

    def grid(self) -> np.ndarray:
        return np.geomspace(self.stiffness_min_nm_per_kg_rad, self.stiffness_max_nm_per_kg_rad,
                            self.grid_points)


def power_no_inertia(c: CycleSamples, stiffness: float | np.ndarray,
                     parallel: float | np.ndarray = 0.0,
                     offset_rad: float | np.ndarray = 0.0) -> np.ndarray:
    """P_a of Eq 4.7; the parameters broadcast against the samples (append an axis)."""
    k_s = np.asarray(stiffness, dtype=float)[..., None]
    theta_a = actuator_trajectory(c.knee[0], c.torque[0], k_s)
    velocity_a = actuator_trajectory(c.knee[1], c.torque[1], k_s)  # Eq 4.6
    torque = k_s * (theta_a - c.knee[0]) + np.asarray(parallel, dtype=float)[..., None] * (
        theta_a - np.asarray(offset_rad, dtype=float)[..., None])
    return torque * velocity_a


def _lp_fixed_compliance(c: CycleSamples, compliance: float, objective: str,
                         parallel_max: float, parallel: bool) -> tuple[float, float, float]:
    """(value, k_p, c = k_p theta_a,0) minimising ``objective`` at fixed u = 1 / k_s."""
    from scipy.optimize import linprog
    from scipy.sparse import csr_matrix, hstack, identity, vstack

    th, dth = c.knee[0], c.knee[1]
    tau, dtau = c.torque[0], c.torque[1]
    v = dth + compliance * dtau
    theta_a = th + compliance * tau
    a = tau * v  # P = a + k_p b - c v
    b = theta_a * v
    n = a.size
    dt = c.dt_s
    if not parallel:
        p = a
        val = objectives(p, dt)[objective]
        return float(val), 0.0, 0.0
    cols = csr_matrix(np.column_stack([b, -v]))  # coefficients of (k_p, c) in P
    cone = csr_matrix(np.array([[-THETA0_BOUND_RAD, 1.0], [-THETA0_BOUND_RAD, -1.0]]))
    bounds = [(0.0, parallel_max), (None, None)]
    if objective == 'P_max':
        # min z subject to P_i <= z
        a_ub = vstack([hstack([cols, csr_matrix(-np.ones((n, 1)))]),
                       hstack([cone, csr_matrix((2, 1))])]).tocsr()
        b_ub = np.concatenate([-a, [0.0, 0.0]])
        cost = np.array([0.0, 0.0, 1.0])
        res = linprog(cost, A_ub=a_ub, b_ub=b_ub, bounds=bounds + [(None, None)],
                      method='highs')
        if not res.success:
            raise RuntimeError(f'LP failed: {res.message}')
        return float(res.x[2]), float(res.x[0]), float(res.x[1])
    eye = -identity(n, format='csr')
    rows = [hstack([cols, eye])]
    rhs = [-a]
    if objective == 'E_gc':
        rows.append(hstack([-cols, eye]))
        rhs.append(a)
    elif objective != 'E_gc_pos':
        raise ValueError(f'no LP for {objective}')
    rows.append(hstack([cone, csr_matrix((2, n))]))
    rhs.append(np.zeros(2))
    cost = np.concatenate([[0.0, 0.0], np.full(n, dt)])
    res = linprog(cost, A_ub=vstack(rows).tocsr(), b_ub=np.concatenate(rhs),
                  bounds=bounds + [(0.0, None)] * n, method='highs')
    if not res.success:
        raise RuntimeError(f'LP failed: {res.message}')
    return float(res.fun), float(res.x[0]), float(res.x[1])


@dataclass(frozen=True)
class NoInertiaOptimum:
    objective: str
    value: float  # J/kg or W/kg
    stiffness_nm_per_kg_rad: float | None  # None: any value (E_gc,rec)
    parallel_nm_per_kg_rad: float | None
    offset_rad: float | None  # None where k_p = 0 (theta_a,0 has no effect)
    on_edge: list[str]
    note: str = ''

    def to_dict(self) -> dict:
        return {'objective': self.objective, 'value': self.value,
                'k_s_nm_per_kg_rad': self.stiffness_nm_per_kg_rad,
                'k_p_nm_per_kg_rad': self.parallel_nm_per_kg_rad,
                'theta_a0_rad': self.offset_rad, 'on_edge': self.on_edge, 'note': self.note}


def _search(c: CycleSamples, objective: str, bounds: NoInertiaBounds, parallel: bool
            ) -> tuple[float, float, float, float]:
    """(value, k_s, k_p, c) of the convex objectives: grid over log k_s, then refinement."""
    from scipy.optimize import minimize_scalar

    grid = bounds.grid()
    log_grid = np.log(grid)

    def f(log_k: float) -> tuple[float, float, float]:
        return _lp_fixed_compliance(c, math.exp(-log_k), objective,
                                    bounds.parallel_max_nm_per_kg_rad, parallel)

    values = [f(lk) for lk in log_grid]
    best = int(np.argmin([v[0] for v in values]))
    lo = log_grid[max(best - 1, 0)]
    hi = log_grid[min(best + 1, grid.size - 1)]
    res = minimize_scalar(lambda lk: f(lk)[0], bounds=(lo, hi), method='bounded',
                          options={'xatol': 1e-6})
    candidates = [(values[best], log_grid[best]), (f(float(res.x)), float(res.x))]
    (val, kp, cc), lk = min(candidates, key=lambda vc: vc[0][0])
    return val, math.exp(lk), kp, cc


def _edges(k_s: float | None, k_p: float | None, offset: float | None,
           bounds: NoInertiaBounds) -> list[str]:
    out = []
    if k_s is not None:
        if k_s <= bounds.stiffness_min_nm_per_kg_rad * (1 + 1e-6):
            out.append('k_s at its lower bound')
        if k_s >= bounds.stiffness_max_nm_per_kg_rad * (1 - 1e-6):
            out.append('k_s at its upper bound')
    if k_p is not None and k_p >= bounds.parallel_max_nm_per_kg_rad * (1 - 1e-6):
        out.append('k_p at its upper bound')
    if offset is not None and abs(offset) >= THETA0_BOUND_RAD * (1 - 1e-6):
        out.append('theta_a,0 at +-2 pi')
    return out


def optimise_no_inertia(c: CycleSamples, bounds: NoInertiaBounds | None = None,
                        parallel: bool = True) -> dict[str, NoInertiaOptimum]:
    """Table 4.3 for ``c`` (sampled with the torque per kg): every objective's optimum.

    ``parallel=False`` restricts the search to the SEA (k_p = 0).
    """
    b = bounds or NoInertiaBounds()
    out: dict[str, NoInertiaOptimum] = {}
    for name in ('E_gc', 'E_gc_pos', 'P_max'):
        val, k_s, k_p, cc = _search(c, name, b, parallel)
        offset = cc / k_p if parallel and k_p > 1e-9 else None
        kp_out = k_p if parallel else None
        out[name] = NoInertiaOptimum(name, val, k_s, kp_out, offset,
                                     _edges(k_s, kp_out, offset, b))
    net = float(objectives(c.torque[0] * c.knee[1], c.dt_s)['E_gc_rec'])
    out['E_gc_rec'] = NoInertiaOptimum(
        'E_gc_rec', net, None, None, None, [],
        'independent of k_s, k_p and theta_a,0: the knee\'s net work over a periodic cycle')
    # E_gc,- is concave in (k_p, c) for fixed k_s: its minimum is on a vertex of the box.
    grid = b.grid()
    kp_max = b.parallel_max_nm_per_kg_rad if parallel else 0.0
    vertices = [(0.0, 0.0)] + ([(kp_max, THETA0_BOUND_RAD), (kp_max, -THETA0_BOUND_RAD)]
                               if parallel else [])
    best = (math.inf, 0.0, 0.0, 0.0)
    for k_p, off in vertices:
        vals = objectives(power_no_inertia(c, grid, k_p, off), c.dt_s)['E_gc_neg']
        i = int(np.argmin(vals))
        if vals[i] < best[0]:
            best = (float(vals[i]), float(grid[i]), k_p, off)
    val, k_s, k_p, off = best
    kp_out = k_p if parallel else None
    off_out = off if parallel and k_p > 0 else None
    out['E_gc_neg'] = NoInertiaOptimum(
        'E_gc_neg', val, k_s, kp_out, off_out, _edges(k_s, kp_out, off_out, b),
        'unbounded below (k_p -> infinity or k_s -> 0): the value depends on the search box')
    return {k: out[k] for k in ('E_gc', 'E_gc_rec', 'E_gc_pos', 'E_gc_neg', 'P_max')}
