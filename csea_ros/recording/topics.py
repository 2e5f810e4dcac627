"""The topics of the knee and their message types (ARCHITECTURE.md), in one table.

Used by the recorder (types of topics not yet in the graph), ``csea-run`` (what it records) and
the analysis (what a run is built from).  No rclpy import.  Keys are relative names as the nodes
use them (before namespace resolution).
"""
from __future__ import annotations

TOPIC_TYPES: dict[str, str] = {
    'joint_states': 'sensor_msgs/msg/JointState',
    'imu': 'sensor_msgs/msg/Imu',
    'ground_contact': 'csea_msgs/msg/GroundContact',
    'reference': 'csea_msgs/msg/KneeReference',
    'reference_trajectory': 'csea_msgs/msg/KneeReferenceTrajectory',
    'gait_phase': 'csea_msgs/msg/GaitPhase',
    'actuator_command': 'csea_msgs/msg/ActuatorCommand',
    'controller_state': 'csea_msgs/msg/ControllerState',
    '/diagnostics': 'diagnostic_msgs/msg/DiagnosticArray',
    'estop': 'std_msgs/msg/Bool',
    'high_level/state': 'csea_msgs/msg/HighLevelState',
    '/clock': 'rosgraph_msgs/msg/Clock',
    'sim/ground_truth': 'std_msgs/msg/Float64MultiArray',
}

# What a csea-run recording holds (the evaluation columns are built from these).
RUN_TOPICS: tuple[str, ...] = ('joint_states', 'imu', 'ground_contact', 'reference',
                               'reference_trajectory', 'gait_phase',
                               'actuator_command', 'controller_state', 'sim/ground_truth',
                               '/clock')
