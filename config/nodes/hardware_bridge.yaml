# hardware_bridge on the laboratory specimen (thesis chapter 5.4 / 7), ROS 2 --params-file format.
# Run: ros2 run csea_ros hardware_bridge --ros-args --params-file config/nodes/hardware_bridge.yaml
# Sources: docs/hardware.md ("facts"), thesis section 5.4 / Table 4.6 / 7.1,
# csea_ros/hardware/README.md.  All parameters are read-only; floats are written as floats.
/**:
  ros__parameters:
    can:
      interface: socketcan          # Linux SocketCAN adapter on the rig (python-can interface)
      channel: can0                 # first SocketCAN device (ip link set can0 up type can bitrate 1000000)
      bitrate: 1000000              # EPOS CAN up to 1 Mbit/s (EPOS Firmware Specification); CiA 301 rate
      node_id: 1                    # EPOS DIP-switch node id (set on the drive; check before power-up)
      master_node_id: 127           # our heartbeat COB-ID 0x77F (any id not used on the bus)
      heartbeat_period_s: 0.02      # 0x1017 producer time 20 ms (csea_ros.hardware.epos default)
      feedback_timeout_s: 0.003     # >= FeedbackBudget total 2.8 ms at 1 Mbit (hardware/README.md); 0.8 ms was below it
      max_missed_feedback: 3        # 3 ms without feedback -> drive fault (EposConfig default)
      sdo_timeout_s: 0.3            # SDO configuration only (facts: ~15 ms between SDOs reported)
      state_timeout_s: 0.3          # DSP-402 transitions, checked on the statusword
    drive:
      encoder_lines_per_rev: 1000   # MR Type L, "4000 counts per turn in quadrature" = 1000 lines (facts)
      gear_ratio: 160.0             # SHD-20-160 harmonic drive on the specimen (thesis 5.4)
      torque_constant_nm_per_a: 0.0369   # EC45 flat 70 W k_tau (thesis Table 4.6)
      continuous_current_limit_ma: 3470  # 12.8 N m output at i_G = 100 -> 0.128 N m / k_tau (thesis 5.4)
      output_current_limit_ma: 6940      # EPOS default peak = 2 x continuous (0x6410 sub 2)
    serial:
      port: /dev/ttyUSB0            # FTDI adapter of the Razor IMU
      baudrate: 57600               # Razor AHRS firmware v1.4.2, 8N1 (facts)
    imu:
      mode: text                    # firmware default after start (#ot); binary (#ob) is 12 B/frame
      axis: pitch                   # rotation about the board's Y axis = sagittal plane when mounted
      sign: 1                       # calibrate with the leg in a known pose (flexion positive)
      offset_rad: 0.0               # calibrate: shank angle = sign * radians(pitch) + offset
      gap_fill: hold                # 50 Hz samples held in the 1 kHz loop (age reported)
      max_extrapolation_s: 0.04     # only with gap_fill: extrapolate (two frame periods)
    watchdog:
      command_timeout_s: 0.02       # 20 control periods without actuator_command -> safe state
      imu_stale_s: 0.1              # 5 Razor frame periods (20 ms each) -> safe state
      heartbeat_timeout_s: 0.1      # 5 heartbeat periods, both directions (0x1016 / master monitor)
    brake:
      output: A                     # EPOS digital output A (0x2078 bit 15) drives the RFP50N06 MOSFET
      safe_state_policy: release    # KEB COMBINORM: energised = locked, releases on power loss (facts)
      engage_delay_s: 0.02          # t_12 of the 02.02.120 is not public (Eq 5.1): assumed
    control_rate_hz: 1000.0         # thesis loop rate (myRIO, 1 kHz)
    spring_stiffness_nm_per_rad: 269.95  # measured k_s (thesis section 7.3, Eq 7.6)
    publish_ground_contact: true    # test bench: no foot sensor -> contact false for the controller
    diagnostics_rate_hz: 10.0       # plus at once on every safe-state change
    stats_path: ''
    start:
      joint_states_subscribers: 0   # the rig starts its loop at once (csea-run: 3, after discovery)
      timeout_s: 30.0
    simulated_devices: false
