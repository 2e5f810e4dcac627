# Ground contact of the foot on the orthosis side. Units are SI (REP 103).

std_msgs/Header header         # stamp: sample time; frame_id: sensor frame (may be empty)
float64 vertical_force         # vertical ground reaction force, positive upwards (N)
float64 vertical_force_per_kg  # vertical ground reaction force per subject body mass (N/kg)
bool contact                   # true if the foot is on the ground
