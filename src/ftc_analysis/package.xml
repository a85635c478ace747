<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ftc_analysis</name>
  <version>0.1.0</version>
  <description>Offline analysis of the FTC graph: the scenario files, the headless loop, bag series, metrics, figures, reports.</description>
  <maintainer email="maintainers@ftc-puma.example.org">FTC PUMA maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>puma560_model</exec_depend>
  <exec_depend>arm_model</exec_depend>
  <exec_depend>ftc_common</exec_depend>
  <exec_depend>ftc_ros</exec_depend>
  <exec_depend>puma_sim</exec_depend>
  <exec_depend>fault_injector</exec_depend>
  <exec_depend>ftc_observers</exec_depend>
  <exec_depend>ftc_controller</exec_depend>
  <exec_depend>ftc_recording</exec_depend>
  <exec_depend>puma560_description</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>
  <exec_depend>python3-mcap-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
