<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>csea_ros</name>
  <version>0.1.0</version>
  <description>
    Knee joint of a gait-assistive active orthosis driven by a clutchable series elastic actuator
    (CSEA): thesis model core, impedance control with brake state machine, simulated plant,
    hardware bridge (Maxon EPOS over CANopen, Razor IMU, brake), MCAP recording and analysis.
  </description>
  <maintainer email="csea-ros@example.org">csea_ros developers</maintainer>
  <license>Apache-2.0</license>

  <buildtool_depend>ament_python</buildtool_depend>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>csea_msgs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-serial</exec_depend>
  <exec_depend>python3-can</exec_depend>
  <!-- python3-canopen, mcap, mcap_ros2 and rosbags have no rosdep key on every distro: install
       them with pip (see README, "Building with colcon"). -->

  <test_depend>python3-pytest</test_depend>
  <test_depend>ament_flake8</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
