"""Shared fixtures: an isolated ROS domain per pytest process, own rclpy Contexts, polling.

Every pytest process gets its own ROS_DOMAIN_ID (set before any Context exists, and
inherited by the node processes it starts), and discovery stays on this host, so two
test runs on one machine never see each other's topics.
"""

import os

import pytest

DOMAIN_ID = int(os.environ.get("FTC_TEST_DOMAIN_ID", 1 + os.getpid() % 100))
os.environ["ROS_DOMAIN_ID"] = str(DOMAIN_ID)
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")


@pytest.fixture
def ros_context():
    """A fresh rclpy Context on the process's domain, shut down after the test."""
    import rclpy

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=DOMAIN_ID)
    yield ctx
    ctx.try_shutdown()


@pytest.fixture
def executor(ros_context):
    """A SingleThreadedExecutor bound to ``ros_context``; nodes added to it are destroyed after."""
    from rclpy.executors import SingleThreadedExecutor

    ex = SingleThreadedExecutor(context=ros_context)
    yield ex
    for node in list(ex.get_nodes()):
        ex.remove_node(node)
        node.destroy_node()
    ex.shutdown()


@pytest.fixture
def ros_env():
    """Environment for node processes: this pytest process's domain, discovery on this host."""
    return {"ROS_DOMAIN_ID": str(DOMAIN_ID), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}


#: The three groups of tests (pytest.ini registers them; ``make test PYTEST_ARGS="-m unit"``).
GROUPS = ("unit", "node", "graph")


def pytest_collection_modifyitems(items):
    """Put each test in one group, unless it names its own: ``graph`` if it starts node
    processes (it takes ``ros_env``, their environment), ``node`` if it runs rclpy nodes
    in-process (``ros_context`` or ``executor``), ``unit`` otherwise."""
    for item in items:
        if any(item.get_closest_marker(g) for g in GROUPS):
            continue
        names = set(item.fixturenames)
        group = (
            "graph"
            if "ros_env" in names
            else "node"
            if names & {"ros_context", "executor"}
            else "unit"
        )
        item.add_marker(getattr(pytest.mark, group))
