"""Motor and gear catalogue (``config/design/catalogue.yaml``): every value with its source."""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..model.params import MotorParams, ParameterError, load_yaml
from ..paths import config_dir

MOTOR_KEYS = ('torque_constant_nm_per_a', 'terminal_resistance_ohm',
              'speed_constant_rad_per_s_per_v', 'no_load_current_a', 'no_load_speed_rad_per_s',
              'rotor_inertia_kg_m2', 'max_efficiency')


@dataclass(frozen=True)
class CatalogueMotor:
    key: str
    name: str
    params: MotorParams
    sources: dict[str, str]
    mass_kg: float | None = None
    nominal_power_w: float | None = None

    @property
    def verified(self) -> bool:
        return not any('UNVERIFIED' in s for s in self.sources.values())


@dataclass(frozen=True)
class CatalogueGear:
    key: str
    name: str
    ratio: float
    efficiency: float
    sources: dict[str, str]


@dataclass(frozen=True)
class Catalogue:
    motors: tuple[CatalogueMotor, ...]
    gears: tuple[CatalogueGear, ...]
    path: str


def default_catalogue_path() -> Path:
    return config_dir() / 'design' / 'catalogue.yaml'


def _value(where: str, entry: Any) -> tuple[float, str]:
    if not isinstance(entry, dict) or set(entry) != {'value', 'source'}:
        raise ParameterError(f'{where}: expected {{value: <number>, source: <text>}}')
    v, src = entry['value'], entry['source']
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ParameterError(f'{where}.value: expected a finite number, got {v!r}')
    if not isinstance(src, str) or not src.strip():
        raise ParameterError(f'{where}.source: every number needs its source')
    return float(v), src


def load_catalogue(path: str | Path | None = None) -> Catalogue:
    """Strict load: unknown keys, missing sources or invalid values raise ParameterError."""
    p = Path(path) if path is not None else default_catalogue_path()
    data = load_yaml(p)
    if not isinstance(data, dict) or data.get('format_version') != 1:
        raise ParameterError(f'{p}: expected a mapping with format_version: 1')
    motors, gears = [], []
    for key, m in (data.get('motors') or {}).items():
        where = f'{p}: motors.{key}'
        if not isinstance(m, dict):
            raise ParameterError(f'{where}: expected a mapping')
        allowed = set(MOTOR_KEYS) | {'name', 'mass_kg', 'nominal_power_w'}
        unknown = sorted(set(m) - allowed)
        if unknown:
            raise ParameterError(f'{where}: unknown key(s) {", ".join(unknown)}')
        values, sources = {}, {}
        for k in MOTOR_KEYS:
            if k not in m:
                raise ParameterError(f'{where}: missing {k}')
            values[k], sources[k] = _value(f'{where}.{k}', m[k])
        extra = {k: _value(f'{where}.{k}', m[k])[0] for k in ('mass_kg', 'nominal_power_w')
                 if k in m}
        params = MotorParams(**values)
        params.validate(where)
        motors.append(CatalogueMotor(key, str(m.get('name', key)), params, sources, **extra))
    for key, g in (data.get('gears') or {}).items():
        where = f'{p}: gears.{key}'
        if not isinstance(g, dict) or not {'ratio', 'efficiency'} <= set(g):
            raise ParameterError(f'{where}: needs ratio and efficiency')
        ratio, rs = _value(f'{where}.ratio', g['ratio'])
        eff, es = _value(f'{where}.efficiency', g['efficiency'])
        if ratio < 1 or not 0 < eff <= 1:
            raise ParameterError(f'{where}: ratio must be >= 1 and efficiency in (0, 1]')
        gears.append(CatalogueGear(key, str(g.get('name', key)), ratio, eff,
                                   {'ratio': rs, 'efficiency': es}))
    if not motors:
        raise ParameterError(f'{p}: no motors')
    return Catalogue(tuple(motors), tuple(gears), str(p))


