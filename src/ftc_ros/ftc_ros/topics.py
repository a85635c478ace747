"""Topic names and QoS of the graph contract (docs/graph_contract.md)."""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

# --- topics of the graph contract (README, "Graph") -------------------------------
JOINT_STATES = "/joint_states"  # sensor_msgs/JointState, positions only
GROUND_TRUTH = "/puma_sim/ground_truth"  # sensor_msgs/JointState, q, qd, applied tau
CLOCK = "/clock"  # rosgraph_msgs/Clock
TORQUE = "/ftc_controller/torque"  # sensor_msgs/JointState, effort = tau (N*m)
REFERENCE = "/ftc_controller/reference"  # sensor_msgs/JointState, q_d, qd_d, qdd_d
FAULT = "/fault_injector/fault"  # std_msgs/Float64MultiArray (rad/s^2)
FAULT_STATE = "/fault_injector/state"  # diagnostic_msgs/DiagnosticStatus-like state
VELOCITY_ESTIMATE = "/ftc_observers/velocity"  # sensor_msgs/JointState, x1_hat, x2_hat
UNCERTAINTY_ESTIMATE = "/ftc_observers/uncertainty"  # std_msgs/Float64MultiArray (rad/s^2)
FAULT_ESTIMATE = "/ftc_observers/fault"  # std_msgs/Float64MultiArray (rad/s^2)
DIAGNOSTICS = "/diagnostics"  # diagnostic_msgs/DiagnosticArray
FAULT_STATUS = "/ftc_observers/fault_status"  # std_msgs/Float64MultiArray, 0/1 per joint (latched)
FAULT_ONSET = (
    "/ftc_observers/fault_onset"  # std_msgs/Float64MultiArray, onset (s) or NaN (latched)
)
#: std_msgs/Float64MultiArray, per joint the time the alarm was raised (s) or NaN (latched):
#: the flag time, on the ``diag_persistence``-th (paper) or ``diag_confirm_ticks``-th
#: (robust) consecutive tick above threshold; FAULT_ONSET dates the fault earlier.
FAULT_FLAG_TIME = "/ftc_observers/fault_flag_time"
#: std_msgs/Float64MultiArray, every tick: torque-space fault estimate M(x̂1) φ̂ (N*m).
TORQUE_FAULT_ESTIMATE = "/ftc_observers/torque_fault"
#: std_msgs/Float64MultiArray, per actuator 0/1, NaN where the method has no actuator-space
#: test (``method: paper``) (latched).
ACTUATOR_STATUS = "/ftc_observers/actuator_status"
#: std_msgs/Float64MultiArray, per actuator onset estimate (s) or NaN (latched).
ACTUATOR_ONSET = "/ftc_observers/actuator_onset"

#: The one node that publishes each topic of the contract (docs/graph_contract.md, "One
#: sender per input"): every receiver refuses, and the runner reports, any other publisher.
PUBLISHER = {
    JOINT_STATES: "puma_sim",
    GROUND_TRUTH: "puma_sim",
    CLOCK: "puma_sim",
    VELOCITY_ESTIMATE: "ftc_observers",
    UNCERTAINTY_ESTIMATE: "ftc_observers",
    FAULT_ESTIMATE: "ftc_observers",
    TORQUE_FAULT_ESTIMATE: "ftc_observers",
    FAULT_STATUS: "ftc_observers",
    FAULT_ONSET: "ftc_observers",
    FAULT_FLAG_TIME: "ftc_observers",
    ACTUATOR_STATUS: "ftc_observers",
    ACTUATOR_ONSET: "ftc_observers",
    TORQUE: "ftc_controller",
    REFERENCE: "ftc_controller",
    FAULT: "fault_injector",
    FAULT_STATE: "fault_injector",
}

#: Reliable, keep-last QoS of the fixed-rate data topics: in lockstep nothing may be lost.
#: The depth is what a publisher keeps for a subscriber that falls behind, and what the
#: recorder's subscriptions keep until its executor takes them: 10,000 samples, 10 s at
#: 1 kHz, 5 s of lockstep at 2,000 ticks/s.  A recorder stalled for 0.5 s lost ~300 ticks
#: of every topic with 100, up to 18 with 1000 once lockstep ran at 1,500 ticks/s, and
#: with 2,000 it lost /clock ticks while it caught up on a loaded machine (the backlog of
#: a topic outgrew the depth); /clock is a plain type, which Fast DDS delivers by data
#: sharing from the publisher's pool of ``depth`` samples (test_reliability_graph,
#: BENCHMARKS.md section 5).
DATA_DEPTH = 10_000
DATA_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=DATA_DEPTH,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
#: Latched state topics (the fault injector's state): late joiners get the last value.
LATCHED_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
