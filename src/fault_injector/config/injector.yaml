# fault_injector parameters: the paper's test case (Van & Kang 2013, Sec. 5),
# phi = [0, 6, 4 sin(t)] rad/s^2 from T_f = 10 s, abrupt.
#
# arm_on_start: true arms this fault when the node starts, so the scenario runs unattended;
# with false the fault waits for `inject_fault` / `ros2 service call /fault_injector/inject`.
/fault_injector:
  ros__parameters:
    robot: puma560_3dof                  # the paper's PUMA 560 joints 1-3 (sizes every list)
    arm_on_start: false
    torque_limits: [97.6, 186.4, 89.4]   # N*m, must match the plant's
    max_fault: 1000.0                    # rad/s^2, the plant's max_fault
    fault.shape: paper
    fault.joints: [1, 2, 3]              # the preset's joint 1 component is 0
    fault.magnitude: [0.0, 0.0, 0.0]     # unused by the paper preset
    fault.frequency: [0.0, 0.0, 0.0]
    fault.phase: [0.0, 0.0, 0.0]
    fault.profile: abrupt
    fault.evolution_rate: [1.0, 1.0, 1.0]
    fault.onset: 10.0                    # s; not the default -1 (= at injection): the paper T_f
