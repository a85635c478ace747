# The standard campaign: 2,050 runs of 10 s over every fault class, one or two faulty
# joints/actuators, abrupt and incipient profiles, three trajectories, three NN seeds,
# and five sensors of the three sensor classes; 300 fault-free runs for the false alarms.
# The diagnosis is armed at 8.2 s (NN learning 0.2-6.2 s, calibration 6.2-8.2 s), so the
# onsets fall in [8.6, 9.2] s.
name: standard
description: >
  Standard set: 2,050 seeded random runs of 10 s (every fault class, abrupt and incipient,
  five sensors: noise-free, two encoder resolutions, two Gaussian noise levels; 300
  fault-free runs).
seed: 20130826
duration: 10.0
calibration_runs: 3
ctc_nn_every: 20
sensors:
  ideal: {class: noise_free}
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
    samples: 700
    fault_class: [constant, sinusoid]
    joints: [[1], [2], [3], [2, 3]]
    magnitude: {log_uniform: [0.3, 20.0]}       # rad/s^2
    frequency: {uniform: [0.1, 2.0]}            # Hz
    onset: {uniform: [8.6, 9.2]}
    profile: [abrupt, incipient]
    evolution_rate: {log_uniform: [1.0, 20.0]}  # 1/s
    sensor: [ideal, enc18, enc16, noise5, noise4]
    trajectory: [paper, slow, wide]
    nn_seed: [0, 1, 2]
  - name: paper
    mode: random
    samples: 150
    fault_class: [paper]
    joints: [[2, 3]]
    onset: {uniform: [8.6, 9.2]}
    profile: [abrupt, incipient]
    evolution_rate: {log_uniform: [1.0, 20.0]}
    sensor: [ideal, enc18, enc16, noise5, noise4]
    trajectory: [paper, slow, wide]
    nn_seed: [0, 1, 2]
  - name: bias
    mode: random
    samples: 500
    fault_class: [torque_bias]
    joints: [[1], [2], [3], [2, 3]]
    magnitude: {log_uniform: [0.5, 40.0]}       # N*m
    onset: {uniform: [8.6, 9.2]}
    profile: [abrupt, incipient]
    evolution_rate: {log_uniform: [1.0, 20.0]}
    sensor: [ideal, enc18, enc16, noise5, noise4]
    trajectory: [paper, slow, wide]
    nn_seed: [0, 1, 2]
  - name: loe
    mode: random
    samples: 400
    fault_class: [loss_of_effectiveness]
    joints: [[1], [2], [3], [2, 3]]
    magnitude: {uniform: [0.05, 0.8]}           # fraction of the torque lost
    onset: {uniform: [8.6, 9.2]}
    profile: [abrupt, incipient]
    evolution_rate: {log_uniform: [1.0, 20.0]}
    sensor: [ideal, enc18, enc16, noise5, noise4]
    trajectory: [paper, slow, wide]
    nn_seed: [0, 1, 2]
  - name: fault_free
    mode: random
    samples: 300
    fault_class: [none]
    sensor: [ideal, enc18, enc16, noise5, noise4]
    trajectory: [paper, slow, wide]
    nn_seed: [0, 1, 2]
