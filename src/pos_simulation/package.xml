<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>pos_simulation</name>
  <version>0.1.0</version>
  <description>The POS suite's lockstep loop without ROS, ROS-free: experiment files, the compiled loop of plant, law and reference, the sweep tool (sweeps and Monte Carlo on Dask) and the report's sweeps, and the offline PID design.</description>
  <maintainer email="maintainers@pos-pointing.org">POS pointing maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>pos_common</exec_depend>
  <exec_depend>pos_stage_model</exec_depend>
  <exec_depend>pos_plant_sim</exec_depend>
  <exec_depend>pos_controller</exec_depend>
  <exec_depend>pos_trajectory</exec_depend>
  <exec_depend>pos_analysis</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-dask</exec_depend>
  <exec_depend>python3-distributed</exec_depend>
  <exec_depend>python3-pyarrow</exec_depend>
  <exec_depend>python3-threadpoolctl</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
