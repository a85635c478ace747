"""ros2_control_adapter: the graph on a real or Gazebo arm driven by ros2_control.

ros2_control's conventions, both ways:

* in: a ``joint_state_broadcaster``'s ``sensor_msgs/JointState`` (``input_topic``, default
  ``/joint_state_broadcaster/joint_states``: the broadcaster with ``use_local_topics:
  true``, so that ``/joint_states`` stays the graph's).  The positions of ``joint_names``
  are taken by name, in that order, from a message that may name more joints in any order;
  velocities and efforts are ignored.  Republished on ``/joint_states`` as the graph
  contract has it (positions only, the graph's joint names ``joint_1..3``), stamped with the
  broadcaster's stamp, or with ``restamp`` relative to the first message (the graph's
  reference trajectory and fault onset count from t = 0).
* out: the controller's ``/ftc_controller/torque`` (JointState, effort) as
  ``std_msgs/Float64MultiArray`` on ``command_topic`` (default
  ``/effort_controller/commands``: a ``JointGroupEffortController`` named
  ``effort_controller`` whose ``joints`` are ``joint_names``), one value per joint in that
  order (N·m).

A message that lacks one of ``joint_names`` or carries a non-finite position is refused
and counted (``refused``), as the graph's nodes refuse bad input.  Run the observer and
controller in ``timing: realtime`` (the arm is the clock).
"""

from __future__ import annotations

import math
import sys

from ftc_common.parameters import Param

NODE_PARAMETERS = (
    Param(
        "joint_names",
        ["joint_1", "joint_2", "joint_3"],
        "The arm's names of the joints the graph's joint_1..3 are, in that order.",
        length=3,
    ),
    Param(
        "input_topic",
        "/joint_state_broadcaster/joint_states",
        "JointState of the joint_state_broadcaster (use_local_topics: true).",
    ),
    Param(
        "command_topic",
        "/effort_controller/commands",
        "Float64MultiArray command topic of a JointGroupEffortController (~/commands).",
    ),
    Param(
        "restamp",
        True,
        "Stamp /joint_states relative to the first broadcaster message (t = 0 at start).",
    ),
)


def pick_positions(names, positions, wanted) -> tuple:
    """The positions of ``wanted`` joint names, in that order; ValueError naming what is
    missing or not finite."""
    index = {n: i for i, n in enumerate(names)}
    missing = [n for n in wanted if n not in index]
    if missing:
        raise ValueError(f"no joint {', '.join(missing)} in {list(names)}")
    if len(positions) != len(names):
        raise ValueError(f"{len(names)} names but {len(positions)} positions")
    out = tuple(float(positions[index[n]]) for n in wanted)
    if not all(math.isfinite(v) for v in out):
        raise ValueError(f"non-finite position in {list(out)}")
    return out


def make_node(**kwargs):
    from rclpy.node import Node
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from ftc_ros import messages, params, topics, validation

    class Adapter(Node):
        def __init__(self):
            super().__init__("ros2_control_adapter", **kwargs)
            v = params.declare_table(self, NODE_PARAMETERS)
            self.joint_names = list(v["joint_names"])
            self.restamp = v["restamp"]
            self.t0_ns = None
            self.refused = 0
            self.pub_js = self.create_publisher(JointState, topics.JOINT_STATES, topics.DATA_QOS)
            self.pub_cmd = self.create_publisher(Float64MultiArray, v["command_topic"], 10)
            self.create_subscription(JointState, v["input_topic"], self.on_broadcast, 100)
            self.refused_torque = validation.Refusals(self.get_logger(), topics.TORQUE)
            messages.subscribe(
                self,
                JointState,
                topics.TORQUE,
                self.on_torque,
                self.refused_torque,
                topics.DATA_QOS,
            )
            self.get_logger().info(
                f"{v['input_topic']} {self.joint_names} -> /joint_states; "
                f"/ftc_controller/torque -> {v['command_topic']}"
            )

        def on_broadcast(self, msg) -> None:
            try:
                q = pick_positions(msg.name, msg.position, self.joint_names)
            except ValueError as err:
                self.refused += 1
                self.get_logger().warning(
                    f"refused joint state ({err}) [{self.refused} so far]",
                    throttle_duration_sec=1.0,
                )
                return
            ns = messages.stamp_ns(msg.header.stamp)
            if self.restamp:
                if self.t0_ns is None:
                    self.t0_ns = ns
                ns -= self.t0_ns
            messages.publish_joint_state(self.pub_js, ns, q)

        def on_torque(self, msg) -> None:
            try:
                tau = validation.joint_vector(msg, "effort")
            except validation.BadMessage as err:
                self.refused_torque.refuse(err)
                return
            self.pub_cmd.publish(Float64MultiArray(data=list(tau)))

    return Adapter()


def main(args=None):
    from ftc_ros import runtime

    return runtime.run_node(make_node, "puma560_description ros2_control_adapter", args)


if __name__ == "__main__":
    sys.exit(main())
