"""Publishers report what they have matched; the runner starts only once they have.

The runner's own view of the ROS graph can show a subscription that a publisher in another
participant has not matched yet (what it publishes until then is lost to that
subscription).  ``instrumentation.MatchReport`` puts the publisher's own count on ``/diagnostics``;
``ftc_bringup.watcher.Watcher.missing_edges`` waits for it.  Real rclpy nodes, one Context (one
DDS participant) each, as the graph's processes have.
"""

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.executors import SingleThreadedExecutor
from std_msgs.msg import Float64MultiArray

from ftc_ros import instrumentation, topics

from rosutil import Collector, spin_until

TOPIC = "/match_report_test/data"


def own_context():
    from conftest import DOMAIN_ID

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=DOMAIN_ID)
    return ctx


def reported(collector, node_name: str) -> list[dict]:
    """The counts of every MatchReport of ``node_name`` received so far, in order."""
    return [
        {kv.key: int(kv.value) for kv in s.values}
        for m in collector.msgs
        for s in m.status
        if s.name == f"{node_name}: {instrumentation.MATCHED_STATUS}"
    ]


def test_match_report_sends_the_publishers_own_count_on_change_and_as_heartbeat(
    ros_context, executor
):
    node = rclpy.create_node("talker", context=ros_context)
    pub = node.create_publisher(Float64MultiArray, TOPIC, topics.DATA_QOS)
    diag = node.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, topics.DATA_QOS)
    report = instrumentation.MatchReport(node, diag, [pub], poll_s=0.02, heartbeat_s=0.2)
    reports = Collector(node, DiagnosticArray, topics.DIAGNOSTICS)
    executor.add_node(node)
    spin_until(executor, lambda: len(reported(reports, "talker")) >= 2, what="a heartbeat")
    assert reported(reports, "talker")[:2] == [{TOPIC: 0}, {TOPIC: 0}]

    other = own_context()  # another participant, as another process is
    listener = rclpy.create_node("listener", context=other)
    try:
        listener.create_subscription(Float64MultiArray, TOPIC, lambda m: None, topics.DATA_QOS)
        spin_until(
            executor,
            lambda: reported(reports, "talker")[-1] == {TOPIC: 1},
            what="the new subscription in the report",
        )
        assert report.counts() == {TOPIC: pub.get_subscription_count()} == {TOPIC: 1}
    finally:
        listener.destroy_node()
        other.try_shutdown()
    spin_until(
        executor,
        lambda: reported(reports, "talker")[-1] == {TOPIC: 0},
        what="the subscription's end in the report",
    )


def test_runner_waits_for_the_publishers_report_not_only_the_graph(ros_context, monkeypatch):
    from ftc_bringup import watcher as runner_watcher

    # The edges missing_edges reads: the watcher module's.
    monkeypatch.setattr(runner_watcher, "EDGES", ((TOPIC, 1, 1),))
    watcher = runner_watcher.Watcher(ros_context)
    others = [own_context(), own_context()]
    talker = rclpy.create_node("talker", context=others[0])
    recorder = rclpy.create_node("recorder", context=others[1])
    talker_executor = SingleThreadedExecutor(context=others[0])
    try:
        pub = talker.create_publisher(Float64MultiArray, TOPIC, topics.DATA_QOS)
        recorder.create_subscription(Float64MultiArray, TOPIC, lambda m: None, topics.DATA_QOS)
        # The graph shows the recorder's subscription; the talker has not reported yet.
        spin_until(
            watcher.executor,
            lambda: (
                watcher.missing_edges()
                == [f"{TOPIC} (0/1 subscriptions matched by its publisher)"]
            ),
            what="the graph",
        )

        diag = talker.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, topics.DATA_QOS)
        instrumentation.MatchReport(talker, diag, [pub], poll_s=0.02, heartbeat_s=0.2)
        talker_executor.add_node(talker)

        def connected():
            talker_executor.spin_once(timeout_sec=0.01)
            return watcher.missing_edges() == []

        spin_until(watcher.executor, connected, what="the talker's report")
        assert watcher.matched == {TOPIC: 1}
    finally:
        talker_executor.shutdown()
        for node in (talker, recorder, watcher.node):
            node.destroy_node()
        for ctx in others:
            ctx.try_shutdown()
