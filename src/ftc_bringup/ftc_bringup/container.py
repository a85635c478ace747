"""graph_container: the graph's nodes in one process, on one executor.

The plant, fault injector, observer and controller (and, with ``--nodes ... recorder``, the
recorder) are the same node classes their own executables run, with the same names, topics,
services and parameters; only the process is shared.  Messages between them still go
through the middleware (DDS delivers them within the process instead of through shared
memory between processes), so every topic is on the ROS graph, where any other node or
recorder sees it as before.

Why: on a 2-core machine the per-message cost of crossing processes (wake-ups, shared
memory, semaphores) dominates the tick; one process removes it.  A recorder in another
process costs each publisher that crossing for every message; hosted here (the runner's
default, as rosbag2's recorder can be loaded into a component container) it takes the
messages within the process and writes them from a writer process of its own
(:mod:`ftc_recording.bag_pipe`).  BENCHMARKS.md compares the layouts.  Run it as ROS 2 runs
any node executable::

    ros2 run ftc_bringup graph_container --ros-args --params-file paper_scenario.yaml
    ros2 run ftc_bringup graph_container --nodes recorder injector observer controller plant \
        --ros-args --params-file paper_scenario.yaml -p output:=bags/run1
    ros2 run ftc_bringup graph_container --nodes observer controller --ros-args ...

The process's executor, real-time priority and CPU wake-up latency request are options of
the container (``--executor``, ``--rt-priority``, ``--cpu-latency``, before ``--ros-args``),
with the environment variables FTC_EXECUTOR, FTC_RT_PRIORITY and FTC_CPU_LATENCY_US as
fallback (:mod:`ftc_ros.runtime`)::

    ros2 run ftc_bringup graph_container --executor events --rt-priority 50 --cpu-latency 0 \
        --ros-args --params-file paper_scenario.yaml

``--params-file`` is read by every node of the process, each taking its own section (the
sections are node names: ``puma_sim``, ``fault_injector``, ``ftc_observers``,
``ftc_controller``); a ``-p name:=value`` reaches every node that declares ``name``, so
per-node values belong in a parameter file.
"""

from __future__ import annotations

import argparse
import sys

from ftc_common.exit_codes import EXIT_USAGE

#: Node names of the container, in start order: the recorder first (it sees every topic
#: from the first message), the plant last (it is the clock).
NODES = ("recorder", "injector", "observer", "controller", "state_publisher", "plant")
#: What ``--nodes`` hosts by default: the graph's five nodes (all but the recorder).
GRAPH_NODES = NODES[1:]


def factories(names):
    """``(make_node, on_exit)`` of each named node, as :func:`puma_sim.runtime.run_nodes` takes."""
    from fault_injector.injector_node import FaultInjectorNode
    from ftc_controller.controller_node import ControllerNode
    from ftc_observers.observer_node import ObserverNode
    from ftc_recording.recorder_node import Recorder
    from puma560_description.state_publisher import make_node as state_publisher
    from puma_sim.plant_node import PlantNode

    table = {
        "recorder": (Recorder, Recorder.close),
        "injector": (FaultInjectorNode, None),
        "observer": (ObserverNode, ObserverNode.save_if_asked),
        "controller": (ControllerNode, None),
        "state_publisher": (state_publisher, None),  # /tf and /robot_description
        "plant": (PlantNode, None),
    }
    return [table[n] for n in NODES if n in names]


def main(args=None):
    from rclpy.utilities import remove_ros_args

    from ftc_ros import runtime

    argv = sys.argv if args is None else args
    ap = argparse.ArgumentParser(prog="graph_container", description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--nodes",
        nargs="+",
        choices=NODES,
        default=list(GRAPH_NODES),
        help="nodes to host (default: the graph's five, without the recorder)",
    )
    runtime.add_process_arguments(ap)
    try:
        own = remove_ros_args(argv)[1:]
    except Exception as err:  # noqa: BLE001 (rcl's RCLError: e.g. a params file it cannot parse)
        print(f"graph_container: {err}", file=sys.stderr)
        return EXIT_USAGE
    opts = ap.parse_args(own)
    return runtime.run_nodes(
        factories(opts.nodes), "graph_container", argv, settings=runtime.settings_from_args(opts)
    )


if __name__ == "__main__":
    sys.exit(main())
