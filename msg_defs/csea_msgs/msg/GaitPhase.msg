# Gait phase of the leg wearing the orthosis, as estimated by the gait phase detector.
# Units are SI (REP 103). header.stamp is the time of the sample the estimate was made from.

# Phase values (field `phase`).
uint8 UNKNOWN=0          # not yet determined (start-up, lost track, or detector reset)
uint8 STANCE=1           # foot on the ground
uint8 SWING_FLEXION=2    # swing, knee flexing (knee angle increasing)
uint8 SWING_EXTENSION=3  # swing, knee extending towards heel strike

std_msgs/Header header   # stamp: sample time; frame_id: unused (may be empty)
uint8 phase              # one of the phase constants above (dimensionless)
float64 progress         # gait cycle progress in [0, 1), 0 = heel strike (dimensionless)
float64 cycle_period_s   # estimated gait cycle period (s); 0 if unknown
uint32 cycle_count       # number of completed gait cycles since start (dimensionless count)
string detector          # which trigger set produced this estimate (free text identifier)
