<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>pos_live</name>
  <version>0.1.0</version>
  <description>The live view of the POS suite in Foxglove: the live bridge node (the Foxglove WebSocket protocol through foxglove-sdk, per-sample channels decimated from the sample blocks, events as logs, the controller's parameters), the export of a recording to a Foxglove-ready MCAP, and the shipped layout.</description>
  <maintainer email="maintainers@pos-pointing.org">POS pointing maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>pos_common</exec_depend>
  <exec_depend>pos_analysis</exec_depend>
  <exec_depend>pos_recording</exec_depend>
  <exec_depend>pos_pointing_msgs</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
