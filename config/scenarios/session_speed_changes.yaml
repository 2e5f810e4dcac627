name: session_speed_changes
description: >-
  A walking session driven by the example high-level controller (issue 14): the simulated
  person (75 kg, gait data of section 4.1) stands, walks 1.5 s cycles, changes its cycle period
  every few cycles between 1.0 and 2.0 s (each change over two cycles), stops at a heel strike,
  stands, walks again and stops; the reference follows the person's heel strikes (cadence
  estimator), the brake FSM of section 6.3 locks the stance.  Through csea-run only (the graph:
  the high-level interface lives in the reference node).
params: thesis_sim
reference: {trajectory: gait, torque: gait, cycle_period_s: 1.5, subject_mass_kg: 75.0, stance_lock_fraction: 0.5}
session:
  subject_mass_kg: 75.0
  transition_cycles: 2.0
  follow_person: true
  events:
    - {t_s: 1.0, action: walk, cycle_period_s: 1.5}
    - {t_s: 7.0, action: cadence, cycle_period_s: 1.1}
    - {t_s: 13.5, action: cadence, cycle_period_s: 2.0}
    - {t_s: 23.0, action: cadence, cycle_period_s: 1.3}
    - {t_s: 28.3, action: stop}
    - {t_s: 32.0, action: walk, cycle_period_s: 1.0}
    - {t_s: 37.0, action: cadence, cycle_period_s: 1.6}
    - {t_s: 45.2, action: stop}
duration_s: 49.0
evaluation: {exclude_first_last: false}
seed: 0
