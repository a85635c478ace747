# The robust method's design for puma560_3dof plants of the model error preset
# typical: python -m ftc_analysis.fit_diagnosis --robot puma560_3dof --model-error typical --runs 30 --hold-out 20 --duration 15 --hidden 80 --amplitude 0.8 --frequency 0.05,0.4 --seed 5 --margin 1.25 --step-speed 0.01
weights_file: nn_weights_puma560_3dof_typical.npz
hidden: 83
diag_model_bound: [1.05, 1.48, 4.12]   # rad/s^2
diag_torque_bound: [4.43, 12.6, 4.93]   # N*m
