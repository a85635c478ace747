# About 20 short runs over every fault class and sensor class: seconds per run.
name: smoke
description: Smoke set — every fault class, the three sensor classes, fault-free runs.
seed: 7
duration: 10.0
calibration_runs: 1
ctc_nn_every: 4
sensors:
  ideal: {class: noise_free}
  enc: {class: quantized, counts_per_rev: 262144}   # 2.4e-5 rad per count
  noisy: {class: noisy, noise_std: 2.0e-5}          # rad
trajectories:
  paper: {amplitude: [0.6, 0.4, 0.3], frequency: [0.1, 0.2, 0.3]}
  slow: {amplitude: [0.3, 0.3, 0.2], frequency: [0.05, 0.1, 0.15]}
groups:
  - name: accel
    fault_class: [paper, constant, sinusoid]
    joints: [[2]]
    magnitude: [5.0]
    frequency: [0.5]
    onset: [9.0]
    sensor: [ideal, noisy]
  - name: actuator
    fault_class: [torque_bias, loss_of_effectiveness]
    joints: [[1]]
    magnitude: [0.3]
    onset: [9.0]
    profile: [abrupt, incipient]
    evolution_rate: [5.0]
    sensor: [enc]
  - name: bias
    mode: random
    samples: 6
    fault_class: [torque_bias]
    joints: [[1], [2], [3], [2, 3]]
    magnitude: {uniform: [10.0, 30.0]}
    onset: {uniform: [8.8, 9.2]}
    sensor: [ideal, enc, noisy]
    trajectory: [paper, slow]
  - name: fault_free
    fault_class: [none]
    sensor: [ideal, enc, noisy]
