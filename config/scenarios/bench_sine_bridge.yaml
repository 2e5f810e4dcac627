name: bench_sine_bridge
description: >-
  Section 7.1: desired pendulum sine of 10 deg amplitude, 12 periods per frequency, first and
  last excluded (section 7.6); csea-sim sweeps 0.1 to 1 Hz.  FSM and brake off (Table 7.3).
params: test_bench
reference: {trajectory: sine, torque: pendulum, amplitude_rad: 0.17453292519943295, frequency_hz: 0.5}
cycles: 12
seed: 0
sweep: {key: reference.frequency_hz, values: [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0]}
plant: bridge  # csea-run: hardware_bridge with simulated devices instead of sim_plant (real time)
overrides:
  # real time on a shared 2-core machine: stalls of tens of ms happen; the bridge's own
  # watchdogs (command 0.3 s, IMU 0.3 s) still bound a dead graph
  controller: {max_state_age_s: 0.05, max_reference_age_s: 0.05}
