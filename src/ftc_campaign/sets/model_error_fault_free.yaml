# Fault-free operation of plants that are not the controller's model: 240 runs of 150 s
# (10 h), each on its own draw of the typical model error (arm_model.model_error), over the
# model_error set's sensors and references.  The robust method takes the design identified
# on fault-free operation of that preset's plants (ftc_observers/data/
# robust_puma560_3dof_typical.yaml); its false-alarm rate here is measured on plants the
# design did not see.  python -m ftc_campaign run model_error_fault_free --methods robust
name: model_error_fault_free
description: >
  Model error, fault-free: 240 seeded random runs of 150 s (10 h), each on a draw of the
  typical model error, quantized and noisy sensors, three references.
seed: 20261224
duration: 150.0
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
  - name: fault_free
    mode: random
    samples: 240
    fault_class: [none]
    sensor: [enc18, enc16, noise5, noise4]
    trajectory: [paper, slow, wide]
    nn_seed: [0, 1, 2]
    model_error: [typical]
