<?xml version="1.0"?>
<!--
  PUMA 560, joints 1-3 (the wrist held at zero), in the link frames of the AKB model
  (Armstrong, Khatib & Burdick 1986, Table A1, modified DH; puma560_model.kinematics).
  Joint i sits at origin xyz = (a_{i-1}, -d_i sin alpha_{i-1}, d_i cos alpha_{i-1}),
  rpy = (alpha_{i-1}, 0, 0) and turns about z: the URDF's link_i is AKB's frame i.
  base_link is on the floor; the shoulder (frame 0) is 0.67183 m above it.
  Joint names are the graph's (/joint_states). Position limits are not the arm's stops
  (the model has none); efforts are the peak torques of puma560_model.limits.
  Visuals are plain shapes: the arm's outline, not its CAD.
-->
<robot name="puma560_3dof">
  <material name="pedestal"><color rgba="0.35 0.35 0.38 1"/></material>
  <material name="link"><color rgba="0.85 0.55 0.15 1"/></material>
  <material name="joint"><color rgba="0.2 0.2 0.22 1"/></material>

  <link name="base_link">
    <visual>
      <origin xyz="0 0 0.335915" rpy="0 0 0"/>
      <geometry><cylinder radius="0.09" length="0.67183"/></geometry>
      <material name="pedestal"/>
    </visual>
  </link>

  <joint name="joint_1" type="revolute">
    <parent link="base_link"/>
    <child link="link_1"/>
    <origin xyz="0 0 0.67183" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14159265" upper="3.14159265" effort="97.6" velocity="3.0"/>
  </joint>

  <link name="link_1">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.1" length="0.12"/></geometry>
      <material name="link"/>
    </visual>
    <visual>
      <origin xyz="0 0.12175 0" rpy="1.57079633 0 0"/>
      <geometry><cylinder radius="0.075" length="0.2435"/></geometry>
      <material name="joint"/>
    </visual>
  </link>

  <joint name="joint_2" type="revolute">
    <parent link="link_1"/>
    <child link="link_2"/>
    <origin xyz="0 0.2435 0" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14159265" upper="3.14159265" effort="186.4" velocity="3.0"/>
  </joint>

  <link name="link_2">
    <visual>
      <origin xyz="0.2159 0 0" rpy="0 0 0"/>
      <geometry><box size="0.5318 0.12 0.09"/></geometry>
      <material name="link"/>
    </visual>
  </link>

  <joint name="joint_3" type="revolute">
    <parent link="link_2"/>
    <child link="link_3"/>
    <origin xyz="0.4318 0 -0.0934" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14159265" upper="3.14159265" effort="89.4" velocity="3.0"/>
  </joint>

  <link name="link_3">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.1"/></geometry>
      <material name="joint"/>
    </visual>
    <visual>
      <origin xyz="-0.01015 -0.21655 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.04" length="0.4331"/></geometry>
      <material name="link"/>
    </visual>
  </link>

  <joint name="wrist" type="fixed">
    <parent link="link_3"/>
    <child link="wrist_center"/>
    <origin xyz="-0.0203 -0.4331 0" rpy="1.5707963267948966 0 0"/>
  </joint>

  <link name="wrist_center">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.05"/></geometry>
      <material name="joint"/>
    </visual>
  </link>
</robot>
