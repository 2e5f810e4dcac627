name: thesis_disturbance
description: >-
  Section 6.4 / Figure 6.6: thesis_sim plus a rectangular external torque of 10 N m from 3.0 s to
  3.7 s (an unknown deviation tau_ext,dev, Eq 6.27).
params: thesis_sim
reference: {trajectory: gait, torque: gait, cycle_period_s: 1.3, subject_mass_kg: 75.0, stance_lock_fraction: 0.5}
disturbance:
  pulses: [{start_s: 3.0, end_s: 3.7, torque_nm: 10.0}]
cycles: 20
seed: 0
