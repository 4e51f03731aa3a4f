<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>pos_experiment</name>
  <version>0.1.0</version>
  <description>Experiments of the POS suite: the orchestrator that runs experiment files through the separate nodes, process supervision, re-runs from a recording, and the reproduction report (the files, the ROS-free loop and the sweeps are pos_simulation).</description>
  <maintainer email="maintainers@pos-pointing.org">POS pointing maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>pos_common</exec_depend>
  <exec_depend>pos_pointing_msgs</exec_depend>
  <exec_depend>pos_stage_model</exec_depend>
  <exec_depend>pos_plant_sim</exec_depend>
  <exec_depend>pos_controller</exec_depend>
  <exec_depend>pos_trajectory</exec_depend>
  <exec_depend>pos_recording</exec_depend>
  <exec_depend>pos_analysis</exec_depend>
  <exec_depend>pos_simulation</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
