# The robust method's design for puma560_3dof plants of the model error preset
# typical: python -m ftc_analysis.fit_diagnosis --robot puma560_3dof --model-error typical --runs 20 --hold-out 6 --duration 15 --hidden 80 --amplitude 0.5 --seed 5 --step-speed 0.01
weights_file: nn_weights_puma560_3dof_typical.npz
hidden: 83
diag_model_bound: [0.759, 1.22, 4.25]   # rad/s^2
diag_torque_bound: [2.59, 8.62, 5.02]   # N*m
