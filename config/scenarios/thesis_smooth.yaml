name: thesis_smooth
description: >-
  thesis_sim with smooth FSM switches: the gains blend over 50 ms (stiffness increases paid from
  the passivity tank), the law holds the spring 15 ms after the brake engages and hands the load
  over to it in 20 ms, and a release puts the load on the motor in 20 ms before the brake lets
  go.  Compare with thesis_sim (the thesis's abrupt switches): README, "Safety supervisor".
params: thesis_sim
overrides:
  controller:
    gain_blend_s: 0.05
    brake_engage_overlap_s: 0.015
    brake_handover_s: 0.02
reference: {trajectory: gait, torque: gait, cycle_period_s: 1.3, subject_mass_kg: 75.0, stance_lock_fraction: 0.5}
cycles: 20
seed: 0
