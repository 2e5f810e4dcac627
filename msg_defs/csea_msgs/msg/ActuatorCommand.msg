# Command to the knee actuator: the impedance law the device evaluates every period, with the
# brake, in one message so that they can never disagree (see csea_ros/model/device_law.py).
# Units are SI (REP 103).  The device computes, at age a = device time - header.stamp,
#   tau = tau_ff(a) + K[s] (theta_d(a) - theta_a) + D[s] (theta_d'(a) - theta_a') + c[s] tau_s
# with s = fsm_state of the knot at or before a and tau_s = spring_stiffness (theta_a - theta_knee).
# Knot 0 applies at header.stamp, knot 1 first_knot_offset_s later, knot i > 1 at
# first_knot_offset_s + (i - 1) knot_spacing_s; past the last knot the law is no longer valid and
# the device goes passive (stiffness and feed-forward ramp to 0, damping stays).

# Modes (field `mode`).
uint8 MODE_OFF=0            # no law: the device goes passive (damping only)
uint8 MODE_IMPEDANCE=1      # impedance control: the law applies
uint8 MODE_BRAKE=2          # stance: brake locked, control input u = 0 (the law holds where the brake may not lock)
uint8 MODE_ZERO_TORQUE=3    # transparent mode: zero interaction torque tracking
uint8 MODE_FAULT=4          # controller fault: no law, the device goes passive

std_msgs/Header header      # stamp: the time knot 0 applies to (the joint-state sample answered)
float64 motor_torque        # the torque of knot 0 at the controller's measurement (N m, for logs)
bool brake_engage           # knot 0: true = engage (lock) the brake, false = release it
uint8 mode                  # one of the MODE_* constants above
uint8 fsm_state             # controller finite-state-machine state 1, 2 or 3 at knot 0; 0 = none

# The law over its horizon.
float64 first_knot_offset_s # time from knot 0 to knot 1 (s), 0 < it <= knot_spacing_s; any value > 0 with a single knot
float64 knot_spacing_s      # spacing of the later knots (s); any value > 0 with a single knot
float64[] setpoint_angle    # actuator setpoint theta_a,d per knot (rad)
float64[] setpoint_velocity # its rate (rad/s)
float64[] feedforward_torque  # tau_ff per knot (N m, friction compensation on theta_a,d' included)
uint8[] knot_fsm_state      # FSM state planned per knot (1 stance = brake, 2, 3)
float64[4] stiffness        # K by FSM state 0..3 (N m/rad)
float64[4] damping          # D by FSM state 0..3 (N m s/rad)
float64[4] spring_gain      # c by FSM state 0..3, the spring-torque feedback of Eq 6.3 (1)
float64 spring_stiffness    # k_s of the controller's model (N m/rad)
float64 torque_limit        # |tau| limit (N m)
float64[] friction          # Eq 7.3 on the measured velocity: alpha0, alpha1, alpha2 (N m), beta1, beta2 (s/rad); empty = none
