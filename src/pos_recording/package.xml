<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>pos_recording</name>
  <version>0.1.0</version>
  <description>Recordings of the POS suite, rosbag2 for the suite: the rosbag2-style MCAP bag format (writer, reader, split files, message definitions), the recorder node and the replay node.</description>
  <maintainer email="maintainers@pos-pointing.org">POS pointing maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>pos_common</exec_depend>
  <exec_depend>pos_pointing_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
