# gait_phase parameters, ROS 2 --params-file format.  Generated from config/scenarios/thesis_sim.yaml
# (config/params/thesis_sim.yaml: Table 6.2 of the thesis; sources of every number are there).
# Optional numbers use 0.0 for null.  csea-run writes its own file per run from the scenario.
# Run: ros2 run csea_ros gait_phase --ros-args --params-file config/nodes/gait_phase.yaml
/**:
  ros__parameters:
    detector:
      initial_cycle_period_s: 1.3
      min_cycle_period_s: 0.5
      max_cycle_period_s: 10.0
      extension_velocity_rad_per_s: 0.05
    lockstep: true
    realtime_rate_hz: 100.0  # realtime: at most this many estimates per second
    lockstep_rate_hz: 100.0  # lockstep: every phase change, else on this stamp grid
