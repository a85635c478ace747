# Universal Robots UR5 (arm_model sidecar; units in src/arm_model/README.md).
source: >-
  ros-industrial universal_robot ur_description (kinetic-devel), ur5_robot.urdf.xacro, as
  expanded in example-robot-data 6.0.0 robots/ur_description/urdf/ur5_robot.urdf
license: BSD
base_link: base_link
tip_link: tool0
gravity: [0.0, 0.0, -9.81]
# Not published with the URDF: zero (the nominal model has no rotor inertia or friction).
armature: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
viscous_friction: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
coulomb_friction: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
# Modelling error of the paper's eq. 27 form, sized in acceleration as the PUMA preset's (as
# the Panda's): viscous and amplitude 0.5 M_ii(q_home) per joint (the UR5's inertias at
# q = [0, -1.571, 1.571, -1.571, -1.571, 0], 0.017-2.6 kg m^2), frequencies 3, 2, 1.
uncertainty:
  viscous: [0.52, 1.31, 0.43, 0.12, 0.13, 0.0086]
  amplitude: [0.52, 1.31, 0.43, 0.12, 0.13, 0.0086]
  frequency: [3.0, 2.0, 1.0, 3.0, 2.0, 1.0]
