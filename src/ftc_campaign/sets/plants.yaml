# The same runs on two plants: the built-in plant (the controller's own model and RK4) and
# MuJoCo on the PUMA's URDF with what the nominal model leaves out, sized as the typical
# model error preset's middle (arm_model.model_error): viscous damping and Coulomb friction
# (frictionloss, solved by MuJoCo as a constraint) of 1 % of the effort limits 97.6, 186.4,
# 89.4 N m (per rad/s for the damping), 5 % of M_ii(0) = 3.93, 6.77, 1.16 kg m^2 of extra
# armature, and the URDF's joint limits.  Every run has the same draws and seeds on both
# plants; the momentum residuals' thresholds come from calibration runs on each plant, and
# the robust method on MuJoCo takes the design identified on fault-free operation of that
# plant (ftc_analysis.fit_diagnosis --set puma_sim.plant=mujoco ..., the command in the
# design file), as a user identifies the arm in front of them.  Realistic sensors; faulty
# runs of 10 s, fault-free runs of 60 s.
name: plants
description: >
  The built-in plant beside MuJoCo with unmodelled damping, Coulomb friction, armature and
  joint limits: 120 seeded random runs on each, quantized and noisy sensors; 96 faulty
  runs of 10 s over every fault class, 24 fault-free runs of 60 s.
seed: 20261224
duration: 10.0
calibration_runs: 3
ctc_nn_every: 0
plants:
  builtin: {}
  mujoco:
    plant: mujoco
    armature: [0.197, 0.339, 0.058]   # kg m^2, on top of the URDF's
    damping: [0.976, 1.864, 0.894]    # N m s/rad
    frictionloss: [0.976, 1.864, 0.894]  # N m
    joint_limits: true
    design: nn_weights_puma560_3dof_mujoco_plants.yaml
sensors:
  enc18: {class: quantized, counts_per_rev: 262144}   # 2.4e-5 rad per count
  noise5: {class: noisy, noise_std: 1.0e-5}           # rad
trajectories:
  paper: {amplitude: [0.6, 0.4, 0.3], frequency: [0.1, 0.2, 0.3]}
  wide: {amplitude: [0.8, 0.5, 0.5], frequency: [0.15, 0.25, 0.35]}
groups:
  - name: accel
    mode: random
    samples: 48
    fault_class: [constant, sinusoid]
    joints: [[1], [2], [3], [2, 3]]
    magnitude: {log_uniform: [0.3, 20.0]}       # rad/s^2
    frequency: {uniform: [0.1, 2.0]}            # Hz
    onset: {uniform: [8.6, 9.2]}
    profile: [abrupt, incipient]
    evolution_rate: {log_uniform: [1.0, 20.0]}  # 1/s
    sensor: [enc18, noise5]
    trajectory: [paper, wide]
  - name: bias
    mode: random
    samples: 28
    fault_class: [torque_bias]
    joints: [[1], [2], [3], [2, 3]]
    magnitude: {log_uniform: [0.5, 40.0]}       # N*m
    onset: {uniform: [8.6, 9.2]}
    profile: [abrupt, incipient]
    evolution_rate: {log_uniform: [1.0, 20.0]}
    sensor: [enc18, noise5]
    trajectory: [paper, wide]
  - name: loe
    mode: random
    samples: 20
    fault_class: [loss_of_effectiveness]
    joints: [[1], [2], [3], [2, 3]]
    magnitude: {uniform: [0.05, 0.8]}           # fraction of the torque lost
    onset: {uniform: [8.6, 9.2]}
    profile: [abrupt, incipient]
    evolution_rate: {log_uniform: [1.0, 20.0]}
    sensor: [enc18, noise5]
    trajectory: [paper, wide]
  - name: fault_free
    mode: random
    samples: 24
    duration: [60.0]
    fault_class: [none]
    sensor: [enc18, noise5]
    trajectory: [paper, wide]
