# High-level command from the operator or a supervisor. Units are SI (REP 103).
# Fields that do not apply to the selected mode are ignored.

# Modes (field `mode`).
uint8 MODE_IDLE=0               # no motion reference, actuator safe
uint8 MODE_GAIT=1               # follow the gait reference trajectory
uint8 MODE_SINE=2               # follow a sinusoidal knee reference
uint8 MODE_HOLD=3               # hold a fixed knee angle
uint8 MODE_ZERO_TORQUE=4        # transparent mode: track zero interaction torque

std_msgs/Header header          # stamp: time the command was issued; frame_id: unused
uint8 mode                      # one of the MODE_* constants above
bool walk                       # true = start walking, false = stop walking (MODE_GAIT)
float64 cycle_period_s          # gait cycle period (s); 0 = keep the current one
float64 subject_mass_kg         # subject body mass (kg); 0 = keep the current one
float64 sine_amplitude          # sine reference amplitude (rad) (MODE_SINE)
float64 sine_frequency_hz       # sine reference frequency (Hz) (MODE_SINE)
float64 hold_angle              # knee angle to hold (rad) (MODE_HOLD)
float64 desired_stiffness       # desired impedance stiffness (N m/rad); 0 = keep
float64 desired_damping_ratio   # desired impedance damping ratio (dimensionless); 0 = keep
