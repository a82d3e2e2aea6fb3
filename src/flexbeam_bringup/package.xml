<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>flexbeam_bringup</name>
  <version>0.1.0</version>
  <description>flexbeam bringup: the flexbeam command-line dispatcher and the embedded software-in-the-loop runner (flexbeam sil)</description>
  <maintainer email="flexbeam@example.com">flexbeam developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>flexbeam_controller</exec_depend>
  <exec_depend>flexbeam_observer</exec_depend>
  <exec_depend>flexbeam_sim</exec_depend>
  <exec_depend>flexbeam_msgs_py</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
