# Thesis simulation parameter set (section 6.4, Table 6.2, Eq 6.34).  SI units.
actuator:
  gear_ratio: 74.0                 # i_G, optimum of section 4.3 for the locked CSEA (Table 4.9)
  inertia_kg_m2: 0.0991            # I_a = 1.81e-5 kg m^2 (EC45 flat) x 74^2 (Table 6.2)
  stiffness_nm_per_rad: 296.0      # k_s (Table 4.4, Table 6.2)
  torque_limit_nm: 60.0            # not in the thesis simulation; a bound above its peak torque
  friction: {}                     # the thesis simulation has no actuator friction (section 6.6)
  brake:
    torque_motor_side_nm: 0.75     # KEB Combinorm 02.02.120 (section 5.4)
    power_w: 6.0                   # section 5.4, counted in section 6.4's power
    engage_time_constant_s: 0.005  # t_12 of Eq 5.1: datasheet value not public, assumed
    release_time_constant_s: 0.0   # Eq 5.1 releases instantly
load:
  kind: gait                       # Eq 6.2: massless leg imposing the gait torque
  # Knee end stops: -10 to 120 deg, an assumption (the thesis gives no range): outside the
  # gait's 4-62 deg, inside the human knee's passive range (about 0-140 deg).
  knee_min_rad: -0.17453292519943295
  knee_max_rad: 2.0943951023931953
  stop_stiffness_nm_per_rad: 5000.0
motor:                             # Table 4.6 (EC45 flat 70 W)
  torque_constant_nm_per_a: 0.0369
  terminal_resistance_ohm: 0.608
  speed_constant_rad_per_s_per_v: 27.12
  no_load_current_a: 0.234
  no_load_speed_rad_per_s: 639.84
  rotor_inertia_kg_m2: 1.81e-5
  max_efficiency: 0.85             # datasheet cap, section 4.3
drivetrain:                        # Table 4.7
  gear_efficiency: 0.7
  controller_efficiency: 0.92
  battery_efficiency: 0.8
controller:
  rate_hz: 1000.0                  # our default; the thesis simulation is continuous (ode45)
  swing_flexion:                   # state 2 (Eq 6.34): I_a,d = 0.9 I_a, k_d = 200, d_d = 8.45
    inertia_ratio: 0.9
    stiffness_nm_per_rad: 200.0
    damping_ratio: 1.0             # = 8.45 N m s/rad = d_d,cr (Eq 6.32); Table 6.2 says 2x
  swing_extension:                 # state 3 (Eq 6.34): d_d = 16.9
    inertia_ratio: 0.9
    stiffness_nm_per_rad: 200.0
    damping_ratio: 2.0             # = 16.9 N m s/rad; Table 6.2 says 4x (inconsistent)
  friction_compensation: false
  velocity_filter_cutoff_rad_per_s: 0.0
  spring_torque_filter_cutoff_rad_per_s: 0.0
  parameter_error_factor: 1.0
  fsm:
    trigger: reference             # GRF -> 1, rise of theta_a,d -> 2, theta_a,d' < 0 -> 3
    rise_velocity_rad_per_s: 0.25
    min_stance_fraction: 0.4
safety:
  # The thesis's simulated drive is unlimited: 60 N m / (i_G 74 x k_tau) = 22 A.  The rig's
  # EPOS 24/5 gives 10 A (test_bench.yaml keeps the default).
  motor_peak_current_a: 22.0
sensors:
  encoder_counts_per_output_rev: 0.0   # ideal (section 6.4)
  imu_rate_hz: 0.0
  imu_noise_std_rad: 0.0
