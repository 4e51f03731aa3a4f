<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>pos_design</name>
  <version>0.1.0</version>
  <description>The structural half of Shao et al. 2020 (Section 3), ROS-free: parametric geometry of the rhombic amplifier and the 2D flexure hinge, their finite-element compliance (scikit-fem, second-order hexahedra, rigid loading face), and the training data.</description>
  <maintainer email="maintainers@pos-pointing.org">POS pointing maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>pos_common</exec_depend>
  <exec_depend>pos_stage_model</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- scikit-fem comes from PyPI (requirements/requirements.txt); no rosdep key. -->
  <!-- scikit-learn (the surrogate's independent check) likewise. -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
