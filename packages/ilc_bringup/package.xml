<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ilc_bringup</name>
  <version>0.1.0</version>
  <description>Launch files and scenario parameter files of the ILC system (no code).</description>
  <maintainer email="dev@ilc-topt.example">ILC time-optimal team</maintainer>
  <license>Apache-2.0</license>


  <exec_depend>robot_sim</exec_depend>
  <exec_depend>ilc_learner</exec_depend>
  <exec_depend>topt_planner</exec_depend>
  <exec_depend>ilc_recording</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
