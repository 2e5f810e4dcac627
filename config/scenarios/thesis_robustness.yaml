name: thesis_robustness
description: >-
  Section 6.5 / Figure 6.7: encoder of 4000 counts x 30 per output turn, IMU and torque noise,
  every control-law parameter x 1.2, first-order 100 rad/s filters on motor velocity and on the
  spring-torque estimate, plus the disturbance of thesis_disturbance.
  Noise: Simulink band-limited white noise of power P at sample time Ts has variance P / Ts; with
  Ts = the 1 ms control period, P = 2e-6 (IMU) gives 0.0447 rad and P = 1e-3 (torque) 1.0 N m,
  in line with the thesis's "about +-0.06 rad" and "about +-2 N m".
params: thesis_sim
overrides:
  controller:
    parameter_error_factor: 1.2
    velocity_filter_cutoff_rad_per_s: 100.0
    spring_torque_filter_cutoff_rad_per_s: 100.0
  sensors:
    encoder_counts_per_output_rev: 120000.0
    imu_noise_std_rad: 0.0447
reference: {trajectory: gait, torque: gait, cycle_period_s: 1.3, subject_mass_kg: 75.0, stance_lock_fraction: 0.5}
disturbance:
  pulses: [{start_s: 3.0, end_s: 3.7, torque_nm: 10.0}]
  torque_noise_std_nm: 1.0
cycles: 20
seed: 0
