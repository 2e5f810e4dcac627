cmake_minimum_required(VERSION 3.16)
project(csea_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)
find_package(action_msgs REQUIRED)

set(msg_files
  "msg/GaitPhase.msg"
  "msg/KneeReference.msg"
  "msg/KneeReferenceTrajectory.msg"
  "msg/ActuatorCommand.msg"
  "msg/ControllerState.msg"
  "msg/GroundContact.msg"
  "msg/HighLevelState.msg"
)
set(srv_files
  "srv/ResetFault.srv"
  "srv/InjectFault.srv"
  "srv/SetMode.srv"
  "srv/SetGaitParameters.srv"
  "srv/StopWalking.srv"
)
set(action_files
  "action/Walk.action"
)

rosidl_generate_interfaces(${PROJECT_NAME}
  ${msg_files}
  ${srv_files}
  ${action_files}
  DEPENDENCIES std_msgs builtin_interfaces action_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
