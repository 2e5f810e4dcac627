name: bench_stance_oscillation
description: >-
  Section 7.5's proposal, on the bench: bench_gait_fsm (the brake holds the actuator for the first
  half of each 3.33 s cycle) with a kick of 30 N m for 50 ms on the pendulum 0.3 s into the second
  stance.  The locked actuator cannot damp it: the pendulum rings on the spring at about 3.6 Hz.
  The supervisor sees the oscillation (FAULT_OSCILLATION_IN_STANCE), releases the brake and holds
  stance by impedance control (swing-extension gains), which damps it.  With `--set
  safety.enabled=false` the ringing goes on through the stance.
params: test_bench
overrides:
  controller:
    fsm: {trigger: cycle_time, stance_end_fraction: 0.5, swing_extension_fraction: 0.75}
reference: {trajectory: gait, torque: pendulum, cycle_period_s: 3.33, max_angle_rad: 0.5235987755982988}
disturbance:
  pulses: [{start_s: 3.63, end_s: 3.68, torque_nm: 30.0}]
cycles: 4
seed: 0
