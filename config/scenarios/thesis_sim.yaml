name: thesis_sim
description: >-
  Section 6.4 / Figure 6.5: the CSEA with impedance control and brake FSM on the orthosis,
  gait data scaled to 75 kg and 1.3 s per cycle, 20 cycles, ideal sensors.
params: thesis_sim
reference: {trajectory: gait, torque: gait, cycle_period_s: 1.3, subject_mass_kg: 75.0, stance_lock_fraction: 0.5}
cycles: 20
seed: 0
