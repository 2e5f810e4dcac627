# Test bench parameter set (chapter 7): CSEA on the pendulum.  SI units.
actuator:
  gear_ratio: 160.0                # SHD-20-160 harmonic drive (section 5.4)
  inertia_kg_m2: 0.7475            # Table 7.1: (I_EC + I_HD + I_EMB) i_G^2
  stiffness_nm_per_rad: 269.95     # measured, section 7.3 (Eq 7.6)
  torque_limit_nm: 30.0            # motor heating limit, section 7.4
  friction:                        # Table 7.2 (Eq 7.3)
    coulomb_nm: 0.15
    breakaway_nm: 1.86
    viscous_nm: 37.39
    breakaway_decay_s_per_rad: 0.2847
    viscous_rate_s_per_rad: 0.2843
  brake:
    torque_motor_side_nm: 0.75     # KEB Combinorm 02.02.120 (section 5.4)
    power_w: 6.0
    engage_time_constant_s: 0.005  # assumed (datasheet value not public)
    release_time_constant_s: 0.0
load:
  kind: pendulum                   # Eq 4.10
  inertia_kg_m2: 0.4943            # I_p, section 7.3 (CSEA mounting)
  mass_moment_kg_m: 1.2806         # m_p l_p,cg, Eq 7.1
  damping_nm_s_per_rad: 0.0073     # d_p, section 7.3
  # End stops of the pendulum: +-90 deg, an assumption (the thesis gives none); the bench
  # experiments stay within +-30 deg (section 7.1), a hand deflection within about 20 deg.
  knee_min_rad: -1.5707963267948966
  knee_max_rad: 1.5707963267948966
  stop_stiffness_nm_per_rad: 5000.0    # assumption: a rubber buffer on a steel stop
  stop_damping_nm_s_per_rad: 50.0      # about half the critical damping of the pendulum on it
motor:                             # Table 4.6
  torque_constant_nm_per_a: 0.0369
  terminal_resistance_ohm: 0.608
  speed_constant_rad_per_s_per_v: 27.12
  no_load_current_a: 0.234
  no_load_speed_rad_per_s: 639.84
  rotor_inertia_kg_m2: 1.81e-5
  max_efficiency: 0.85
drivetrain:                        # Table 4.7
  gear_efficiency: 0.7
  controller_efficiency: 0.92
  battery_efficiency: 0.8
controller:
  rate_hz: 1000.0
  # Table A.2 (the bench's gains) is not in the text we have: the thesis-simulation gains are
  # used, re-evaluated for the bench's I_a through the damping ratio.
  swing_flexion:
    inertia_ratio: 0.9
    stiffness_nm_per_rad: 200.0
    damping_ratio: 1.0
  swing_extension:
    inertia_ratio: 0.9
    stiffness_nm_per_rad: 200.0
    damping_ratio: 2.0
  friction_compensation: true      # Eq 7.3, section 7.5
  friction_compensation_velocity: desired
  velocity_filter_cutoff_rad_per_s: 100.0     # section 6.5
  spring_torque_filter_cutoff_rad_per_s: 100.0
  parameter_error_factor: 1.0
  # Smooth FSM switches (README, "Safety supervisor"): the gains blend over 50 ms, the law holds
  # the spring 15 ms (3 t_12 of Eq 5.1) after the brake engages and hands the load over in
  # 20 ms; a release takes the load on the motor first.  0 = the thesis's abrupt switches.
  gain_blend_s: 0.05
  brake_engage_overlap_s: 0.015
  brake_handover_s: 0.02
  fsm:
    trigger: 'off'                 # Table 7.3 experiments run without FSM and brake
    stance_end_fraction: 0.5       # section 7.5 timing, used when trigger: cycle_time
    swing_extension_fraction: 0.75
sensors:
  encoder_counts_per_output_rev: 640000.0  # 1000-line MR encoder (4000 quadcounts) x 160
  imu_rate_hz: 50.0                # Razor AHRS frame rate
  imu_noise_std_rad: 0.0017        # ~0.1 deg, assumed
