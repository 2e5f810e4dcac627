"""The model core's plant as the :class:`~csea_ros.hardware.interfaces.Shaft` of the simulated EPOS.

:class:`PlantShaft` adapts :class:`csea_ros.model.plant.Plant` (Eq 4.10 pendulum / Eq 6.2 gait
load, brake Eq 5.1 with stick/slip, friction Eq 7.3) to the protocol the simulated drive
(:class:`~csea_ros.hardware.sim_epos.SimEpos`) moves on every SYNC, so the motor shaft of the
simulated EPOS *is* the model's plant: no second physics.  The load torque over time is the
scenario's (:func:`csea_ros.model.simulation.prepare_run` -> ``RunSetup.load``: the gait torque
plus disturbances, or the pendulum's disturbance only), applied exactly like ``sim_plant`` does:
for the k-th advance of one control period the plant gets ``load[k]`` at the start and
``load[k + 1]`` at the end (linear in between); past the end of the run the last value is held.
An advance by a ``dt_s`` other than the run's period interpolates the load in time instead.

The brake is the one the drive's digital output commands (``brake_engaged`` from
:class:`SimEpos`, energised = locked, KEB COMBINORM); its first-order torque build-up (Eq 5.1)
and the static holding capacity are the plant's own.

Threads: ``SimEpos`` calls :meth:`PlantShaft.advance` from its CAN notifier thread while the
simulated IMU and the node read the state from others; every access holds one lock, and
:meth:`PlantShaft.snapshot` returns a consistent copy.

No rclpy here (hardware layer); the model is imported, the model never imports this.
"""

from __future__ import annotations

import copy
import math
import threading
from collections.abc import Callable, Sequence

import numpy as np

from csea_ros.model.plant import Plant, PlantState
from csea_ros.model.simulation import RunSetup

#: Relative tolerance for "dt_s is the run's period" (integer-step load indexing).
_PERIOD_RTOL = 1e-9


