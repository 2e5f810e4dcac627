name: bench_gait_bridge
description: >-
  Section 7.1: gait trajectory scaled to 30 deg maximum on the pendulum, 12 cycles; csea-sim
  sweeps the cycle time 10, 5, 3.33, 2.5 and 2 s.  FSM and brake off (Table 7.3).
params: test_bench
reference: {trajectory: gait, torque: pendulum, cycle_period_s: 3.33, max_angle_rad: 0.5235987755982988}
cycles: 12
seed: 0
sweep: {key: reference.cycle_period_s, values: [10.0, 5.0, 3.33, 2.5, 2.0]}
plant: bridge  # csea-run: hardware_bridge with simulated devices instead of sim_plant (real time)
overrides:
  # real time on a shared 2-core machine: stalls of tens of ms happen; the bridge's own
  # watchdogs (command 0.3 s, IMU 0.3 s) still bound a dead graph
  controller: {max_state_age_s: 0.05, max_reference_age_s: 0.05}
