name: bench_gait_bridge
description: >-
  Section 7.1: gait trajectory scaled to 30 deg maximum on the pendulum, 12 cycles; csea-sim
  sweeps the cycle time 10, 5, 3.33, 2.5 and 2 s.  FSM and brake off (Table 7.3).
  Through the hardware bridge (csea-run, real time) at a 250 Hz control rate, not 1 kHz:
  on 2 cores the bridge's Python loop (virtual CAN bus, pty IMU, simulated EPOS) reaches only
  about 54 % of 1 kHz but 92 % of 250 Hz, tracking best there, while the slow pendulum
  (19 rad/s) loses nothing in process at 250 Hz; measurements under overrides.
params: test_bench
reference: {trajectory: gait, torque: pendulum, cycle_period_s: 3.33, max_angle_rad: 0.5235987755982988}
cycles: 12
seed: 0
sweep: {key: reference.cycle_period_s, values: [10.0, 5.0, 3.33, 2.5, 2.0]}
plant: bridge  # csea-run: hardware_bridge with simulated devices instead of sim_plant (real time)
overrides:
  # 250 Hz, not the bench's 1 kHz: through the bridge (python-can virtual bus + pty IMU + the
  # simulated EPOS in one Python process, plus 4 more node processes) this 2-core machine
  # (load average 2.5-3) ran bench_sine_bridge (3 periods) at 542 SYNC/s for 1 kHz (1743
  # missed periods, max knee error 0.79 deg), 413/s for 500 Hz (105 missed, 0.80 deg) and
  # 229/s for 250 Hz (18 missed, 0.65 deg); in process the rate costs nothing (0.110 / 0.108 /
  # 0.104 deg): the pendulum is slow, sqrt(k_s / I_a) = 19 rad/s, 41 times below the Nyquist
  # rate pi / T of 250 Hz (benchmarks/bench_bridge.py, results/bridge.json, closed_loop).
  # Real time on a shared machine: stalls of tens of ms happen, so the controller's age
  # limits are 50 ms; the bridge's own watchdogs (command 0.3 s, IMU 0.3 s) still bound a
  # dead graph.
  controller: {rate_hz: 250.0, max_state_age_s: 0.05}
