# The paper's one scenario: phi = [0, 6, 4 sin t] rad/s^2 on joints 2 and 3 at 10 s,
# noise-free sensor, the paper scenario's trajectory, 20 s.
name: paper
description: The paper's scenario (Van & Kang, ICIC 2013, Sec. 6), one run.
seed: 2013
duration: 20.0
calibration_runs: 2
ctc_nn_every: 1
sensors:
  ideal: {class: noise_free}
trajectories:
  paper: {amplitude: [0.6, 0.4, 0.3], frequency: [0.1, 0.2, 0.3]}
groups:
  - name: paper
    fault_class: [paper]
    joints: [[2, 3]]
    onset: [10.0]
