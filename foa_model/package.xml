<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>foa_model</name>
  <version>0.1.0</version>
  <description>The one FOA model (eq. 9, Jacobians, noise eqs. 11-12, effective variance, constant-velocity motion, window Fisher information and CRLB), plain and compiled, shared by foa_estimator and foa_planner. ROS-free.</description>
  <maintainer email="maintainers@foa-nav.org">FOA navigation maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-scipy</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
