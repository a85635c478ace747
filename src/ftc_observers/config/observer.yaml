# Parameters of the observer node (ros2 run ftc_observers observer --ros-args --params-file <this>).
# Every entry is documented in the node: ros2 param describe /ftc_observers <name>.
ftc_observers:
  ros__parameters:
    rate: 1000.0                 # Hz, graph rate
    timing: lockstep             # lockstep | realtime
    method: robust               # robust (default) | paper (the paper's preset)
    sensor_preset: none          # robust: the sensor designed for (none: the two below)
    sensor_noise_std: 0.0        # rad
    sensor_resolution: [0.0, 0.0, 0.0]  # rad per count
    scheme: implicit             # implicit (set-valued) | explicit (paper's Euler with sign())
    alpha: 12.0                  # rad/s^2, eq. 15 (paper)
    lambda: 8.0                  # rad^0.5/s, eq. 15 (paper)
    filter_time_constant: 0.002  # s, eq. 21 (paper)
    hidden: 20                   # NN hidden units (paper)
    rho: [5.0, 0.03, 5.0, 0.03]  # eq. 10-11 (paper)
    nn_k: [3.0, 3.0, 3.0]        # 1/s, A = -diag(k), eq. 8
    nn_input_scale: [0.5, 0.5, 50.0]    # rad, rad/s, N*m (README: measured choice)
    nn_init_scale: 3.0           # V(0) ~ U[-3, 3] (README: measured choice)
    nn_seed: 0
    learning_start: 0.2          # s
    learning_duration: 6.0       # s; then the weights freeze (eq. 13-14)
    weights_file: ""             # .npz to load at start (frozen); "" = learn
    save_weights_file: ""        # ~/save_weights target; "" = weights_file
    save_weights_on_exit: false
    diag_startup_time: 0.5       # s
    diag_calibration_time: 2.0   # s
    diag_factor: 2.0
    diag_floor: 0.1              # rad/s^2
    diag_persistence: 5          # ticks
