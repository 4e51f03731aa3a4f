<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>pos_trajectory</name>
  <version>0.1.0</version>
  <description>Reference trajectories of the POS suite (circle Eq. 38, inclined ellipse Eq. 39, hold) and the trajectory node publishing them ahead in chunks.</description>
  <maintainer email="maintainers@pos-pointing.org">POS pointing maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>pos_stage_model</exec_depend>
  <exec_depend>pos_common</exec_depend>
  <exec_depend>pos_pointing_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
