"""A rogue publisher for the graph tests: a node the graph contract does not name, publishing
plausible messages on one of the graph's topics.

    python test/rogue.py /joint_states --ticks 2000 --after 500

Once the graph has run ``--after`` ticks (its ``/clock``), it answers each tick t_k with a
message on the topic stamped one tick ahead, t_k + 1 ms (the 1 kHz tick), for ``--ticks``
ticks, then exits: on ``/joint_states`` and ``/ftc_observers/velocity`` the true positions
(from the ground truth) 0.05 rad off, on ``/ftc_controller/torque`` 1 N·m per joint.  It
prints ``rogue: publishing`` when its publisher is created and ``rogue: sent N`` at the end.
With ``--on-stdin`` it loads first and joins the ROS graph only on a line on stdin (a test
starts it before the graph, so that its start-up is not paid during the run).
"""

from __future__ import annotations

import argparse
import sys

import rclpy
from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from ftc_ros import messages, topics
from puma560_model.joints import JOINT_NAMES

TICK_NS = 1_000_000
OFFSET = 0.05  # rad


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument(
        "topic", choices=(topics.JOINT_STATES, topics.TORQUE, topics.VELOCITY_ESTIMATE)
    )
    ap.add_argument("--ticks", type=int, default=2000)
    ap.add_argument("--after", type=int, default=500, help="ticks of the run before it starts")
    ap.add_argument(
        "--on-stdin",
        action="store_true",
        help="load, print `rogue: loaded`, and join the graph only on a line on stdin",
    )
    a = ap.parse_args(argv)
    if a.on_stdin:
        print("rogue: loaded", flush=True)
        sys.stdin.readline()
    rclpy.init()
    node = rclpy.create_node("rogue")
    q = [0.0, 0.0, 0.0]
    sent = [0]
    pub = []

    def fake(ns: int) -> JointState:
        msg = JointState(name=list(JOINT_NAMES))
        msg.header.stamp = messages.stamp(ns)
        if a.topic == topics.TORQUE:
            msg.effort = [1.0, 1.0, 1.0]
        else:
            msg.position = [x + OFFSET for x in q]
            if a.topic == topics.VELOCITY_ESTIMATE:
                msg.velocity = [0.0, 0.0, 0.0]
        return msg

    def start() -> None:
        pub.append(node.create_publisher(JointState, a.topic, topics.DATA_QOS))
        print("rogue: publishing", flush=True)

    def on_truth(msg) -> None:
        q[:] = msg.position

    def on_clock(msg) -> None:
        ns = messages.stamp_ns(msg.clock)
        if ns < a.after * TICK_NS:
            return
        if not pub:
            start()
            return  # from the next tick on: its subscribers match it first
        if sent[0] < a.ticks:
            pub[0].publish(fake(ns + TICK_NS))
            sent[0] += 1

    node.create_subscription(JointState, topics.GROUND_TRUTH, on_truth, topics.DATA_QOS)
    node.create_subscription(Clock, topics.CLOCK, on_clock, topics.DATA_QOS)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        while sent[0] < a.ticks:
            executor.spin_once(timeout_sec=0.1)
    except KeyboardInterrupt:
        pass
    if pub:  # every message delivered before its writer goes (reliable: acknowledged)
        pub[0].wait_for_all_acked(Duration(seconds=10))
    print(f"rogue: sent {sent[0]}", flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
