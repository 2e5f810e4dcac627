"""The simulated person: a gait with a cadence of its own, and the session plan it walks.

The person's phase phi_p(t) is a :class:`~csea_ros.gait.phase_profile.CadenceProfile` built from
the scenario's session events (start walking, change of cycle period, stop), with the same
ramps the reference uses; the plant's gait load is the gait data's knee torque at the person's
phase scaled by the person's mass (section 4.1), the ground contact and the vertical force are
the data's ground reaction at that phase.  So the load follows the person, not the controller:
a reference that falls behind meets a leg that is already elsewhere.  Pure numpy, no ROS.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..model.gait import GaitModel
from ..model.params import ParameterError
from .phase_profile import CadenceProfile

G = 9.81
ACTIONS = ('walk', 'cadence', 'stop')
MIN_PERIOD_S, MAX_PERIOD_S = 1.0, 3.0  # Table 5.1: cycle time down to 1 s; the bench's 3 s


@dataclass(frozen=True)
class SessionEvent:
    """At ``t_s`` the person starts walking (``walk``, at ``cycle_period_s``), changes its
    cycle period (``cadence``) or stops at its next heel strike (``stop``)."""

    t_s: float
    action: str
    cycle_period_s: float = 0.0

    def validate(self, key: str) -> None:
        if self.action not in ACTIONS:
            raise ParameterError(f'{key}.action: one of {", ".join(ACTIONS)}, got '
                                 f'{self.action!r}')
        if not (math.isfinite(self.t_s) and self.t_s >= 0):
            raise ParameterError(f'{key}.t_s: must be >= 0')
        if self.action != 'stop' and not (MIN_PERIOD_S <= self.cycle_period_s <= MAX_PERIOD_S):
            raise ParameterError(f'{key}.cycle_period_s: must lie in [{MIN_PERIOD_S}, '
                                 f'{MAX_PERIOD_S}] s, got {self.cycle_period_s!r}')


@dataclass(frozen=True)
class SessionPlan:
    """The scenario's ``session`` section: what the person does, and whether the reference
    follows the person (the estimator) or only the commanded cycle period."""

    events: tuple[SessionEvent, ...] = ()
    subject_mass_kg: float = 75.0  # the person's own mass (the reference has its own)
    transition_cycles: float = 1.0  # a change of cadence takes this many cycles
    follow_person: bool = True

    def validate(self) -> SessionPlan:
        walking = False
        last = -1.0
        for i, e in enumerate(self.events):
            key = f'session.events[{i}]'
            e.validate(key)
            if e.t_s <= last:
                raise ParameterError(f'{key}.t_s: events must be in time order')
            last = e.t_s
            if e.action == 'walk' and walking:
                raise ParameterError(f'{key}: walk while walking (stop first)')
            if e.action in ('cadence', 'stop') and not walking:
                raise ParameterError(f'{key}: {e.action} while standing')
            walking = e.action != 'stop' and (walking or e.action == 'walk')
        if not (math.isfinite(self.subject_mass_kg) and 20 <= self.subject_mass_kg <= 200):
            raise ParameterError('session.subject_mass_kg: must lie in [20, 200] kg')
        if not (math.isfinite(self.transition_cycles) and 0.2 <= self.transition_cycles <= 5):
            raise ParameterError('session.transition_cycles: must lie in [0.2, 5]')
        return self

    def profile(self) -> CadenceProfile:
        """The person's phase: standing at 0 until the first walk."""
        prof = CadenceProfile(0.0, 0.0)
        for e in self.events:
            if e.action == 'walk':
                prof.start(e.t_s, 1.0 / e.cycle_period_s)
            elif e.action == 'cadence':
                prof.change(e.t_s, 1.0 / e.cycle_period_s,
                            self.transition_cycles * e.cycle_period_s)
            else:
                prof.stop(e.t_s)
        return prof


