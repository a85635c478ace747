# Three short runs of two arms (the PUMA preset and the UR5): a test's set.  A constant
# fault on joint 3 of both arms and a fault-free run of the UR5, each arm on its own
# scenario file's reference.
name: arms_tiny
description: Two arms (puma560_3dof, ur5), a constant fault and a fault-free run; seconds per run.
seed: 3
duration: 9.5
calibration_runs: 1
ctc_nn_every: 0
robot: [puma560_3dof, ur5]
sensors:
  ideal: {class: noise_free}
trajectories:
  own: {from_scenario: true}
groups:
  - name: constant
    fault_class: [constant]
    joints: [[3]]
    magnitude: [6.0]
    onset: [9.0]
  - name: fault_free
    robot: [ur5]
    fault_class: [none]
