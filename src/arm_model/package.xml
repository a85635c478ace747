<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>arm_model</name>
  <version>0.1.0</version>
  <description>Serial robot arms from their URDF: compiled rigid-body kernels (RNEA, CRBA, Coriolis matrix, forward dynamics and kinematics) for any number of joints, and the shipped arms (Panda, UR5, PUMA 560); ROS-free.</description>
  <maintainer email="maintainers@ftc-puma.example.org">FTC PUMA maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>puma560_model</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>pinocchio</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
