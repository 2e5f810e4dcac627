"""What the simulated plant reports on its sensor topics, as pure functions (no ROS).

* knee effort = spring torque on the leg from the *measured* angles,
  tau_s = k_s (theta_a - theta_ext) (Eq 4.5), so the reported value carries the encoder and IMU
  errors like on the real bench (there is no torque sensor, section 7.2);
* actuator effort = the motor torque at the gear output currently applied (the command held
  during the period, zero-order hold);
* the IMU orientation is the rotation by the knee (shank) angle about the joint axis, as a unit
  quaternion (x, y, z, w).
"""
from __future__ import annotations

import math

# Joint axis of the knee in the IMU / knee frame (REP 103: x forward, y left, z up): flexion is a
# rotation about +y.
KNEE_AXIS = (0.0, 1.0, 0.0)

# Layout of ``sim/ground_truth`` (std_msgs/Float64MultiArray, ``layout.dim[0].label`` carries
# the names): the plant's true state per sample, for analysis of simulated runs.  stamp_sec /
# stamp_nanosec: the stamp of the joint_states sample the truth belongs to.
GROUND_TRUTH_FIELDS = ('t_s', 'actuator_angle', 'actuator_velocity', 'knee_angle',
                       'knee_velocity', 'spring_torque', 'load_torque', 'disturbance_torque',
                       'brake_activation', 'brake_locked', 'applied_torque', 'step',
                       'stamp_sec', 'stamp_nanosec')


def measured_efforts(stiffness_nm_per_rad: float, actuator_angle: float, knee_angle: float,
                     applied_torque_nm: float) -> tuple[float, float]:
    """(knee effort = k_s (theta_a - theta_ext) from measured angles, actuator effort)."""
    return stiffness_nm_per_rad * (actuator_angle - knee_angle), applied_torque_nm


def axis_angle_quaternion(angle_rad: float,
                          axis: tuple[float, float, float] = KNEE_AXIS
                          ) -> tuple[float, float, float, float]:
    """Unit quaternion (x, y, z, w) of a rotation by ``angle_rad`` about the unit ``axis``."""
    norm = math.sqrt(sum(c * c for c in axis))
    if not norm > 0.0:
        raise ValueError('axis must be non-zero')
    s = math.sin(0.5 * angle_rad) / norm
    return axis[0] * s, axis[1] * s, axis[2] * s, math.cos(0.5 * angle_rad)


def quaternion_angle(q: tuple[float, float, float, float],
                     axis: tuple[float, float, float] = KNEE_AXIS) -> float:
    """Inverse of :func:`axis_angle_quaternion` for a rotation about ``axis``."""
    x, y, z, w = q
    norm = math.sqrt(sum(c * c for c in axis))
    s = (x * axis[0] + y * axis[1] + z * axis[2]) / norm
    return 2.0 * math.atan2(s, w)
