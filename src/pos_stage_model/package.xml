<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>pos_stage_model</name>
  <version>0.1.0</version>
  <description>What is known about the stage of Shao et al. 2020, ROS-free: the identified model (Eq. 27), its exact ZOH, Eq. 28 as printed, the loaded-antenna model, frequency responses, the CARMA fit of the initial model, and the hysteresis-ratio definition.</description>
  <maintainer email="maintainers@pos-pointing.org">POS pointing maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
