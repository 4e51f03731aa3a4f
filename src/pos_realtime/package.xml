<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>pos_realtime</name>
  <version>0.1.0</version>
  <description>The POS suite's real-time core, ROS-free: the monotonic clock and deadline wait in compiled code, the hardware seam (the simulated stage in-process, the remote stage over UDP), the paced block loop and the deadline statistics; and the loop node (ROS), law and stage in one process on the wall clock.</description>
  <maintainer email="maintainers@pos-pointing.org">POS pointing maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>pos_common</exec_depend>
  <exec_depend>pos_stage_model</exec_depend>
  <exec_depend>pos_plant_sim</exec_depend>
  <exec_depend>pos_controller</exec_depend>
  <exec_depend>pos_trajectory</exec_depend>
  <exec_depend>pos_simulation</exec_depend>
  <exec_depend>pos_analysis</exec_depend>
  <exec_depend>pos_pointing_msgs</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-numba</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