class PlantShaft:
    """:class:`~csea_ros.hardware.interfaces.Shaft` backed by the model's :class:`Plant`.

    Args:
        plant: the plant, already in its initial state (``RunSetup.make_plant()``).
        load_nm: load torque per sample ``k period_s`` (``RunSetup.load``); empty = no load.
        period_s: the sample spacing of ``load_nm`` (the control period of the run).
        clock: None (default, lockstep): each advance integrates the ``dt_s`` the drive asks
            for.  A monotonic clock (real-time stand-in for hardware): each advance integrates
            the time elapsed on that clock since the previous one (at most ``max_gap_s``, in
            chunks of at most ``period_s``), so a late SYNC holds the torque longer, as on a
            real bench, and the plant keeps wall time with the rest of the graph.
        max_gap_s: cap of one real-time advance (a stalled process does not integrate
            seconds at once).
    """

    def __init__(self, plant: Plant, load_nm: Sequence[float] | np.ndarray,
                 period_s: float, clock: Callable[[], float] | None = None,
                 max_gap_s: float = 0.1) -> None:
        if not (isinstance(period_s, (int, float)) and math.isfinite(period_s)
                and period_s > 0):
            raise ValueError(f'period_s must be positive and finite, got {period_s!r}')
        load = np.asarray(load_nm, dtype=float).reshape(-1)
        if load.size and not np.all(np.isfinite(load)):
            raise ValueError('load_nm must be finite')
        self.plant = plant
        self.period_s = float(period_s)
        self._load = load if load.size else np.zeros(1)
        self._times = np.arange(self._load.size) * self.period_s
        self._clock = clock
        self._last_clock: float | None = None
        self.max_gap_s = float(max_gap_s)
        self._lock = threading.Lock()
        self._steps = 0
        self._time_s = 0.0
        self._applied_torque_nm = 0.0
        self._brake_engaged = False
        self._sampled: tuple[int, PlantState] = (0, copy.copy(plant.state))

    @classmethod
    def from_setup(cls, setup: RunSetup, clock: Callable[[], float] | None = None) -> PlantShaft:
        """The plant of a run (initial state of the scenario) with the run's load samples."""
        return cls(setup.make_plant(), setup.load, setup.period_s, clock)

    # ------------------------------------------------------------------ load
    def load_at_step(self, k: int) -> float:
        """Load sample k (held at the last sample beyond the end)."""
        return float(self._load[min(max(k, 0), self._load.size - 1)])

    def load_at_time(self, t_s: float) -> float:
        """Load at time t, linear between samples, held outside the run."""
        return float(np.interp(t_s, self._times, self._load))

    # ------------------------------------------------------------------ Shaft protocol
    def advance(self, output_torque_nm: float, brake_engaged: bool, dt_s: float) -> None:
        """One advance of ``dt_s`` with the motor torque at the gear output held (ZOH)."""
        if not dt_s > 0:
            raise ValueError(f'dt_s must be > 0, got {dt_s!r}')
        if self._clock is not None:
            return self._advance_realtime(output_torque_nm, brake_engaged, dt_s)
        with self._lock:
            k = self._steps
            if abs(dt_s - self.period_s) <= _PERIOD_RTOL * self.period_s:
                load0, load1 = self.load_at_step(k), self.load_at_step(k + 1)
                t_next = (k + 1) * self.period_s
            else:
                t0 = self._time_s
                t_next = t0 + dt_s
                load0, load1 = self.load_at_time(t0), self.load_at_time(t_next)
            self._sampled = (k, copy.copy(self.plant.state))
            self.plant.advance(dt_s, float(output_torque_nm), bool(brake_engaged), load0, load1)
            self._steps = k + 1
            self._time_s = t_next
            self._applied_torque_nm = float(output_torque_nm)
            self._brake_engaged = bool(brake_engaged)

    def _advance_realtime(self, torque: float, brake: bool, dt_s: float) -> None:
        assert self._clock is not None
        now = self._clock()
        with self._lock:
            dt = dt_s if self._last_clock is None else now - self._last_clock
            self._last_clock = now
            dt = min(max(dt, 0.0), self.max_gap_s)
            k = int(round(self._time_s / self.period_s))
            self._sampled = (k, copy.copy(self.plant.state))
            n = max(1, math.ceil(dt / self.period_s - 1e-9))
            h = dt / n
            for _ in range(n if dt > 0 else 0):
                t0 = self._time_s
                self.plant.advance(h, float(torque), bool(brake), self.load_at_time(t0),
                                   self.load_at_time(t0 + h))
                self._time_s = t0 + h
            self._steps += 1
            self._applied_torque_nm = float(torque)
            self._brake_engaged = bool(brake)

    @property
    def actuator_angle_rad(self) -> float:
        with self._lock:
            return self.plant.state.actuator_angle

    @property
    def actuator_velocity_rad_s(self) -> float:
        with self._lock:
            return self.plant.state.actuator_velocity

    @property
    def knee_angle_rad(self) -> float:
        with self._lock:
            return self.plant.state.knee_angle

    # ------------------------------------------------------------------ extras
    @property
    def knee_velocity_rad_s(self) -> float:
        with self._lock:
            return self.plant.state.knee_velocity

    @property
    def steps(self) -> int:
        """Number of advances so far (= SYNCs the simulated drive answered)."""
        with self._lock:
            return self._steps

    @property
    def time_s(self) -> float:
        """Simulated time of the plant (steps x period for period-sized advances)."""
        with self._lock:
            return self._time_s

    @property
    def applied_torque_nm(self) -> float:
        """Torque held during the last advance."""
        with self._lock:
            return self._applied_torque_nm

    @property
    def brake_engaged(self) -> bool:
        """Brake command seen by the last advance."""
        with self._lock:
            return self._brake_engaged

    def sampled(self) -> tuple[int, PlantState]:
        """(k, state before advance k): the state the simulated drive sampled at its latest
        SYNC (its TPDOs report it), i.e. the ground truth of the latest feedback."""
        with self._lock:
            return self._sampled

    def snapshot(self) -> tuple[int, PlantState]:
        """(steps, a copy of the plant state), consistent with each other."""
        with self._lock:
            return self._steps, copy.copy(self.plant.state)
