<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ilc_foxglove</name>
  <version>0.1.0</version>
  <description>Live view of the robot, its reference ghost and the loop's topics in Foxglove.</description>
  <maintainer email="dev@ilc-topt.example">ILC time-optimal team</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>robot_path</exec_depend>
  <exec_depend>ilc_ros_common</exec_depend>
  <exec_depend>ilc_recording</exec_depend>
  <exec_depend>ilc_interfaces</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>foxglove-sdk-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-websockets</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
