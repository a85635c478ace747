"""The graph as the runner starts and checks it: its nodes and their processes, the edges
it waits for before the plant starts, and the per-tick topics the bag must hold.

Every executable is resolved through the ament index as ``ros2 run`` does
(:mod:`ftc_bringup.processes`); an edge counts once its publisher reports the subscriptions
matched (docs/graph_contract.md, "Start-up"; :meth:`ftc_bringup.watcher.Watcher.missing_edges`).
"""

from __future__ import annotations

from pathlib import Path

from ftc_bringup.processes import NodeProcess, ros_args
from ftc_ros import runtime, topics

#: (package, executable) of the graph's nodes, in start order: the recorder first, so it
#: sees every topic from the first message; the plant last (it is the clock).
NODES = (
    ("ftc_recording", "recorder"),
    ("fault_injector", "injector"),
    ("ftc_observers", "observer"),
    ("ftc_controller", "controller"),
    ("puma_sim", "plant"),
    ("puma560_description", "state_publisher"),  # /tf and /robot_description for Foxglove
)

#: Node name -> (package, executable) of the graph's processes.
NODE_NAMES = {
    "recorder": NODES[0],
    "fault_injector": NODES[1],
    "ftc_observers": NODES[2],
    "ftc_controller": NODES[3],
    "puma_sim": NODES[4],
    "puma560_state_publisher": NODES[5],
}

#: Process layouts of the graph (``--layout``).
LAYOUTS = ("container", "processes")

#: (topic, minimum publishers, minimum subscribers) once every node is up, recorder included:
#: the one list of the tick's topics (PER_TICK and TICK_ORDER are made from it).
EDGES = (
    (topics.JOINT_STATES, 1, 3),
    (topics.GROUND_TRUTH, 1, 2),
    (topics.CLOCK, 1, 1),
    (topics.TORQUE, 1, 4),
    (topics.FAULT, 1, 2),
    (topics.VELOCITY_ESTIMATE, 1, 2),
    (topics.UNCERTAINTY_ESTIMATE, 1, 2),
    (topics.FAULT_ESTIMATE, 1, 2),
    (topics.TORQUE_FAULT_ESTIMATE, 1, 1),  # the recorder's alone
    (topics.REFERENCE, 1, 1),
)


#: Topics that keep changing while the graph is stopped (not counted for quiescence).
QUIET = (topics.DIAGNOSTICS, "/rosout", "/parameter_events")

#: Topics with one message per tick, so the bag must hold every one: in lockstep all the
#: data topics; in real time the plant's (the others skip the ticks their node missed).
PER_TICK = {
    "lockstep": tuple(topic for topic, _, _ in EDGES),
    "realtime": (topics.JOINT_STATES, topics.GROUND_TRUTH, topics.CLOCK),
}

#: The nodes that publish the per-tick topics, in the order one lockstep tick runs them
#: (docs/graph_contract.md, "One lockstep tick"): the plant's measurement, the observer's
#: estimates, the controller's torque and reference, the injector's fault.
TICK_NODES = ("puma_sim", "ftc_observers", "ftc_controller", "fault_injector")

#: The per-tick topics in the order one lockstep tick publishes them, and their publisher:
#: the topics of EDGES by their publisher's place in the tick, in EDGES' order within one
#: node (what ``stall_reason`` reads to name the first topic behind).
TICK_ORDER = tuple(
    sorted(
        ((topic, topics.PUBLISHER[topic]) for topic, _, _ in EDGES),
        key=lambda sent: TICK_NODES.index(sent[1]),
    )
)


def node_processes(
    layout: str, scenario: Path, process_argv: list, logs: Path, recorder_argv=None
) -> list:
    """The graph's processes, the one hosting the recorder first: one per node, or one
    graph_container hosting all five; each given ``scenario`` (the resolved scenario: every
    node's parameters, the runner's included) as its one parameter file and
    ``process_argv`` (:func:`ftc_ros.runtime.process_argv`) as its process settings.

    A recorder in a process of its own gets ``recorder_argv`` instead (default: normal
    scheduling, no CPU latency request): it must not preempt the loop, and its queues absorb
    a delay (topics.DATA_QOS).
    """
    if recorder_argv is None:
        recorder_argv = runtime.process_argv(process_argv[1], 0, "off")

    def proc(key, args):
        return NodeProcess(*key, args, log_path=logs / f"{key[1]}.log")

    if layout == "processes":
        return [
            proc(
                key,
                [
                    *(recorder_argv if key == NODES[0] else process_argv),
                    *ros_args(None, [scenario]),
                ],
            )
            for key in NODES
        ]
    from ftc_bringup.container import NODES as HOSTED

    return [
        proc(
            ("ftc_bringup", "graph_container"),
            ["--nodes", *HOSTED, *process_argv, *ros_args(None, [scenario])],
        )
    ]
