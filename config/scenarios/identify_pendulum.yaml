name: identify_pendulum
description: >-
  Section 7.3, inertia at the external side: the series spring removed (load.detached), a fixture
  with a load cell clamps the pendulum to the positioned actuator at -10, -20, -30, 0, 10, 20, 30 deg for 4 s
  each (static holds: m_p l_p,cg = tau_r / (g sin theta_p), Eq 7.1), then releases it at 30 deg
  (t = 32 s) for a free oscillation of 60 s (I_p, d_p by least squares on Eq 7.2).
  csea-analyze identify reads both parts from one run.
params: test_bench
overrides:
  # the identification set-ups of section 7.3 remove the series spring (the spring-torque
  # estimate is meaningless) and drive the actuator open loop: the supervisor is off, a person
  # watches the bench
  safety: {enabled: false}
  load:
    detached: true
    fixture_stiffness_nm_per_rad: 2000.0   # stiff clamp (about 80 rad/s with I_a, I_p)
    fixture_damping_nm_s_per_rad: 50.0     # about critical for the reduced inertia 0.30 kg m^2
    fixture_release_s: 32.0                # end of the 8th hold
  controller:
    friction_compensation: false           # nothing identified yet
    swing_flexion: {inertia_ratio: 1.0, stiffness_nm_per_rad: 2000.0, damping_ratio: 1.0}
    swing_extension: {inertia_ratio: 1.0, stiffness_nm_per_rad: 2000.0, damping_ratio: 1.0}
reference:
  trajectory: staircase
  torque: zero          # detached: the actuator angle is the desired pendulum angle
  # 0, -10, -20, -30, 0, 10, 20, 30 deg (small steps: the clamp settles within the hold)
  levels_rad: [0.0, -0.17453292519943295, -0.3490658503988659, -0.5235987755982988,
               0.0, 0.17453292519943295, 0.3490658503988659, 0.5235987755982988]
  hold_s: 4.0
  transition_s: 1.0
duration_s: 92.0
seed: 0
evaluation: {exclude_first_last: false}
