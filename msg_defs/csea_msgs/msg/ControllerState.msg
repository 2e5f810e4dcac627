# Internal state of the knee controller, published for logging and monitoring.
# Units are SI (REP 103).

# Fault codes (field `fault_code`).
uint16 FAULT_NONE=0                  # no fault
uint16 FAULT_STALE_STATE=1           # joint state input too old
uint16 FAULT_STALE_REFERENCE=2       # knee reference input too old
uint16 FAULT_BAD_INPUT=3             # non-finite or out-of-range input
uint16 FAULT_ESTOP=4                 # emergency stop requested
uint16 FAULT_LIMIT=5                 # (older recordings) a limit; the codes below replace it
uint16 FAULT_OSCILLATION_IN_STANCE=6 # oscillation detected while the brake holds in stance
uint16 FAULT_RANGE_OF_MOTION=7       # knee outside its allowed range (inside the end stops)
uint16 FAULT_KNEE_VELOCITY=8         # knee velocity limit
uint16 FAULT_ACTUATOR_VELOCITY=9     # actuator velocity limit (motor speed / gear ratio)
uint16 FAULT_SPRING_OVERLOAD=10      # spring torque above its allowable torque
uint16 FAULT_MOTOR_CURRENT=11        # commanded motor current above the peak current
uint16 FAULT_MOTOR_THERMAL=12        # I2t model of the winding at its continuous rating
uint16 FAULT_TRACKING_ERROR=13       # actuator tracking error too large for too long
uint16 FAULT_BRAKE_SLIP=14           # the actuator moved while the brake held
uint16 FAULT_BRAKE_REFUSED=15        # a brake lock commanded far off or too fast was refused

# Reactions (field `reaction`): what the device does while faults are latched.
uint8 REACTION_NONE=0
uint8 REACTION_CURRENT_LIMITED=1     # degraded: torque limited to the continuous current's
uint8 REACTION_NO_BRAKE=2            # degraded: brake unused, impedance control through stance
uint8 REACTION_PASSIVE=3             # passive fallback: stiffness and feed-forward ramp out

std_msgs/Header header               # stamp: control cycle time; frame_id: unused
uint8 fsm_state                      # controller finite-state-machine state 1, 2 or 3; 0 = none
bool brake_engaged                   # true if the brake is engaged (locked)

# Tracking errors (reference minus measurement).
float64 knee_error                   # knee angle error (rad)
float64 actuator_error               # actuator angle error (rad)
float64 actuator_velocity_error      # actuator angular velocity error (rad/s)

# Control input and the parts of the torque command.
float64 control_input                # control input u_ci (N m)
float64 torque_command               # total motor torque command at the gear output (N m)
float64 torque_impedance             # impedance (stiffness and damping) part (N m)
float64 torque_friction_compensation # friction compensation part (N m)
float64 torque_inertia_shaping       # inertia shaping part (N m)

float64 spring_torque_estimate       # estimated series spring torque on the leg (N m)
float64 mechanical_power             # mechanical power at the actuator output (W)
float64 electrical_power             # electrical power drawn by the motor (W)
float64 storage_function             # passivity storage function, Eq. 6.16 (J)

uint16 fault_code                    # active fault, one of FAULT_* above; 0 = none
string fault_reason                  # human-readable reason for the active fault; empty if none

# The safety supervisor (csea_ros.safety): latched faults clear only by ~/reset_fault.
uint16[] faults_latched              # every latched fault, in the order they latched
uint8 reaction                       # one of REACTION_* above
float64 tank_energy                  # passivity energy tank (J)
float64 motor_current                # commanded motor current (A)
float64 motor_thermal_load           # I2t model: 1 = the winding's continuous rating
