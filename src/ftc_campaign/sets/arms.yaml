# Every shipped arm (the paper's PUMA 560 preset, the six-joint PUMA 560, the Panda, the
# UR5), each on its own scenario file's pose and reference: every fault class on joint 2
# (the paper's on joints 2 and 3), the three sensor classes, fault-free runs per sensor.
# 36 runs of 10 s + 12 calibration runs: a few minutes on two cores.  A torque bias is
# sized per arm (the injector refuses one that would accelerate the arm's lightest link
# beyond the plant's max_fault; a loss of effectiveness likewise).  The robust method on
# an arm other than the preset loads its packaged NN weights
# (python -m ftc_analysis.fit_diagnosis --robot <arm>).
name: arms
description: >
  Arms set: the four shipped arms (puma560_3dof, puma560, panda, ur5), every fault class,
  the three sensor classes, fault-free runs per sensor; each arm on its scenario file.
seed: 560
duration: 10.0
calibration_runs: 1
ctc_nn_every: 0
robot: [puma560_3dof, puma560, panda, ur5]
sensors:
  ideal: {class: noise_free}
  enc: {class: quantized, resolution_rad: 2.4e-5}   # per count, every joint of any arm
  noisy: {class: noisy, noise_std: 2.0e-5}          # rad
trajectories:
  own: {from_scenario: true}   # each arm's scenario reference
groups:
  - name: paper
    fault_class: [paper]
    joints: [[2, 3]]
    onset: [9.0]
    sensor: [ideal]
  - name: accel
    fault_class: [constant, sinusoid]
    joints: [[2]]
    magnitude: [5.0]                  # rad/s^2
    frequency: [0.5]
    onset: [9.0]
    sensor: [ideal]
  - name: accel_noisy
    fault_class: [constant]
    joints: [[3]]
    magnitude: [5.0]
    onset: [9.0]
    sensor: [noisy]
  # Torque faults sized per arm: the largest the injector takes on joint 2 is a loss of
  # 1.0 / 0.88 / 0.095 / 0.037 of the torque limit and a bias of >100 / >100 / 14 / 3.2 N*m
  # on puma560_3dof / puma560 / ur5 / panda.
  - name: loe_puma
    robot: [puma560_3dof, puma560]
    fault_class: [loss_of_effectiveness]
    joints: [[2]]
    magnitude: [0.5]                  # fraction of the torque lost
    onset: [9.0]
    sensor: [enc]
  - name: loe_ur5
    robot: [ur5]
    fault_class: [loss_of_effectiveness]
    joints: [[2]]
    magnitude: [0.08]
    onset: [9.0]
    sensor: [enc]
  - name: loe_panda
    robot: [panda]
    fault_class: [loss_of_effectiveness]
    joints: [[2]]
    magnitude: [0.03]
    onset: [9.0]
    sensor: [enc]
  - name: bias_puma
    robot: [puma560_3dof, puma560]
    fault_class: [torque_bias]
    joints: [[2]]
    magnitude: [20.0]                 # N*m
    onset: [9.0]
    sensor: [enc]
  - name: bias_ur5
    robot: [ur5]
    fault_class: [torque_bias]
    joints: [[2]]
    magnitude: [10.0]
    onset: [9.0]
    sensor: [enc]
  - name: bias_panda
    robot: [panda]
    fault_class: [torque_bias]
    joints: [[2]]
    magnitude: [2.0]
    onset: [9.0]
    sensor: [enc]
  - name: fault_free
    fault_class: [none]
    sensor: [ideal, enc, noisy]
