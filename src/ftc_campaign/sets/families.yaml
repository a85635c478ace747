# Reference families with realistic sensors: point-to-point minimum-jerk moves with rests,
# pick-and-place cycles and random splines (two variants each), beside the paper's cosine,
# with the two encoder resolutions and the two noise levels of the standard set.  Faulty
# runs of 13 s over every fault class, the onset anywhere in [8.6, 11.5] s (at rest, in a
# move, at a reversal); 130 fault-free runs of 150 s: 5.4 h monitored by the robust method
# (armed from 0.5 s).  Every reference spans about 150 s (generated lengths 145.8-152.5 s;
# at rest at q0 after its end).
name: families
description: >
  Reference families: 690 seeded random runs (point-to-point moves with rests,
  pick-and-place cycles, random splines and the paper's cosine; two encoder resolutions and
  two Gaussian noise levels; 560 faulty runs of 13 s over every fault class, 130 fault-free
  runs of 150 s).
seed: 20261222
duration: 13.0
calibration_runs: 3
ctc_nn_every: 0
sensors:
  enc18: {class: quantized, counts_per_rev: 262144}   # 2.4e-5 rad per count
  enc16: {class: quantized, counts_per_rev: 65536}    # 9.6e-5 rad per count
  noise5: {class: noisy, noise_std: 1.0e-5}           # rad
  noise4: {class: noisy, noise_std: 1.0e-4}           # rad
trajectories:
  cosine: {amplitude: [0.6, 0.4, 0.3], frequency: [0.1, 0.2, 0.3]}
  # 60 moves of 2 s, 0.5 s at rest after each: 150 s
  p2p_short_rests: {family: point_to_point, seed: 1, moves: 60, move_time: 2.0, rest: 0.5, span: 0.5}
  # 50 moves of 1.2 s, 1.8 s at rest after each: 150 s
  p2p_long_rests: {family: point_to_point, seed: 2, moves: 50, move_time: 1.2, rest: 1.8, span: 0.4}
  # 23 cycles of 7 moves of 0.8 s and two dwells of 0.45 s: 149.5 s
  pick_place: {family: pick_and_place, cycles: 23, move_time: 0.8, dwell: 0.45}
  # 18 cycles of 7 moves of 1 s and two dwells of 0.55 s, wider poses: 145.8 s
  pick_place_wide: {family: pick_and_place, cycles: 18, pick: [0.7, 0.4, -0.4], place: [-0.7, 0.4, -0.4], lift: [0.0, -0.3, 0.3], move_time: 1.0, dwell: 0.55}
  # 100 knots 1.5 s apart: 151.5 s
  spline: {family: spline, seed: 5, knots: 100, knot_time: 1.5, span: 0.5}
  # 60 knots 2.5 s apart: 152.5 s
  spline_slow: {family: spline, seed: 6, knots: 60, knot_time: 2.5, span: 0.6}
groups:
  - name: accel
    mode: random
    samples: 240
    fault_class: [constant, sinusoid]
    joints: [[1], [2], [3], [2, 3]]
    magnitude: {log_uniform: [0.3, 20.0]}       # rad/s^2
    frequency: {uniform: [0.1, 2.0]}            # Hz
    onset: {uniform: [8.6, 11.5]}
    profile: [abrupt, incipient]
    evolution_rate: {log_uniform: [1.0, 20.0]}  # 1/s
    sensor: [enc18, enc16, noise5, noise4]
    trajectory: [cosine, p2p_short_rests, p2p_long_rests, pick_place, pick_place_wide, spline, spline_slow]
    nn_seed: [0, 1, 2]
  - name: paper
    mode: random
    samples: 40
    fault_class: [paper]
    joints: [[2, 3]]
    onset: {uniform: [8.6, 11.5]}
    profile: [abrupt, incipient]
    evolution_rate: {log_uniform: [1.0, 20.0]}
    sensor: [enc18, enc16, noise5, noise4]
    trajectory: [cosine, p2p_short_rests, p2p_long_rests, pick_place, pick_place_wide, spline, spline_slow]
    nn_seed: [0, 1, 2]
  - name: bias
    mode: random
    samples: 160
    fault_class: [torque_bias]
    joints: [[1], [2], [3], [2, 3]]
    magnitude: {log_uniform: [0.5, 40.0]}       # N*m
    onset: {uniform: [8.6, 11.5]}
    profile: [abrupt, incipient]
    evolution_rate: {log_uniform: [1.0, 20.0]}
    sensor: [enc18, enc16, noise5, noise4]
    trajectory: [cosine, p2p_short_rests, p2p_long_rests, pick_place, pick_place_wide, spline, spline_slow]
    nn_seed: [0, 1, 2]
  - name: loe
    mode: random
    samples: 120
    fault_class: [loss_of_effectiveness]
    joints: [[1], [2], [3], [2, 3]]
    magnitude: {uniform: [0.05, 0.8]}           # fraction of the torque lost
    onset: {uniform: [8.6, 11.5]}
    profile: [abrupt, incipient]
    evolution_rate: {log_uniform: [1.0, 20.0]}
    sensor: [enc18, enc16, noise5, noise4]
    trajectory: [cosine, p2p_short_rests, p2p_long_rests, pick_place, pick_place_wide, spline, spline_slow]
    nn_seed: [0, 1, 2]
  - name: fault_free
    mode: random
    samples: 130
    duration: [150.0]
    fault_class: [none]
    sensor: [enc18, enc16, noise5, noise4]
    trajectory: [cosine, p2p_short_rests, p2p_long_rests, pick_place, pick_place_wide, spline, spline_slow]
    nn_seed: [0, 1, 2]
