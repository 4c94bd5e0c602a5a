<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>robot_path</name>
  <version>0.1.0</version>
  <description>
    Shared core of the ILC time-optimal trajectory system: robot descriptions (MJCF/URDF) loaded
    into pinocchio with datasheet limits, the geometric joint path q(s), path dynamics coefficients,
    time-law sampling, JointTrajectoryController-style interpolation, scenarios, and array/message
    conversion. No node code.
  </description>
  <maintainer email="dev@ilc-topt.example">ILC time-optimal team</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>pinocchio</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
