# Parameters of the controller node (ros2 run ftc_controller controller --ros-args --params-file <this>).
# Every entry is documented in the node: ros2 param describe /ftc_controller <name>.
ftc_controller:
  ros__parameters:
    mode: ftc                          # ctc | ctc_nn | ftc  (eq. 24 | + eq. 25 | + eq. 26)
    kp: [100.0, 100.0, 100.0]          # 1/s^2, K_P = omega_n^2, omega_n = 10 rad/s
    kv: [20.0, 20.0, 20.0]             # 1/s,   K_V = 2 omega_n (critically damped)
    torque_limits: [97.6, 186.4, 89.4] # N*m, must match the plant's
    q0: [0.0, 0.0, 0.0]                # rad, start of the reference = the plant's q0
    traj_amplitude: [0.6, 0.4, 0.3]    # rad: q_d = q0 + A (1 - cos(2 pi f t))
    traj_frequency: [0.1, 0.2, 0.3]    # Hz (period 10 s)
    stale_ticks: 5                     # missed ticks before the safe hold
    stale_timeout: 0.5                 # s of wall time a measurement waits for its estimates
    safe_kp: [400.0, 700.0, 120.0]     # N*m/rad
    safe_kd: [80.0, 140.0, 24.0]       # N*m*s/rad
    safe_velocity_filter: 0.005        # s
    resume_blend: 1.0                  # s
    max_estimate: 1000.0               # rad/s, rad/s^2
    diagnostics_period: 0.1            # s of simulation time
