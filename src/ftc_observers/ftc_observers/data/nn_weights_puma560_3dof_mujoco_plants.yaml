# The robust method's design for puma560_3dof plants of the model error preset ideal, with puma_sim.plant=mujoco, puma_sim.mujoco_armature=[0.197,0.339,0.058], puma_sim.mujoco_damping=[0.976,1.864,0.894], puma_sim.mujoco_frictionloss=[0.976,1.864,0.894], puma_sim.mujoco_joint_limits=true, from:
# python -m ftc_analysis.fit_diagnosis --robot puma560_3dof --model-error ideal --runs 20 --hold-out 12 --duration 15 --hidden 80 --amplitude 0.8,0.5,0.5 --frequency 0.05,0.4 --seed 5 --margin 1.25 --step-speed 0.01 --set puma_sim.plant=mujoco --set puma_sim.mujoco_armature=[0.197,0.339,0.058] --set puma_sim.mujoco_damping=[0.976,1.864,0.894] --set puma_sim.mujoco_frictionloss=[0.976,1.864,0.894] --set puma_sim.mujoco_joint_limits=true
weights_file: nn_weights_puma560_3dof_mujoco_plants.npz
hidden: 83
diag_model_bound: [1.08, 1.03, 2.19]   # rad/s^2
diag_torque_bound: [4.21, 6.41, 2.46]   # N*m
