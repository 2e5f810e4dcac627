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
  # 250 Hz, not the bench's 1 kHz: through the bridge (python-can virtual bus + pty IMU + the
  # simulated EPOS in one Python process, plus 4 more node processes) a 2-core machine under
  # load (average ~3) reached 586 SYNC/s at 1 kHz (1.5 deg max knee error), 412/s at 500 Hz
  # (2.1 deg) and 223/s at 250 Hz (1.5 deg, fewest missed periods); in process the rate costs
  # nothing (0.110 / 0.108 / 0.104 deg at 1000 / 500 / 250 Hz): the pendulum is slow,
  # sqrt(k_s / I_a) = 19 rad/s, 76 times below the 1/T of 250 Hz (measured 2026-12-12,
  # benchmarks/results/bridge.json).  Real time on a shared machine: stalls of tens of ms
  # happen, so the controller's age limits are 50 ms; the bridge's own watchdogs (command
  # 0.3 s, IMU 0.3 s) still bound a dead graph.
  controller: {rate_hz: 250.0, max_state_age_s: 0.05, max_reference_age_s: 0.05}
