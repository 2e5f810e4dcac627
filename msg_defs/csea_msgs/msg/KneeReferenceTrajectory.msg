# A segment of the knee / actuator reference that reaches ahead, sampled by the controller every
# control period (as ros2_control's trajectory controller samples a JointTrajectory).  Sample i
# applies at header.stamp + i * sample_period_s.  Units are SI (REP 103); knee flexion and
# flexion torques are positive (the thesis convention).  Every array has one value per sample.

std_msgs/Header header           # stamp: time of sample 0; frame_id: unused
float64 sample_period_s          # spacing of the samples (s), > 0
float64 cycle_period_s           # gait cycle period the reference was generated for (s); 0 = non-periodic

float64[] knee_angle             # desired knee angle (rad)
float64[] knee_velocity          # (rad/s)
float64[] knee_acceleration      # (rad/s^2)
float64[] knee_torque            # desired external knee torque tau_ext,d (N m)
float64[] knee_torque_rate       # (N m/s)
float64[] knee_torque_accel      # (N m/s^2)
float64[] actuator_angle         # desired actuator angle theta_a,d, Eq 6.24 (rad)
float64[] actuator_velocity      # (rad/s)
float64[] actuator_acceleration  # (rad/s^2)
float64[] progress               # gait cycle progress in [0, 1)
bool[] ground_contact_expected   # the reference expects the foot on the ground (stance)
