<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>foa_estimator</name>
  <version>0.1.0</version>
  <description>The AUV track from FOA, depth and GPS: initiator, updaters (iterated EKF, EKF, the paper's rolling sequential EKF), IMM motion model, track manager, GPS association, and estimator_node.</description>
  <maintainer email="maintainers@foa-nav.org">FOA navigation maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>foa_interfaces</exec_depend>
  <exec_depend>foa_model</exec_depend>
  <exec_depend>foa_common</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-numba</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
