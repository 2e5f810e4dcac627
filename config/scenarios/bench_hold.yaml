name: bench_hold
description: >-
  Section 7.5 / Figure 7.8: impedance control holding the pendulum at 0 rad while a hand deflects
  it (a load torque ramping to -4 N m and back, then to +4 N m and back); I_a,d = 0.5 I_a,
  d_d = 55 N m s/rad, k_d = 200 N m/rad.  The total stiffness seen by the hand is Eq 7.7.
params: test_bench
overrides:
  controller:
    swing_flexion: {inertia_ratio: 0.5, stiffness_nm_per_rad: 200.0, damping_ratio: null, damping_nm_s_per_rad: 55.0}
    swing_extension: {inertia_ratio: 0.5, stiffness_nm_per_rad: 200.0, damping_ratio: null, damping_nm_s_per_rad: 55.0}
reference: {trajectory: hold, torque: pendulum, hold_angle_rad: 0.0}
disturbance:
  ramps:
    - {start_s: 1.0, peak_s: 5.0, end_s: 9.0, peak_nm: -4.0}
    - {start_s: 10.0, peak_s: 14.0, end_s: 18.0, peak_nm: 4.0}
duration_s: 20.0
seed: 0
evaluation: {exclude_first_last: false}
