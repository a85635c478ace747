<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ftc_ros</name>
  <version>0.1.0</version>
  <description>Shared ROS 2 plumbing of the FTC graph: topic names and QoS, CDR codec, validation, diagnostics instrumentation, parameter declaration, process runtime, service client.</description>
  <maintainer email="maintainers@ftc-puma.example.org">FTC PUMA maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>puma560_model</exec_depend>
  <exec_depend>arm_model</exec_depend>
  <exec_depend>ftc_common</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
