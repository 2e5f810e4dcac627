# Command to the knee actuator: motor torque and brake in one message, so that they can
# never disagree. Units are SI (REP 103).

# Modes (field `mode`).
uint8 MODE_OFF=0            # safe state: zero motor current, brake as commanded by brake_engage
uint8 MODE_IMPEDANCE=1      # impedance control, motor_torque is applied
uint8 MODE_BRAKE=2          # stance: brake locked, control input u = 0
uint8 MODE_ZERO_TORQUE=3    # transparent mode: zero interaction torque tracking
uint8 MODE_FAULT=4          # fault latched: zero current until the fault is reset

std_msgs/Header header      # stamp: time the command was computed; frame_id: unused
float64 motor_torque        # motor torque at the gear output (N m)
bool brake_engage           # true = engage (lock) the brake, false = release it
uint8 mode                  # one of the MODE_* constants above
uint8 fsm_state             # controller finite-state-machine state 1, 2 or 3; 0 = none
