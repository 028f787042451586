<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>foa_bringup</name>
  <version>0.1.0</version>
  <description>The `foa` command of the FOA navigation stack, its runtime: closed-loop runs (graph, processes, fast path) with the recorder, bag replay, repair and info, and the live view. Other packages add subcommands and a post-run hook through entry points (foa_analysis: metrics, figures, sweeps, the report).</description>
  <maintainer email="maintainers@foa-nav.org">FOA navigation maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>foa_interfaces</exec_depend>
  <exec_depend>foa_common</exec_depend>
  <exec_depend>foa_estimator</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>

  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>auv_sim</exec_depend>
  <exec_depend>usv_sim</exec_depend>
  <exec_depend>foa_planner</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-mcap</exec_depend>
  <exec_depend>python3-rosbags</exec_depend>
  <exec_depend>python3-lz4</exec_depend>
  <exec_depend>python3-zstandard</exec_depend>
  <exec_depend>python3-foxglove-sdk</exec_depend>
  <exec_depend>python3-pymap3d</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-websockets</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
