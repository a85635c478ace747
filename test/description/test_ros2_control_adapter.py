"""ros2_control conventions: a fake joint_state_broadcaster (more joints, any order, with
velocities and efforts) feeds the graph's /joint_states through the adapter, and the
controller's torque reaches a fake JointGroupEffortController's ~/commands."""

import math

import pytest

from ftc_ros import cdr
from puma560_description.ros2_control_adapter import make_node, pick_positions
from puma560_model.joints import JOINT_NAMES

ARM = ["puma_joint_1", "puma_joint_2", "puma_joint_3"]


def test_pick_positions_by_name():
    names = ["puma_joint_3", "wrist_1", "puma_joint_1", "puma_joint_2"]
    assert pick_positions(names, [3.0, 9.0, 1.0, 2.0], ARM) == (1.0, 2.0, 3.0)
    with pytest.raises(ValueError, match="no joint puma_joint_2"):
        pick_positions(["puma_joint_1", "puma_joint_3"], [1.0, 3.0], ARM)
    with pytest.raises(ValueError, match="non-finite"):
        pick_positions(ARM, [1.0, math.nan, 3.0], ARM)


def test_broadcaster_in_effort_commands_out(ros_context, executor):
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from ftc_ros import topics

    adapter = make_node(
        context=ros_context,
        parameter_overrides=[Parameter("joint_names", value=ARM)],
    )
    executor.add_node(adapter)
    fake = Node("fake_hardware", context=ros_context)
    executor.add_node(fake)
    broadcaster = fake.create_publisher(JointState, "/joint_state_broadcaster/joint_states", 10)
    torque = fake.create_publisher(JointState, topics.TORQUE, topics.DATA_QOS)
    graph_js, commands = [], []
    fake.create_subscription(
        JointState,
        topics.JOINT_STATES,
        lambda d: graph_js.append(cdr.decode_joint_state(d)),
        topics.DATA_QOS,
        raw=True,
    )
    fake.create_subscription(
        Float64MultiArray, "/effort_controller/commands", lambda m: commands.append(m), 10
    )

    def spin_until(pred, what):
        for _ in range(400):
            if pred():
                return
            executor.spin_once(timeout_sec=0.05)
        pytest.fail(what)

    spin_until(
        lambda: (
            broadcaster.get_subscription_count() >= 1
            and torque.get_subscription_count() >= 1
            and adapter.pub_js.get_subscription_count() >= 1
            and adapter.pub_cmd.get_subscription_count() >= 1
        ),
        "matched",
    )
    t0 = 1_765_000_000_000_000_000  # a broadcaster on the wall clock
    for k in range(3):
        msg = JointState(
            name=["wrist_1", "puma_joint_3", "puma_joint_1", "puma_joint_2"],
            position=[9.0, 0.3 + k, 0.1 + k, 0.2 + k],
            velocity=[1.0, 2.0, 3.0, 4.0],
            effort=[5.0, 6.0, 7.0, 8.0],
        )
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t0 + k * 1_000_000, 10**9)
        broadcaster.publish(msg)
    bad = JointState(name=["puma_joint_1"], position=[0.0])  # a joint missing: refused
    broadcaster.publish(bad)
    spin_until(lambda: len(graph_js) >= 3 and adapter.refused >= 1, "three joint states")
    assert [tuple(m.name) for m in graph_js] == [tuple(JOINT_NAMES)] * 3
    assert [tuple(m.position) for m in graph_js] == [(0.1 + k, 0.2 + k, 0.3 + k) for k in range(3)]
    assert all(not m.velocity and not m.effort for m in graph_js)
    stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in graph_js]
    assert stamps == [0, 1_000_000, 2_000_000]  # restamped from t = 0
    assert adapter.refused == 1

    torque.publish(cdr.encode_joint_state(2_000_000, JOINT_NAMES, effort=(1.5, -2.5, 3.5)))
    spin_until(lambda: commands, "a command")
    assert list(commands[0].data) == [1.5, -2.5, 3.5]
