"""Gait data of the knee (Fukuchi et al. 2018, CC BY 4.0) and its Fourier model (section 4.1).

Sign convention (``config/gait/fukuchi2018/PROVENANCE.md``): knee angle flexion positive; knee
torque = internal FLEXOR moment positive, i.e. ``torque = -knee_moment_Nm_per_kg`` of the files.
The model evaluates in time: x = 100 t / t_gc percent, torque scaled by the body mass m_h, with
analytic time derivatives d^k/dt^k = (100 / t_gc)^k d^k/dx^k.
"""
from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from .fourier import FitResult, FourierSeries, fit_gait_cycle

FORMAT_VERSION = 1


@dataclass(frozen=True)
class GaitSamples:
    """One mean gait cycle sampled at 1 % steps (0..100 %)."""

    percent: np.ndarray
    knee_angle_rad: np.ndarray
    knee_torque_nm_per_kg: np.ndarray  # flexor positive
    grf_vertical_n_per_kg: np.ndarray
    source: str


def read_mean_csv(path: str | Path) -> GaitSamples:
    """Read ``knee_0p9ms_mean.csv`` with validation of columns and values."""
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f'gait data file not found: {p}')
    required = ('percent', 'knee_angle_deg', 'knee_moment_Nm_per_kg', 'grf_vertical_N_per_kg')
    with p.open(encoding='utf-8', newline='') as fh:
        reader = csv.DictReader(fh)
        missing = [c for c in required if c not in (reader.fieldnames or [])]
        if missing:
            raise ValueError(f'{p}: missing column(s) {", ".join(missing)}')
        rows = []
        for line, row in enumerate(reader, start=2):
            try:
                rows.append([float(row[c]) for c in required])
            except (TypeError, ValueError):
                raise ValueError(f'{p}:{line}: non-numeric value in {row}') from None
    data = np.asarray(rows)
    if data.shape[0] < 20 or not np.all(np.isfinite(data)):
        raise ValueError(f'{p}: expected at least 20 finite rows')
    return GaitSamples(percent=data[:, 0], knee_angle_rad=np.deg2rad(data[:, 1]),
                       knee_torque_nm_per_kg=-data[:, 2], grf_vertical_n_per_kg=data[:, 3],
                       source=p.name)


@dataclass(frozen=True)
class GaitModel:
    """Fourier model of knee angle (rad) and torque (N m/kg) over one gait cycle."""

    angle: FourierSeries  # rad over percent
    torque_per_kg: FourierSeries  # N m/kg over percent, flexor positive
    grf_percent: tuple[float, ...]  # vertical GRF table for the contact signal
    grf_n_per_kg: tuple[float, ...]
    contact_threshold_n_per_kg: float = 0.3
    angle_rms_error_rad: float = 0.0
    torque_rms_error_nm_per_kg: float = 0.0

    def angle_derivatives(self, t_s: np.ndarray | float, cycle_period_s: float,
                          max_order: int = 2) -> np.ndarray:
        """theta_k and its time derivatives up to ``max_order`` (rad, rad/s, ...)."""
        x, scale = self._percent(t_s, cycle_period_s)
        d = self.angle.derivatives(x, max_order)
        return d * (scale ** np.arange(max_order + 1)).reshape((-1,) + (1,) * x.ndim)

    def torque_derivatives(self, t_s: np.ndarray | float, cycle_period_s: float,
                           body_mass_kg: float, max_order: int = 2) -> np.ndarray:
        """tau_k (N m) scaled by body mass, and its time derivatives."""
        x, scale = self._percent(t_s, cycle_period_s)
        d = self.torque_per_kg.derivatives(x, max_order) * body_mass_kg
        return d * (scale ** np.arange(max_order + 1)).reshape((-1,) + (1,) * x.ndim)

    def vertical_grf_n_per_kg(self, t_s: np.ndarray | float, cycle_period_s: float) -> np.ndarray:
        x, _ = self._percent(t_s, cycle_period_s)
        return np.interp(np.mod(x, 100.0), self.grf_percent, self.grf_n_per_kg, period=100.0)

    def ground_contact(self, t_s: np.ndarray | float, cycle_period_s: float) -> np.ndarray:
        return self.vertical_grf_n_per_kg(t_s, cycle_period_s) > self.contact_threshold_n_per_kg

    @staticmethod
    def _percent(t_s: np.ndarray | float, cycle_period_s: float) -> tuple[np.ndarray, float]:
        if not (math.isfinite(cycle_period_s) and cycle_period_s > 0):
            raise ValueError(f'cycle_period_s must be > 0, got {cycle_period_s!r}')
        scale = 100.0 / cycle_period_s
        return np.asarray(t_s, dtype=float) * scale, scale

    # -- persistence ---------------------------------------------------------------------------
    def to_yaml_dict(self, provenance: dict) -> dict:
        return {
            'format_version': FORMAT_VERSION,
            'provenance': provenance,
            'knee_angle_rad': {**self.angle.to_dict(), 'rms_error': self.angle_rms_error_rad},
            'knee_torque_nm_per_kg': {**self.torque_per_kg.to_dict(),
                                      'rms_error': self.torque_rms_error_nm_per_kg},
            'ground_reaction': {'percent': list(self.grf_percent),
                                'vertical_n_per_kg': list(self.grf_n_per_kg),
                                'contact_threshold_n_per_kg': self.contact_threshold_n_per_kg},
        }

    @classmethod
    def from_yaml_dict(cls, data: dict, source: str = '<dict>') -> GaitModel:
        try:
            if data.get('format_version') != FORMAT_VERSION:
                raise ValueError(f'unsupported format_version {data.get("format_version")!r}')
            ang = data['knee_angle_rad']
            tor = data['knee_torque_nm_per_kg']
            grf = data['ground_reaction']
            pct = tuple(float(v) for v in grf['percent'])
            force = tuple(float(v) for v in grf['vertical_n_per_kg'])
            if len(pct) != len(force) or len(pct) < 2:
                raise ValueError('ground_reaction: percent and vertical_n_per_kg must match')
            return cls(FourierSeries.from_dict(ang), FourierSeries.from_dict(tor), pct, force,
                       float(grf.get('contact_threshold_n_per_kg', 0.3)),
                       float(ang.get('rms_error', 0.0)), float(tor.get('rms_error', 0.0)))
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f'{source}: invalid gait model: {exc}') from None


def fit_gait_model(samples: GaitSamples, order: int = 8) -> tuple[GaitModel, FitResult, FitResult]:
    """Fit angle and torque as section 4.1 does (see :func:`fit_gait_cycle`)."""
    ang = fit_gait_cycle(samples.percent, samples.knee_angle_rad, order)
    tor = fit_gait_cycle(samples.percent, samples.knee_torque_nm_per_kg, order)
    model = GaitModel(ang.series, tor.series, tuple(samples.percent.tolist()),
                      tuple(samples.grf_vertical_n_per_kg.tolist()),
                      angle_rms_error_rad=ang.rms_error, torque_rms_error_nm_per_kg=tor.rms_error)
    return model, ang, tor


def load_gait_model(path: str | Path) -> GaitModel:
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f'gait model file not found: {p}')
    with p.open(encoding='utf-8') as fh:
        try:
            data = yaml.safe_load(fh)
        except yaml.YAMLError as exc:
            raise ValueError(f'{p}: malformed YAML: {exc}') from None
    if not isinstance(data, dict):
        raise ValueError(f'{p}: expected a mapping')
    return GaitModel.from_yaml_dict(data, str(p))
