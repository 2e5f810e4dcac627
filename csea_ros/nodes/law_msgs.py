"""Messages <-> model objects of the real-time path: ``csea_msgs/ActuatorCommand`` <-> the law a
device evaluates (:class:`~csea_ros.model.device_law.DeviceLaw`), and
``csea_msgs/KneeReferenceTrajectory`` <-> a reference segment
(:class:`~csea_ros.model.trajectory.ReferenceSegment`).  Incoming messages are validated here,
once, at the boundary: a bad one raises ValueError with the reason."""
from __future__ import annotations

import array
import math

import numpy as np
from csea_msgs.msg import ActuatorCommand, KneeReferenceTrajectory

from ..model.device_law import DeviceLaw
from ..model.params import FrictionParams, ParameterError
from ..model.trajectory import ReferenceSegment
from .common import set_stamp, stamp_ns

_FRICTION_FIELDS = ('coulomb_nm', 'breakaway_nm', 'viscous_nm', 'breakaway_decay_s_per_rad',
                    'viscous_rate_s_per_rad')
# the command's modes that carry a law the device applies
LAW_MODES = (ActuatorCommand.MODE_IMPEDANCE, ActuatorCommand.MODE_BRAKE)


def fill_command(msg: ActuatorCommand, law: DeviceLaw) -> None:
    """Write the law into the command (the header, torque, brake, mode and state are the
    caller's)."""
    single = len(law.angle) == 1
    msg.first_knot_offset_s = 1.0 if single else float(law.first_spacing_s)
    msg.knot_spacing_s = 1.0 if single else float(law.spacing_s)
    # array.array: the generated setters take it as it is (a list is checked per element, at
    # 1 kHz a tenth of the controller's time)
    msg.setpoint_angle = array.array('d', law.angle)
    msg.setpoint_velocity = array.array('d', law.velocity)
    msg.feedforward_torque = array.array('d', law.feedforward)
    msg.knot_fsm_state = array.array('B', law.fsm_state)
    msg.stiffness = np.asarray(law.stiffness, dtype=np.float64)
    msg.damping = np.asarray(law.damping, dtype=np.float64)
    msg.spring_gain = np.asarray(law.spring_gain, dtype=np.float64)
    msg.spring_stiffness = float(law.spring_stiffness)
    msg.torque_limit = float(law.torque_limit)
    msg.friction = array.array('d', () if law.friction is None else (
        float(getattr(law.friction, f)) for f in _FRICTION_FIELDS))


def clear_law(msg: ActuatorCommand) -> None:
    """A command without a law (MODE_FAULT / MODE_OFF: the device goes passive)."""
    msg.setpoint_angle = array.array('d')
    msg.setpoint_velocity = array.array('d')
    msg.feedforward_torque = array.array('d')
    msg.knot_fsm_state = array.array('B')
    msg.friction = array.array('d')


def law_from_command(msg: ActuatorCommand) -> DeviceLaw | None:
    """The command's law, or None when its mode carries none; ValueError for a bad one."""
    if msg.mode not in LAW_MODES:
        return None
    friction = None
    if len(msg.friction):
        if len(msg.friction) != 5:
            raise ValueError(f'friction: expected 5 coefficients of Eq 7.3 or none, got '
                             f'{len(msg.friction)}')
        friction = FrictionParams(**dict(zip(_FRICTION_FIELDS, (float(x) for x in msg.friction),
                                             strict=True)))
        try:
            friction.validate('friction')
        except ParameterError as exc:
            raise ValueError(str(exc)) from None
    # the message's own arrays (array.array: indexing gives Python numbers), not copies
    return DeviceLaw(float(msg.first_knot_offset_s), float(msg.knot_spacing_s),
                     msg.setpoint_angle, msg.setpoint_velocity, msg.feedforward_torque,
                     msg.knot_fsm_state, msg.stiffness.tolist(), msg.damping.tolist(),
                     msg.spring_gain.tolist(), float(msg.spring_stiffness),
                     float(msg.torque_limit), friction).validate()


def _doubles(values: np.ndarray) -> array.array:
    out = array.array('d')
    out.frombytes(np.ascontiguousarray(values, dtype=np.float64).tobytes())
    return out


def segment_message(seg: ReferenceSegment) -> KneeReferenceTrajectory:
    """The KneeReferenceTrajectory message of a reference segment."""
    msg = KneeReferenceTrajectory()
    set_stamp(msg.header.stamp, seg.start_ns)
    msg.sample_period_s = seg.spacing_ns * 1e-9
    msg.cycle_period_s = float(seg.cycle_period_s) if math.isfinite(seg.cycle_period_s) else 0.0
    v = seg.values
    (msg.knee_angle, msg.knee_velocity, msg.knee_acceleration, msg.knee_torque,
     msg.knee_torque_rate, msg.knee_torque_accel, msg.actuator_angle, msg.actuator_velocity,
     msg.actuator_acceleration) = (_doubles(v[i]) for i in range(9))
    msg.progress = _doubles(seg.progress)
    msg.ground_contact_expected = [bool(c) for c in seg.contact_expected]
    return msg


def segment_from_message(msg: KneeReferenceTrajectory) -> ReferenceSegment:
    """The message's segment; ValueError for a malformed one."""
    spacing = float(msg.sample_period_s)
    if not (math.isfinite(spacing) and 1e-6 <= spacing <= 1.0):
        raise ValueError(f'sample_period_s must lie in [1 us, 1 s], got {spacing!r}')
    rows = (msg.knee_angle, msg.knee_velocity, msg.knee_acceleration, msg.knee_torque,
            msg.knee_torque_rate, msg.knee_torque_accel, msg.actuator_angle,
            msg.actuator_velocity, msg.actuator_acceleration)
    n = len(msg.knee_angle)
    if n == 0 or any(len(r) != n for r in rows) or len(msg.progress) != n or \
            len(msg.ground_contact_expected) != n:
        raise ValueError(f'every array needs the same length >= 1 (knee_angle has {n})')
    period = float(msg.cycle_period_s)
    if not math.isfinite(period) or period < 0:
        raise ValueError(f'cycle_period_s must be finite and >= 0, got {period!r}')
    return ReferenceSegment(stamp_ns(msg.header.stamp), int(round(spacing * 1e9)),
                            np.array([np.asarray(r, dtype=float) for r in rows]),
                            np.asarray(msg.progress, dtype=float),
                            np.asarray(msg.ground_contact_expected, dtype=bool),
                            period if period > 0 else math.inf)
