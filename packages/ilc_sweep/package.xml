<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ilc_sweep</name>
  <version>0.1.0</version>
  <description>Studies as data (ilc-sweep): many robots, paths and learning modes, every case an offline experiment run as a Ray task on a local instance or a cluster; one Parquet table and a self-contained HTML page.</description>
  <maintainer email="dev@ilc-topt.example">ILC time-optimal team</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>ilc_experiment</exec_depend>
  <exec_depend>robot_path</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
