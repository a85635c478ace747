# A paper-like scenario on the Franka Emika Panda (7 joints, arm_model robot `panda`): 20 s from
# the ready pose, noise-free positions, the paper's fault shape phi = [0, 6, 4 sin t] rad/s^2 on
# joints 2 and 3 from T_f = 10 s, the paper's method (in-run NN learning 0.2-6.2 s); the robust
# method with --set ftc_observers.method=robust (its weights and bounds fitted for this arm).
# Torque limits are the URDF's effort limits; the reference stays within the joint limits.
puma_sim:
  ros__parameters:
    robot: panda
    rate: 1000.0
    timing: lockstep
    internal_step: 0.0001
    uncertainty_scale: 1.0              # the panda sidecar's eq. 27-form uncertainty
    torque_limits: [87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0]   # N*m, URDF effort limits
    q0: [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]           # rad, the ready pose
    qd0: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    noise_std: 0.0
    duration: 20.0
    wait_for_fault: true
fault_injector:
  ros__parameters:
    robot: panda
    arm_on_start: true
    torque_limits: [87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0]
    fault.shape: paper
    fault.joints: [2, 3]
    fault.profile: abrupt
    fault.onset: 10.0
ftc_observers:
  ros__parameters:
    robot: panda
    rate: 1000.0
    timing: lockstep
    method: paper
    scheme: implicit
    alpha: 12.0
    lambda: 8.0
    filter_time_constant: 0.002
    hidden: 20
    rho: [5.0, 0.03, 5.0, 0.03]
    nn_k: [1.2, 1.2, 1.2, 1.2, 1.2, 1.2, 1.2]
    nn_input_scale: [0.5, 0.5, 50.0]
    nn_init_scale: 3.0
    learning_start: 0.2
    learning_duration: 6.0
    # The robust method's residual bounds (method robust; not used by the paper's method), from
    # python -m ftc_analysis.fit_diagnosis --robot panda --amplitude 0.3 (with the packaged NN
    # weights it wrote).  References of up to 0.5 rad (the default) take joint 2 through 0,
    # where joints 1 and 3 are coaxial: their difference mode has little inertia, the
    # uncertainty drives it hard, and the bounds of joints 1 and 3 grew to 16 rad/s^2.
    diag_model_bound: [3.4, 0.409, 3.22, 0.484, 0.874, 1.32, 1.34]   # rad/s^2
    diag_torque_bound: [1.04, 0.538, 0.757, 0.419, 0.0373, 0.0495, 0.00746]  # N*m
ftc_controller:
  ros__parameters:
    robot: panda
    mode: ftc
    kp: [100.0, 100.0, 100.0, 100.0, 100.0, 100.0, 100.0]
    kv: [20.0, 20.0, 20.0, 20.0, 20.0, 20.0, 20.0]
    torque_limits: [87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0]
    q0: [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
    traj_amplitude: [0.3, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3]        # rad, within the fit_diagnosis range
    traj_frequency: [0.1, 0.2, 0.3, 0.15, 0.25, 0.2, 0.3]      # Hz
    # Safe hold without fresh estimates: PD about the held pose, about 100 M(q0)_ii.
    safe_kp: [50.0, 150.0, 90.0, 80.0, 5.0, 5.0, 2.0]          # N*m/rad
    safe_kd: [10.0, 30.0, 18.0, 16.0, 1.0, 1.0, 0.4]           # N*m*s/rad
