name: identify_stiffness
description: >-
  Section 7.3, series stiffness: the actuator positions the pendulum from 0 deg to 30 deg, to
  -30 deg and back to 0 deg in increments of 1 deg, each held for 4 s; k_s follows from the static
  equilibrium tau_g = m_p l_p,cg g sin theta_p = k_s (theta_a - theta_p) (Eq 7.6) by linear
  regression over the holds above 10 deg (the intercept compensates the offset).
params: test_bench
reference:
  trajectory: staircase
  torque: pendulum      # theta_a,d = theta_p,d + tau_g / k_s (Eq 6.24) so the pendulum gets there
  staircase_peak_rad: 0.5235987755982988   # 30 deg
  staircase_step_rad: 0.017453292519943295 # 1 deg
  hold_s: 4.0
  transition_s: 0.5
duration_s: 484.0       # 121 holds of 4 s
seed: 0
evaluation: {exclude_first_last: false}
