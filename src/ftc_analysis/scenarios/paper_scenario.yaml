# The paper's scenario (Van & Kang, ICIC 2013, Sec. 6): 20 s, noise-free positions, fault
# phi = [0, 6, 4 sin t] rad/s^2 on joints 2 and 3 from T_f = 10 s; the project's default
# diagnosis (ftc_observers.method robust), the paper's with --set ftc_observers.method=paper
# (NN learning in normal operation, 0.2-6.2 s, as in the paper).
# ONE file for the whole graph, in ROS 2's parameter file format (ros2 run <pkg> <exe>
# --ros-args --params-file <this> loads it as it is).  The graph runner and the headless run
# (python -m ftc_analysis.paper) check every section and value against the nodes' parameter
# tables before anything starts (docs/parameters.md); the runner then gives the nodes the
# file resolved, with its --set overrides and the tables' types.  Parameters not given take
# the node's defaults.
puma_sim:
  ros__parameters:
    rate: 1000.0                       # Hz, graph tick 1 ms
    timing: lockstep
    internal_step: 0.0001              # s, RK4
    uncertainty_scale: 1.0             # eq. 27
    torque_limits: [97.6, 186.4, 89.4] # N*m
    q0: [0.0, 0.0, 0.0]                # rad
    qd0: [0.0, 0.0, 0.0]               # rad/s
    noise_std: 0.0                     # the paper's simulation is noise-free
    duration: 20.0                     # s of simulation time
    wait_for_fault: true
fault_injector:
  ros__parameters:
    arm_on_start: true
    torque_limits: [97.6, 186.4, 89.4]
    fault.shape: paper                 # phi = [0, 6, 4 sin(t)] rad/s^2
    fault.joints: [2, 3]               # "occurs in the second and third joints"
    fault.profile: abrupt
    fault.onset: 10.0                  # s
ftc_observers:
  ros__parameters:
    rate: 1000.0
    timing: lockstep
    # The diagnosis: robust (the project's default: extended-state observer designed for
    # puma_sim's sensor, pretrained NN, noise-model thresholds; ftc_observers README) or
    # paper (the paper's method as printed: --set ftc_observers.method=paper; the
    # parameters below from scheme to learning_duration are its own).
    method: robust
    scheme: implicit                   # set-valued super-twisting (see ftc_observers README)
    alpha: 12.0                        # paper
    lambda: 8.0                        # paper (printed as beta)
    filter_time_constant: 0.002        # s, paper's a
    hidden: 20                         # paper
    rho: [5.0, 0.03, 5.0, 0.03]        # paper
    # NN choices the paper leaves free (measured in src/ftc_observers/README.md):
    nn_k: [1.2, 1.2, 1.2]              # 1/s; in-run learning must track Delta within 6 s
    nn_input_scale: [0.5, 0.5, 50.0]   # rad, rad/s, N*m
    nn_init_scale: 3.0                 # V(0) ~ U[-3, 3], seed nn_seed = 0
    learning_start: 0.2                # s
    learning_duration: 6.0             # s; frozen from 6.2 s, diagnosis armed at 8.2 s < T_f
    weights_file: ""                   # python -m ftc_analysis.paper --pretrain 60 writes one
ftc_controller:
  ros__parameters:
    mode: ftc                          # the headless report runs ctc, ctc_nn and ftc
    kp: [100.0, 100.0, 100.0]
    kv: [20.0, 20.0, 20.0]
    torque_limits: [97.6, 186.4, 89.4]
    q0: [0.0, 0.0, 0.0]
    traj_amplitude: [0.6, 0.4, 0.3]
    traj_frequency: [0.1, 0.2, 0.3]
