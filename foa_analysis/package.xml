<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>foa_analysis</name>
  <version>0.1.0</version>
  <description>Analysis of the FOA navigation stack's runs, added to the `foa` command through entry points: run metrics (AE, RMSE, NEES, MAS/MATR, divergence) and figures after every `foa run`, `foa metrics`, `foa plot`, the paper's study (`foa sweep`, config/sweep.yaml) and `foa report`.</description>
  <maintainer email="maintainers@foa-nav.org">FOA navigation maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>foa_bringup</exec_depend>
  <exec_depend>foa_common</exec_depend>
  <exec_depend>foa_model</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>python3-distributed</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
