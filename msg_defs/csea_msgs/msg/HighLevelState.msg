# State of the knee's high-level interface (published by the reference node on
# high_level/state when it changes and at 10 Hz): what the knee does now and what it was told.
# Units are SI (REP 103); phases are in gait cycles (an integer = a heel strike).

# Modes (field `mode`; the same numbers as SetMode.srv).
uint8 MODE_IDLE=0           # standing posture held, brake locked, nothing moves
uint8 MODE_GAIT=1           # the gait reference (standing or walking, see walk_state)
uint8 MODE_HOLD=2           # a fixed knee angle (hold_angle_rad)
uint8 MODE_TRANSPARENT=3    # zero interaction torque: no stiffness, no torque reference
uint8 MODE_SINE=4           # a sine on the knee (bench)

# Walking states (field `walk_state`, MODE_GAIT only).
uint8 WALK_STANDING=0       # knee at the heel-strike posture, cadence 0, brake locked
uint8 WALK_STARTING=1       # cadence ramping up from 0 (the first cycle)
uint8 WALK_WALKING=2        # walking; the cadence follows the estimator or the command
uint8 WALK_STOPPING=3       # cadence ramping down to land on a heel strike, then standing

std_msgs/Header header              # stamp: the reference's time of this state
uint8 mode                          # one of the MODE_* constants above
uint8 walk_state                    # one of the WALK_* constants above (0 outside MODE_GAIT)
bool in_transition                  # a blend between two modes or a cadence ramp is running
float64 phase_cycles                # reference gait phase (cycles since the node started; 1)
float64 cycle_period_s              # the reference's cycle period now (s); 0 while standing
float64 target_cycle_period_s       # the cycle period it is going to (s); 0 while standing
float64 estimated_cycle_period_s    # the cadence estimator's period of the person (s); 0 unknown
float64 phase_error_cycles          # at the last heel strike: reference minus person phase (cycles)
uint32 heel_strikes                 # heel strikes of the person used by the estimator (count)
uint32 steps_done                   # gait cycles completed in the current walk (count)
uint32 steps_goal                   # cycles the current walk was asked for; 0 = until stopped
bool follows_person                 # the cadence follows the estimator (else the commanded one)
float64 subject_mass_kg             # subject mass the torque reference is scaled by (kg)
string impedance_set                # name of the impedance set in use
float64 hold_angle_rad              # MODE_HOLD: knee angle held (rad)
float64 sine_amplitude_rad          # MODE_SINE: amplitude (rad)
float64 sine_frequency_hz           # MODE_SINE: frequency (Hz)
string last_refusal                 # reason of the last refused command, '' if none
