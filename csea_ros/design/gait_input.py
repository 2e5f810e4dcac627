"""Gait input of the design study: the shipped Fourier model, a gait CSV or a recorded MCAP run.

Every source becomes a :class:`~csea_ros.model.gait.GaitModel` (the 8th-order Fourier series of
section 4.1), so the study differentiates analytically and integrates one exactly periodic cycle.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..model.gait import GaitModel, GaitSamples, fit_gait_model, load_gait_model, read_mean_csv
from ..paths import gait_model_path


class GaitInputError(ValueError):
    """A gait source that cannot be used (the CLI exits with status 2)."""


@dataclass(frozen=True)
class DesignGait:
    """A gait for the study: its Fourier model and where it came from."""

    name: str
    model: GaitModel
    source: str
    cycle_period_s: float | None = None  # measured (MCAP); None: the caller's t_gc
    subject_mass_kg: float | None = None  # the recorded subject's mass (MCAP)
    cycles_averaged: int | None = None


@dataclass(frozen=True)
class CycleSamples:
    """One gait cycle sampled at ``n`` equidistant instants (the last one excluded: periodic).

    ``knee`` and ``torque`` hold the value and the first two time derivatives (rad, rad/s,
    rad/s^2; N m, N m/s, N m/s^2), analytic from the Fourier series (section 4.1).
    """

    t_s: np.ndarray
    dt_s: float
    knee: np.ndarray  # (3, n)
    torque: np.ndarray  # (3, n)

    @property
    def progress(self) -> np.ndarray:
        return self.t_s / (self.dt_s * self.t_s.size)


def _check_positive(name: str, value: float) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
            or value <= 0:
        raise GaitInputError(f'{name} must be a finite number > 0, got {value!r}')


def sample_cycle(model: GaitModel, cycle_period_s: float, body_mass_kg: float,
                 samples: int = 1000) -> CycleSamples:
    """Knee angle and torque (scaled by m_h, section 4.1) over one cycle of t_gc."""
    _check_positive('cycle_period_s', cycle_period_s)
    _check_positive('body_mass_kg', body_mass_kg)
    if samples < 32:
        raise GaitInputError(f'samples per cycle must be >= 32, got {samples}')
    t = np.arange(samples) * (cycle_period_s / samples)
    knee = model.angle_derivatives(t, cycle_period_s, 2)
    torque = model.torque_derivatives(t, cycle_period_s, body_mass_kg, 2)
    return CycleSamples(t, cycle_period_s / samples, knee, torque)


def shipped_gait() -> DesignGait:
    """Fukuchi et al. 2018, 0.9 m/s treadmill walking, mean of 8 limbs (config/gait)."""
    path = gait_model_path()
    return DesignGait('fukuchi2018', load_gait_model(path),
                      'Fukuchi, Fukuchi & Duarte 2018 (PeerJ 6:e4640), treadmill 0.9 m/s, '
                      'mean of 4 subjects / 8 limbs; Fourier model config/gait/'
                      'fukuchi2018_fourier.yaml')


def gait_from_csv(path: Path) -> DesignGait:
    """A mean gait cycle in the format of ``config/gait/fukuchi2018/knee_0p9ms_mean.csv``
    (columns percent, knee_angle_deg, knee_moment_Nm_per_kg [internal, extensor positive],
    grf_vertical_N_per_kg), fitted as section 4.1 does."""
    try:
        samples = read_mean_csv(path)
        if samples.percent[0] != 0.0 or samples.percent[-1] != 100.0:
            raise ValueError(f'{path}: percent must run from 0 to 100')
        model, _, _ = fit_gait_model(samples)
    except (OSError, ValueError) as exc:
        raise GaitInputError(str(exc)) from None
    return DesignGait(Path(path).stem, model, f'gait CSV {Path(path).name}')


def _heel_strikes(t_ns: np.ndarray, contact: np.ndarray) -> np.ndarray:
    c = np.asarray(contact, dtype=bool)
    rising = np.flatnonzero(c[1:] & ~c[:-1]) + 1
    return t_ns[rising]


def gait_from_mcap(path: Path, subject_mass_kg: float, min_cycles: int = 2) -> DesignGait:
    """The mean gait cycle of a recorded run (section 4.5 / 9.2: gait recorded with the orthosis).

    Needs ``joint_states`` (joint ``knee``: position = knee angle, effort = spring torque on the
    leg = tau_ext, Eq 4.5) and ``ground_contact`` (heel strike = rising edge of ``contact``).
    Every complete cycle between two heel strikes is resampled to 0..100 % and averaged; the
    torque is divided by the subject's mass (the study scales it again, section 4.1).
    """
    _check_positive('subject mass of the recording', subject_mass_kg)
    from ..analysis.bag import (
        EmptyRunError,
        FieldPathError,
        McapFormatError,
        TopicNotFoundError,
        read_run,
    )
    try:
        run = read_run(path, topics=None)
        t_js, angle = run.joint('knee', 'position')
        _, effort = run.joint('knee', 'effort')
        t_gc, contact = run.series('ground_contact', 'contact')
    except (OSError, KeyError, McapFormatError, EmptyRunError, TopicNotFoundError,
            FieldPathError) as exc:
        raise GaitInputError(f'{path}: cannot read the gait (needs joint_states with joint '
                             f"'knee' and ground_contact): {exc}") from None
    t_js = np.asarray(t_js, dtype=np.int64)
    angle = np.asarray(angle, dtype=float)
    effort = np.asarray(effort, dtype=float)
    ok = np.isfinite(angle) & np.isfinite(effort)
    if np.count_nonzero(ok) < 100:
        raise GaitInputError(f'{path}: fewer than 100 finite knee samples in joint_states')
    t_js, angle, effort = t_js[ok], angle[ok], effort[ok]
    strikes = _heel_strikes(np.asarray(t_gc, dtype=np.int64), np.asarray(contact))
    strikes = strikes[(strikes >= t_js[0]) & (strikes <= t_js[-1])]
    if strikes.size < min_cycles + 1:
        raise GaitInputError(f'{path}: {max(strikes.size - 1, 0)} complete gait cycle(s) between '
                             f'heel strikes of ground_contact; need at least {min_cycles}')
    percent = np.linspace(0.0, 100.0, 101)
    angles, torques, periods = [], [], []
    for a, b in zip(strikes[:-1], strikes[1:], strict=True):
        x = (t_js - a) / (b - a) * 100.0
        sel = (x >= -1.0) & (x <= 101.0)
        angles.append(np.interp(percent, x[sel], angle[sel]))
        torques.append(np.interp(percent, x[sel], effort[sel]))
        periods.append((b - a) * 1e-9)
    period = float(np.median(periods))
    mean_angle = np.mean(angles, axis=0)
    mean_torque = np.mean(torques, axis=0) / subject_mass_kg
    # GaitSamples wants a vertical GRF; a recording has the contact flag only: 10 N/kg in contact
    # keeps GaitModel's 0.3 N/kg contact threshold meaningful.
    stance = np.array([np.mean([np.interp(p, (t_gc - a) / (b - a) * 100.0, contact.astype(float))
                                for a, b in zip(strikes[:-1], strikes[1:], strict=True)])
                       for p in percent]) > 0.5
    samples = GaitSamples(percent, mean_angle, mean_torque, 10.0 * stance.astype(float),
                          Path(path).name)
    model, _, _ = fit_gait_model(samples)
    return DesignGait(Path(path).stem, model, f'MCAP run {Path(path).name}: mean of '
                      f'{len(periods)} cycles, t_gc {period:.3f} s', period, subject_mass_kg,
                      len(periods))


def load_design_gait(path: Path | None, subject_mass_kg: float | None = None) -> DesignGait:
    """Shipped data (``None``), a Fourier model YAML, a gait CSV or an MCAP run."""
    if path is None:
        return shipped_gait()
    p = Path(path)
    if not p.is_file():
        raise GaitInputError(f'gait file not found: {p}')
    suffix = p.suffix.lower()
    if suffix == '.csv':
        return gait_from_csv(p)
    if suffix == '.mcap':
        if subject_mass_kg is None:
            raise GaitInputError('an MCAP gait needs the recorded subject mass '
                                 '(--recorded-mass-kg)')
        return gait_from_mcap(p, subject_mass_kg)
    if suffix in ('.yaml', '.yml'):
        try:
            return DesignGait(p.stem, load_gait_model(p), f'Fourier model {p.name}')
        except (OSError, ValueError) as exc:
            raise GaitInputError(str(exc)) from None
    raise GaitInputError(f'{p}: unknown gait format {suffix!r} (expected .csv, .mcap or .yaml)')
