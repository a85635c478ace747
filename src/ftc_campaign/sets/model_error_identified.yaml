# The diagnosis on arms that are not the controller's model, each identified as a user
# identifies the arm in front of them: eight arms drawn from the typical model error
# (arm_model.model_error: masses, centres of mass, inertias, armature, viscous and Coulomb
# friction, a payload), every run on one of them, and the robust method on each arm takes
# the design identified on fault-free operation of that arm (ftc_analysis.fit_diagnosis
# --model-error typical --model-error-seed <the arm's>, with the options of identify; the
# designs are made before the runs, in the output directory's designs/).  The runs of the
# model_error set's typical half (the same groups, sensors and references), and ten hours
# of fault-free operation.
name: model_error_identified
description: >
  Model error, each arm identified: 600 seeded random runs on eight arms drawn from the
  typical model error, the robust method's design identified on each; quantized and noisy
  sensors; 360 faulty runs of 10 s over every fault class, 240 fault-free runs of 150 s.
seed: 20261224
duration: 10.0
calibration_runs: 3
ctc_nn_every: 0
model_error_arms: 8
identify:
  runs: 10
  hold_out: 10
  duration: 15.0
  amplitude: [0.8, 0.5, 0.5]   # rad, the sets' references' largest per joint
  frequency: [0.05, 0.4]       # Hz
  step_speed: 0.01             # rad/s: a Coulomb step unit per joint
sensors:
  enc18: {class: quantized, counts_per_rev: 262144}   # 2.4e-5 rad per count
  enc16: {class: quantized, counts_per_rev: 65536}    # 9.6e-5 rad per count
  noise5: {class: noisy, noise_std: 1.0e-5}           # rad
  noise4: {class: noisy, noise_std: 1.0e-4}           # rad
trajectories:
  paper: {amplitude: [0.6, 0.4, 0.3], frequency: [0.1, 0.2, 0.3]}
  slow: {amplitude: [0.3, 0.3, 0.2], frequency: [0.05, 0.1, 0.15]}
  wide: {amplitude: [0.8, 0.5, 0.5], frequency: [0.15, 0.25, 0.35]}
groups:
  - name: accel
    mode: random
    samples: 180
    fault_class: [constant, sinusoid]
    joints: [[1], [2], [3], [2, 3]]
    magnitude: {log_uniform: [0.3, 20.0]}       # rad/s^2
    frequency: {uniform: [0.1, 2.0]}            # Hz
    onset: {uniform: [8.6, 9.2]}
    profile: [abrupt, incipient]
    evolution_rate: {log_uniform: [1.0, 20.0]}  # 1/s
    sensor: [enc18, enc16, noise5, noise4]
    trajectory: [paper, slow, wide]
    nn_seed: [0, 1, 2]
    model_error: [typical]
  - name: bias
    mode: random
    samples: 100
    fault_class: [torque_bias]
    joints: [[1], [2], [3], [2, 3]]
    magnitude: {log_uniform: [0.5, 40.0]}       # N*m
    onset: {uniform: [8.6, 9.2]}
    profile: [abrupt, incipient]
    evolution_rate: {log_uniform: [1.0, 20.0]}
    sensor: [enc18, enc16, noise5, noise4]
    trajectory: [paper, slow, wide]
    nn_seed: [0, 1, 2]
    model_error: [typical]
  - name: loe
    mode: random
    samples: 80
    fault_class: [loss_of_effectiveness]
    joints: [[1], [2], [3], [2, 3]]
    magnitude: {uniform: [0.05, 0.8]}           # fraction of the torque lost
    onset: {uniform: [8.6, 9.2]}
    profile: [abrupt, incipient]
    evolution_rate: {log_uniform: [1.0, 20.0]}
    sensor: [enc18, enc16, noise5, noise4]
    trajectory: [paper, slow, wide]
    nn_seed: [0, 1, 2]
    model_error: [typical]
  - name: fault_free
    mode: random
    samples: 240
    duration: [150.0]
    fault_class: [none]
    sensor: [enc18, enc16, noise5, noise4]
    trajectory: [paper, slow, wide]
    nn_seed: [0, 1, 2]
    model_error: [typical]
