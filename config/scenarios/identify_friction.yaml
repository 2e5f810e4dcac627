name: identify_friction
description: >-
  Section 7.3, friction at the actuator side: load removed (load.detached, no fixture), the
  desired velocity rises from 0 to 2.1 rad/s, falls to -2.1 rad/s and returns to 0 in 960 s; the
  friction torque follows from inverse dynamics tau_fr = tau_a - I_a theta_a'' (Eq 7.5 without the
  pendulum) and is fitted with Eq 7.3, every coefficient >= 0 (passivity, Eq 7.4).
params: test_bench
overrides:
  # the identification set-ups of section 7.3 remove the series spring (the spring-torque
  # estimate is meaningless) and drive the actuator open loop: the supervisor is off, a person
  # watches the bench
  safety: {enabled: false}
  load: {detached: true}
  controller:
    friction_compensation: false
    swing_flexion: {inertia_ratio: 1.0, stiffness_nm_per_rad: 2000.0, damping_ratio: 1.0}
    swing_extension: {inertia_ratio: 1.0, stiffness_nm_per_rad: 2000.0, damping_ratio: 1.0}
reference:
  trajectory: velocity_ramp
  torque: zero
  ramp_peak_velocity_rad_per_s: 2.1
  ramp_duration_s: 960.0
duration_s: 962.0
seed: 0
evaluation: {exclude_first_last: false}
