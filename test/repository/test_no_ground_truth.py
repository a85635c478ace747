"""Observers and controller use the measurement only: never the plant's ground truth."""

import ast
from pathlib import Path

import rclpy

from ftc_controller.controller_node import ControllerNode
from ftc_observers.observer_node import ObserverNode
from ftc_ros import topics

from rosutil import spin_until

SRC = Path(__file__).resolve().parents[2] / "src"


def test_observer_and_controller_do_not_subscribe_to_ground_truth(ros_context, executor):
    nodes = [ObserverNode(context=ros_context), ControllerNode(context=ros_context)]
    probe = rclpy.create_node("probe", context=ros_context)
    for n in nodes + [probe]:
        executor.add_node(n)

    def subscriptions(name):
        return {t for t, _ in probe.get_subscriber_names_and_types_by_node(name, "/")}

    spin_until(
        executor,
        lambda: (
            topics.JOINT_STATES in subscriptions("ftc_observers")
            and topics.JOINT_STATES in subscriptions("ftc_controller")
        ),
        what="both nodes' subscriptions in the ROS graph",
    )
    for name in ("ftc_observers", "ftc_controller"):
        subs = subscriptions(name)
        assert topics.GROUND_TRUTH not in subs, f"{name} subscribes to {topics.GROUND_TRUTH}"
        assert not any("ground_truth" in t for t in subs)


def test_sources_do_not_name_the_ground_truth_topic():
    for pkg in ("ftc_observers", "ftc_controller"):
        for path in (SRC / pkg / pkg).glob("*.py"):
            tree = ast.parse(path.read_text())
            names = {n.attr for n in ast.walk(tree) if isinstance(n, ast.Attribute)}
            names |= {n.id for n in ast.walk(tree) if isinstance(n, ast.Name)}
            strings = {
                n.value
                for n in ast.walk(tree)
                if isinstance(n, ast.Constant) and isinstance(n.value, str)
            }
            assert "GROUND_TRUTH" not in names, path
            assert not any("ground_truth" in s for s in strings), path