def session_from_mapping(doc: object) -> SessionPlan:
    """The scenario's ``session`` section, validated (unknown keys named)."""
    if not isinstance(doc, dict):
        raise ParameterError('session: expected a mapping')
    extra = sorted(set(doc) - {'events', 'subject_mass_kg', 'transition_cycles', 'follow_person'})
    if extra:
        raise ParameterError(f'unknown key(s) {", ".join("session." + k for k in extra)}')
    events = []
    for i, e in enumerate(doc.get('events') or []):
        if not isinstance(e, dict) or set(e) - {'t_s', 'action', 'cycle_period_s'}:
            raise ParameterError(f'session.events[{i}]: expected t_s, action, cycle_period_s')
        try:
            events.append(SessionEvent(float(e['t_s']), str(e['action']),
                                       float(e.get('cycle_period_s', 0.0))))
        except (KeyError, TypeError, ValueError):
            raise ParameterError(f'session.events[{i}]: t_s and action are required, '
                                 'numbers where numbers belong') from None
    follow = doc.get('follow_person', True)
    if not isinstance(follow, bool):
        raise ParameterError('session.follow_person: expected true/false')
    try:
        mass = float(doc.get('subject_mass_kg', 75.0))
        cycles = float(doc.get('transition_cycles', 1.0))
    except (TypeError, ValueError):
        raise ParameterError('session: subject_mass_kg and transition_cycles are numbers') \
            from None
    return SessionPlan(tuple(events), mass, cycles, follow).validate()


def session_to_mapping(plan: SessionPlan) -> dict:
    return {'events': [{'t_s': e.t_s, 'action': e.action, 'cycle_period_s': e.cycle_period_s}
                       for e in plan.events],
            'subject_mass_kg': plan.subject_mass_kg, 'transition_cycles': plan.transition_cycles,
            'follow_person': plan.follow_person}


class SimulatedPerson:
    """Gait load, contact and knee kinematics of a person walking its own cadence profile."""

    def __init__(self, gait: GaitModel, subject_mass_kg: float, profile: CadenceProfile) -> None:
        self.gait = gait
        self.mass = subject_mass_kg
        self.profile = profile

    def phase(self, t_s: np.ndarray) -> np.ndarray:
        return self.profile.evaluate(t_s)[0]

    def load_torque(self, t_s: np.ndarray) -> np.ndarray:
        """tau_ext(t) = m tau_per_kg(100 phi_p) (N m, flexor positive)."""
        x = 100.0 * self.phase(t_s)
        return self.mass * self.gait.torque_per_kg.derivatives(x, 0)[0]

    def vertical_force_n(self, t_s: np.ndarray) -> np.ndarray:
        x = 100.0 * self.phase(t_s)
        return self.mass * np.interp(np.mod(x, 100.0), self.gait.grf_percent,
                                     self.gait.grf_n_per_kg, period=100.0)

    def contact(self, t_s: np.ndarray) -> np.ndarray:
        return self.vertical_force_n(t_s) > self.gait.contact_threshold_n_per_kg * self.mass

    def knee(self, t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The person's knee angle and rate (rad, rad/s): the data's angle at its phase."""
        phi, dphi, _ = self.profile.evaluate(t_s)
        d = self.gait.angle.derivatives(100.0 * phi, 1)
        return d[0], d[1] * 100.0 * dphi

    def heel_strikes(self, t_s: np.ndarray) -> np.ndarray:
        """True heel-strike times on the grid t_s: where phi_p crosses an integer while
        walking (the first sample at or after the crossing, interpolated)."""
        phi = self.phase(t_s)
        n = np.floor(phi + 1e-9)
        idx = np.flatnonzero(np.diff(n) > 0) + 1
        out = []
        for i in idx:
            p0, p1 = phi[i - 1], phi[i]
            frac = (n[i] - p0) / (p1 - p0) if p1 > p0 else 1.0
            out.append(t_s[i - 1] + frac * (t_s[i] - t_s[i - 1]))
        return np.asarray(out)
