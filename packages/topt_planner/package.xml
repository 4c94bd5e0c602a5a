<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>topt_planner</name>
  <version>0.1.0</version>
  <description>Time-optimal path tracking (Verscheure convex formulation, SCP for viscous friction) and the planner node.</description>
  <maintainer email="dev@ilc-topt.example">ILC time-optimal team</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>robot_path</exec_depend>
  <exec_depend>ilc_ros_common</exec_depend>
  <exec_depend>ilc_interfaces</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>casadi-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>toppra-pip</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
