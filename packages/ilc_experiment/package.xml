<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ilc_experiment</name>
  <version>0.1.0</version>
  <description>The learning experiment: offline and ROS runners, the learning loop and oracle, the stop rule, summaries, reports from recordings (ilc-report) and plots.</description>
  <maintainer email="dev@ilc-topt.example">ILC time-optimal team</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>robot_path</exec_depend>
  <exec_depend>ilc_ros_common</exec_depend>
  <exec_depend>topt_planner</exec_depend>
  <exec_depend>robot_sim</exec_depend>
  <exec_depend>ilc_learner</exec_depend>
  <exec_depend>ilc_recording</exec_depend>
  <exec_depend>ilc_bringup</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
