name: bench_gait_fsm
description: >-
  Section 7.5 / Figure 7.10: the 30 deg gait trajectory at 3.33 s with the FSM switched by
  gait-cycle time (0-50 % state 1 with the brake, 50-75 % state 2, 75-100 % state 3).
params: test_bench
overrides:
  controller:
    fsm: {trigger: cycle_time, stance_end_fraction: 0.5, swing_extension_fraction: 0.75}
reference: {trajectory: gait, torque: pendulum, cycle_period_s: 3.33, max_angle_rad: 0.5235987755982988}
cycles: 12
seed: 0
