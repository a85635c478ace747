# Franka Emika Panda without the hand (arm_model sidecar; units in src/arm_model/README.md).
source: >-
  franka_ros franka_description (noetic-devel), panda.urdf.xacro, as expanded in
  example-robot-data 6.0.0 robots/panda_description/urdf/panda.urdf; hand and fingers removed
license: Apache-2.0
base_link: panda_link0
tip_link: panda_link8
gravity: [0.0, 0.0, -9.81]
# Not published with the URDF: zero (the nominal model has no rotor inertia or friction).
armature: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
viscous_friction: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
coulomb_friction: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
# Modelling error of the paper's eq. 27 form, sized in acceleration as the PUMA preset's (RMS
# 0.1-0.5 rad/s^2 there): viscous and amplitude 0.5 M_ii(q_ready) per joint (the Panda's
# inertias at the ready pose q = [0, -0.785, 0, -2.356, 0, 1.571, 0.785], 0.005-1.45 kg m^2),
# frequencies 3, 2, 1.  Sized as 1 % of the effort limits instead (the PUMA's ratio in
# torque), the wrist's 0.12 N m on its 0.005 kg m^2 gave 24 rad/s^2 and, through M^-1, an
# uncertainty of 2-10 rad/s^2 RMS on every joint.
uncertainty:
  viscous: [0.23, 0.72, 0.44, 0.39, 0.014, 0.017, 0.0025]
  amplitude: [0.23, 0.72, 0.44, 0.39, 0.014, 0.017, 0.0025]
  frequency: [3.0, 2.0, 1.0, 3.0, 2.0, 1.0, 3.0]
