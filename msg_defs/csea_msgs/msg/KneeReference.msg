# Reference trajectory sample for the knee joint and the series-elastic actuator.
# Units are SI (REP 103); knee flexion is positive for angles, and torques are positive in the
# flexion direction (the thesis convention).
# header.stamp is the time this reference applies to.

std_msgs/Header header           # stamp: time the reference applies to; frame_id: unused

# Desired knee (leg) motion.
float64 knee_angle               # desired knee angle (rad)
float64 knee_velocity            # desired knee angular velocity (rad/s)
float64 knee_acceleration        # desired knee angular acceleration (rad/s^2)

# Desired external torque on the knee, tau_ext,d, and its time derivatives.
float64 knee_torque              # desired external knee torque tau_ext,d (N m)
float64 knee_torque_rate         # first time derivative of tau_ext,d (N m/s)
float64 knee_torque_accel        # second time derivative of tau_ext,d (N m/s^2)

# Desired actuator (spring input side) motion, Eq. 6.24.
float64 actuator_angle           # desired actuator angle (rad)
float64 actuator_velocity        # desired actuator angular velocity (rad/s)
float64 actuator_acceleration    # desired actuator angular acceleration (rad/s^2)

float64 progress                 # gait cycle progress in [0, 1) (dimensionless)
float64 cycle_period_s           # gait cycle period the reference was generated for (s)
bool ground_contact_expected     # true if the reference expects the foot on the ground (stance)
