# Parameters of the plant node (ros2 run puma_sim plant --ros-args --params-file <this>).
# Every entry is documented in the node: ros2 param describe /puma_sim <name>.
puma_sim:
  ros__parameters:
    rate: 1000.0              # Hz, graph rate
    timing: lockstep          # lockstep | realtime
    internal_step: 0.0001     # s, RK4 step
    uncertainty_scale: 1.0    # eq. 27 (1 = paper, 0 = off)
    torque_limits: [97.6, 186.4, 89.4]   # N*m
    q0: [0.0, 0.0, 0.0]       # rad
    qd0: [0.0, 0.0, 0.0]      # rad/s
    noise_std: 0.0            # rad
    quantization: 0.0         # rad/count
    noise_seed: 0
    max_speed: 100.0          # rad/s
    max_fault: 1000.0         # rad/s^2
    duration: 0.0             # s of simulation time, 0 = until shut down
    wait_for_fault: false
    autostart: true
    start_subscribers: 1
