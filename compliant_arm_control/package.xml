<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>compliant_arm_control</name>
  <version>0.1.0</version>
  <description>Kinematics, force transmission and stiffness mapping of a compliant planar parallel arm (Sugar and Kumar 2002), the wrench estimator and the Cartesian stiffness controller.</description>
  <maintainer email="maintainers@compliant-arm.org">compliant_arm maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>  <!-- arm_markers -->
  <exec_depend>ament_index_python</exec_depend>  <!-- arm_config: the installed config/arm.yaml -->
  <exec_depend>compliant_arm_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
