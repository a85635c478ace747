# A paper-like scenario on the Universal Robots UR5 (6 joints, arm_model robot `ur5`): 20 s from
# the pose q0, noise-free positions, the paper's fault shape phi = [0, 6, 4 sin t] rad/s^2 on
# joints 2 and 3 from T_f = 10 s, the paper's method (in-run NN learning 0.2-6.2 s); the robust
# method with --set ftc_observers.method=robust (its weights and bounds fitted for this arm).
# Torque limits are the URDF's effort limits; the reference stays within the joint limits.
puma_sim:
  ros__parameters:
    robot: ur5
    rate: 1000.0
    timing: lockstep
    internal_step: 0.0001
    uncertainty_scale: 1.0              # the sidecar's eq. 27-form uncertainty
    torque_limits: [150.0, 150.0, 150.0, 28.0, 28.0, 28.0]   # N*m, URDF effort limits
    q0: [0.0, -1.6, 1.6, -1.6, -1.6, 0.0]
    qd0: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    noise_std: 0.0
    duration: 20.0
    wait_for_fault: true
fault_injector:
  ros__parameters:
    robot: ur5
    arm_on_start: true
    torque_limits: [150.0, 150.0, 150.0, 28.0, 28.0, 28.0]
    fault.shape: paper
    fault.joints: [2, 3]
    fault.profile: abrupt
    fault.onset: 10.0
ftc_observers:
  ros__parameters:
    robot: ur5
    rate: 1000.0
    timing: lockstep
    method: paper
    scheme: implicit
    alpha: 12.0
    lambda: 8.0
    filter_time_constant: 0.002
    hidden: 20
    rho: [5.0, 0.03, 5.0, 0.03]
    nn_k: [1.2, 1.2, 1.2, 1.2, 1.2, 1.2]
    nn_input_scale: [0.5, 0.5, 50.0]
    nn_init_scale: 3.0
    learning_start: 0.2
    learning_duration: 6.0
    # The robust method's residual bounds (method robust; not used by the paper's method), from
    # python -m ftc_analysis.fit_diagnosis --robot ur5 (with the packaged NN weights it wrote).
    diag_model_bound: [0.592, 0.521, 1.33, 1.17, 1.18, 0.823]   # rad/s^2
    diag_torque_bound: [1.53, 0.808, 0.683, 0.173, 0.265, 0.00771]  # N*m
ftc_controller:
  ros__parameters:
    robot: ur5
    mode: ftc
    kp: [100.0, 100.0, 100.0, 100.0, 100.0, 100.0]
    kv: [20.0, 20.0, 20.0, 20.0, 20.0, 20.0]
    torque_limits: [150.0, 150.0, 150.0, 28.0, 28.0, 28.0]
    q0: [0.0, -1.6, 1.6, -1.6, -1.6, 0.0]
    traj_amplitude: [0.4, 0.3, 0.3, 0.3, 0.4, 0.4]   # rad
    traj_frequency: [0.1, 0.2, 0.3, 0.1, 0.2, 0.2]  # Hz
    # Safe hold without fresh estimates: PD about the held pose, about 100 M(q0)_ii.
    safe_kp: [100.0, 260.0, 85.0, 24.0, 25.0, 2.0]   # N*m/rad
    safe_kd: [20.0, 52.0, 17.0, 4.8, 5.0, 0.4]   # N*m*s/rad
