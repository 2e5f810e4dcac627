# impedance_controller parameters, ROS 2 --params-file format.  Generated from config/scenarios/thesis_sim.yaml
# (config/params/thesis_sim.yaml: Table 6.2 of the thesis; sources of every number are there).
# Optional numbers use 0.0 for null.  csea-run writes its own file per run from the scenario.
# Run: ros2 run csea_ros impedance_controller --ros-args --params-file config/nodes/impedance_controller.yaml
/**:
  ros__parameters:
    params:
      name: thesis_sim
      actuator:
        gear_ratio: 74.0
        inertia_kg_m2: 0.0991
        stiffness_nm_per_rad: 296.0
        torque_limit_nm: 60.0
        friction:
          coulomb_nm: 0.0
          breakaway_nm: 0.0
          viscous_nm: 0.0
          breakaway_decay_s_per_rad: 0.0
          viscous_rate_s_per_rad: 0.0
        brake:
          torque_motor_side_nm: 0.75
          power_w: 6.0
          engage_time_constant_s: 0.005
          release_time_constant_s: 0.0
      load:
        kind: gait
        inertia_kg_m2: 0.0
        mass_moment_kg_m: 0.0
        damping_nm_s_per_rad: 0.0
        gravity_m_per_s2: 9.81
        detached: false
        fixture_stiffness_nm_per_rad: 0.0
        fixture_damping_nm_s_per_rad: 0.0
        fixture_release_s: 0.0
        knee_min_rad: -0.17453292519943295
        knee_max_rad: 2.0943951023931953
        stop_stiffness_nm_per_rad: 5000.0
        stop_damping_nm_s_per_rad: 50.0
      motor:
        torque_constant_nm_per_a: 0.0369
        terminal_resistance_ohm: 0.608
        speed_constant_rad_per_s_per_v: 27.12
        no_load_current_a: 0.234
        no_load_speed_rad_per_s: 639.84
        rotor_inertia_kg_m2: 1.81e-05
        max_efficiency: 0.85
      drivetrain:
        gear_efficiency: 0.7
        controller_efficiency: 0.92
        battery_efficiency: 0.8
      controller:
        rate_hz: 1000.0
        swing_flexion:
          inertia_ratio: 0.9
          stiffness_nm_per_rad: 200.0
          damping_ratio: 1.0
          damping_nm_s_per_rad: 0.0
        swing_extension:
          inertia_ratio: 0.9
          stiffness_nm_per_rad: 200.0
          damping_ratio: 2.0
          damping_nm_s_per_rad: 0.0
        friction_compensation: false
        friction_compensation_velocity: desired
        velocity_filter_cutoff_rad_per_s: 0.0
        spring_torque_filter_cutoff_rad_per_s: 0.0
        parameter_error_factor: 1.0
        max_state_age_s: 0.005
        fsm:
          trigger: reference
          stance_end_fraction: 0.5
          swing_extension_fraction: 0.75
          rise_velocity_rad_per_s: 0.25
          min_stance_fraction: 0.4
        command_horizon_s: 0.5
        reference_horizon_s: 1.0
        reference_knot_spacing_s: 0.01
        fallback_ramp_s: 0.1
        recovery_ramp_s: 0.05
        brake_engage_tolerance_rad: 0.035
        brake_engage_max_speed_rad_per_s: 0.5
      sensors:
        encoder_counts_per_output_rev: 0.0
        imu_rate_hz: 0.0
        imu_noise_std_rad: 0.0
        hd_ripple_amplitude_rad: 0.0
    lockstep: true
    fault_brake: release
    max_contact_age_s: 0.1  # realtime: ground_contact comes on change + a 20 ms heartbeat
    status_period_s: 1.0  # wall-clock s between status log lines (csea-run's progress); 0 = none
