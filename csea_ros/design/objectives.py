"""The objective functions of Table 4.2 over one gait cycle, vectorised over parameter grids.

For a power P(t) sampled at n equidistant instants of one periodic cycle (rectangle rule, which is
exact for the trigonometric polynomials of the Fourier model up to degree n - 1):

* ``E_gc``     = integral |P| dt  (no recuperation; Table 4.2's first row, whose formula omits the
  absolute value although its description and Table 4.4's figures imply it);
* ``E_gc,rec`` = integral P dt    (with recuperation);
* ``E_gc,+``   = integral max(P, 0) dt;  ``E_gc,-`` = integral min(P, 0) dt;
* ``P_max``    = max P.

Identities used in the study and its tests: E_gc = E_+ - E_-, E_rec = E_+ + E_-, and for the
mechanical models of a periodic cycle E_rec is the knee's own net work integral tau theta' dt,
independent of every actuator parameter (the springs and the inertia are conservative).
"""
from __future__ import annotations

import numpy as np

NAMES = ('E_gc', 'E_gc_rec', 'E_gc_pos', 'E_gc_neg', 'P_max')
LABELS = {'E_gc': 'min(E_gc)', 'E_gc_rec': 'min(E_gc,rec)', 'E_gc_pos': 'min(E_gc,+)',
          'E_gc_neg': 'min(E_gc,-)', 'P_max': 'min(P_max)'}
UNITS = {'E_gc': 'J', 'E_gc_rec': 'J', 'E_gc_pos': 'J', 'E_gc_neg': 'J', 'P_max': 'W'}


def objectives(power_w: np.ndarray, dt_s: float) -> dict[str, np.ndarray]:
    """Every objective of Table 4.2 along the last axis of ``power_w``."""
    p = np.asarray(power_w, dtype=float)
    pos = np.maximum(p, 0.0).sum(axis=-1) * dt_s
    neg = np.minimum(p, 0.0).sum(axis=-1) * dt_s
    return {'E_gc': pos - neg, 'E_gc_rec': pos + neg, 'E_gc_pos': pos, 'E_gc_neg': neg,
            'P_max': p.max(axis=-1)}
