<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ftc_campaign</name>
  <version>0.1.0</version>
  <description>Fault-diagnosis campaigns: scenario sets over faults, sensors and trajectories, run headless on Dask, scored per run and per set against a generalized-momentum baseline.</description>
  <maintainer email="maintainers@ftc-puma.example.org">FTC PUMA maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>ftc_controller</exec_depend>
  <exec_depend>arm_model</exec_depend>
  <exec_depend>puma560_model</exec_depend>
  <exec_depend>fault_injector</exec_depend>
  <exec_depend>ftc_observers</exec_depend>
  <exec_depend>ftc_analysis</exec_depend>
  <exec_depend>ftc_common</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-dask-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
