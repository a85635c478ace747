# The diagnosis when the plant is not the controller's model: every run's plant is either
# the nominal model (ideal) or a draw of the typical model error (arm_model.model_error:
# masses ±5 %, centres of mass ±1 cm, inertias ±10 %, armature, viscous and Coulomb
# friction, a payload), each run its own draw.  The robust method takes, for the typical
# plants, the design identified on fault-free operation of that preset's plants
# (ftc_analysis.fit_diagnosis --model-error typical; ftc_observers/data/
# robust_puma560_3dof_typical.yaml); the momentum residuals take their thresholds from
# calibration runs of each preset's plants (each typical one its own draw).  Realistic
# sensors (two encoder resolutions, two noise levels); faulty runs of 10 s over every
# fault class, fault-free runs of 150 s.
name: model_error
description: >
  Model error: 420 seeded random runs on the nominal plant (ideal) or a draw of the
  typical model error (masses, centres of mass, inertias, armature, friction, a payload),
  quantized and noisy sensors; 360 faulty runs of 10 s over every fault class, 60
  fault-free runs of 150 s.
seed: 20261223
duration: 10.0
calibration_runs: 3
ctc_nn_every: 0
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
    model_error: [ideal, typical]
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
    model_error: [ideal, typical]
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
    model_error: [ideal, typical]
  - name: fault_free
    mode: random
    samples: 60
    duration: [150.0]
    fault_class: [none]
    sensor: [enc18, enc16, noise5, noise4]
    trajectory: [paper, slow, wide]
    nn_seed: [0, 1, 2]
    model_error: [ideal, typical]
