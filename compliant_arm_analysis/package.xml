<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>compliant_arm_analysis</name>
  <version>0.1.0</version>
  <description>rosbag2-compatible MCAP recorder, fast bag reader, stiffness identification with reports, frequency response and design analysis, serial-stack stiffness mapping.</description>
  <maintainer email="maintainers@compliant-arm.org">compliant_arm maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>compliant_arm_msgs</exec_depend>
  <exec_depend>compliant_arm_control</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-zstandard</exec_depend>
  <exec_depend>python3-lz4</exec_depend>  <!-- lz4 chunks (bag reader) -->
  <!-- mcap (the MCAP writer of bag_writer.py) has no distribution package: it comes from pip
       (pip install mcap); the key follows rosdep's "-pip" convention -->
  <exec_depend>python3-mcap-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <!-- from pip, like mcap: the interoperability tests read our bags with other tools -->
  <test_depend>python3-mcap-ros2-support-pip</test_depend>
  <test_depend>python3-rosbags-pip</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
