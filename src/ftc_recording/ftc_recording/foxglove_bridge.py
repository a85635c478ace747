"""foxglove_bridge: a running graph, live in Foxglove, over the Foxglove SDK's WebSocket server.

    ros2 run ftc_recording foxglove_bridge --ros-args -p port:=8765
    python -m ftc_bringup.run_scenario --foxglove 8765      # the runner starts it

then in Foxglove: "Open connection", Foxglove WebSocket, ``ws://localhost:8765``, and the
layout ``docs/foxglove/ftc_puma560.json``: the same channels as a bag of the graph, so the same
layout.  Off unless started.

Topics are discovered while running (polled from the ROS graph, as the recorder does) and
subscribed with ``raw=True``: the CDR bytes the publishers sent go to the server as they are,
on a channel with ``cdr`` message encoding and the full ``ros2msg`` definition as its schema
(what a bag's MCAP channel holds, and what Foxglove's own ROS 2 bridge serves).  Latched
topics (``/robot_description``, ``/tf_static``, the fault status): the last message is sent
again to each client that subscribes later.  The server binds to ``host`` (default
127.0.0.1: this machine only).
"""

from __future__ import annotations

import re
import sys
import threading
import time

from ftc_common.parameters import Param

NODE_PARAMETERS = (
    Param("host", "127.0.0.1", "Address the WebSocket server binds to (0.0.0.0: every one)."),
    Param(
        "port", 8765, "TCP port of the WebSocket server; 0 = any free port.", 0, 65535, units="1"
    ),
    Param("exclude", "", "Regular expression of topic names not to serve; empty = none."),
    Param(
        "discovery_period",
        0.5,
        "How often to look for new topics (wall clock).",
        0.05,
        10.0,
        units="s",
    ),
    Param(
        "queue_depth",
        100,
        "Subscription queue depth per topic: a live view may drop, never stall.",
        1,
        100000,
        units="messages",
    ),
)


def make_node(**kwargs):
    import foxglove
    from rclpy.node import Node
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    from ftc_recording.bag import message_definition
    from ftc_recording.player import message_class
    from ftc_ros import params

    class Bridge(Node):
        def __init__(self):
            super().__init__("foxglove_bridge", **kwargs)
            v = params.declare_table(self, NODE_PARAMETERS)
            self.exclude = re.compile(v["exclude"]) if v["exclude"] else None
            self.depth = v["queue_depth"]
            self.channels: dict = {}
            self.subs: dict = {}
            self.skipped: set = set()
            self.latched: dict = {}  # topic -> last bytes, for late subscribers
            self.lock = threading.Lock()
            self.counts: dict = {}
            bridge = self

            class Listener(foxglove.ServerListener):
                def on_subscribe(self, client, channel) -> None:
                    with bridge.lock:
                        data = bridge.latched.get(channel.topic)
                        ch = bridge.channels.get(channel.topic)
                    if data is not None and ch is not None:
                        ch.log(data, log_time=time.time_ns())

            self.server = foxglove.start_server(
                name="ftc_puma560",
                host=v["host"],
                port=v["port"],
                server_listener=Listener(),
            )
            self.port = self.server.port
            self._foxglove, self._definition, self._class = (
                foxglove,
                message_definition,
                message_class,
            )
            self._qos = (QoSProfile, HistoryPolicy, ReliabilityPolicy, DurabilityPolicy)
            self.create_timer(v["discovery_period"], self.discover)
            self.get_logger().info(
                f"Foxglove WebSocket server on ws://{v['host']}:{self.port} "
                "(protocol foxglove.websocket.v1)"
            )
            self.discover()

        def discover(self) -> None:
            QoSProfile, HistoryPolicy, ReliabilityPolicy, DurabilityPolicy = self._qos
            for topic, types in self.get_topic_names_and_types():
                if topic in self.subs or topic in self.skipped:
                    continue
                if self.exclude and self.exclude.search(topic):
                    self.skipped.add(topic)
                    continue
                infos = [
                    i
                    for i in self.get_publishers_info_by_topic(topic)
                    if i.node_name != self.get_name()
                ]
                if not infos:
                    continue
                msgtype = types[0]
                try:
                    definition = self._definition(msgtype)
                    cls = self._class(msgtype)
                except (KeyError, ImportError, AttributeError, ValueError) as err:
                    self.get_logger().warning(f"not serving {topic} [{msgtype}]: {err}")
                    self.skipped.add(topic)
                    continue
                reliable = all(
                    i.qos_profile.reliability == ReliabilityPolicy.RELIABLE for i in infos
                )
                latched = all(
                    i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in infos
                )
                qos = QoSProfile(
                    history=HistoryPolicy.KEEP_LAST,
                    depth=self.depth,
                    reliability=(
                        ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT
                    ),
                    durability=(
                        DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE
                    ),
                )
                channel = self._foxglove.Channel(
                    topic,
                    message_encoding="cdr",
                    schema=self._foxglove.Schema(
                        name=msgtype, encoding="ros2msg", data=definition.encode()
                    ),
                )
                with self.lock:
                    self.channels[topic] = channel
                self.counts[topic] = 0
                self.subs[topic] = self.create_subscription(
                    cls,
                    topic,
                    lambda data, t=topic, c=channel, keep=latched: self.forward(t, c, data, keep),
                    qos,
                    raw=True,
                )
                self.get_logger().info(f"serving {topic} [{msgtype}]")

        def forward(self, topic: str, channel, data: bytes, keep: bool) -> None:
            if keep:
                with self.lock:
                    self.latched[topic] = bytes(data)
            channel.log(bytes(data), log_time=time.time_ns())
            self.counts[topic] += 1

        def close(self) -> None:
            self.server.stop()

    return Bridge()


def main(args=None):
    from ftc_ros import runtime

    return runtime.run_node(
        make_node, "ftc_recording foxglove_bridge", args, on_exit=lambda node: node.close()
    )


if __name__ == "__main__":
    sys.exit(main())
