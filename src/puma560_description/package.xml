<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>puma560_description</name>
  <version>0.1.0</version>
  <description>PUMA 560 joints 1-3: URDF in the AKB model frames, and a state publisher for /robot_description and /tf of the measured, true and reference arms.</description>
  <maintainer email="maintainers@ftc-puma.example.org">FTC PUMA maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>tf2_msgs</exec_depend>
  <exec_depend>ftc_ros</exec_depend>
  <exec_depend>ftc_common</exec_depend>
  <exec_depend>puma560_model</exec_depend>
  <exec_depend>arm_model</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-yourdfpy-pip</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
