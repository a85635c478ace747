# Ten hours of fault-free operation: the false-alarm rate of every method, over the five
# sensors of the standard set, eight references and three NN seeds.  250 runs of 150 s:
# 10.4 h monitored by methods armed from 0.5 s (robust, momentum_tuned), 9.8 h by those
# armed at 8.2 s.
name: fault_free
description: >
  Fault-free set: 250 seeded random runs of 150 s (five sensors: noise-free, two encoder
  resolutions, two Gaussian noise levels; eight references; three NN seeds), for the
  false-alarm rate over ten hours.
seed: 20261215
duration: 150.0
calibration_runs: 3
ctc_nn_every: 0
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
  fast_small: {amplitude: [0.2, 0.2, 0.2], frequency: [0.3, 0.35, 0.35]}
  shoulder: {amplitude: [0.8, 0.2, 0.2], frequency: [0.12, 0.05, 0.08]}
  elbow: {amplitude: [0.2, 0.3, 0.8], frequency: [0.05, 0.15, 0.3]}
  mixed: {amplitude: [0.5, 0.6, 0.4], frequency: [0.23, 0.07, 0.17]}
  wrist_still: {amplitude: [0.7, 0.7, 0.0], frequency: [0.2, 0.13, 0.0]}
groups:
  - name: fault_free
    mode: random
    samples: 250
    fault_class: [none]
    sensor: [ideal, enc18, enc16, noise5, noise4]
    trajectory: [paper, slow, wide, fast_small, shoulder, elbow, mixed, wrist_still]
    nn_seed: [0, 1, 2]
