"""foxglove_bridge: a running graph, live in Foxglove, over the Foxglove SDK's WebSocket server.

    ros2 run ftc_recording foxglove_bridge --ros-args -p port:=8765
    python -m ftc_bringup.run_scenario --foxglove 8765      # the runner starts it

then in Foxglove: "Open connection", Foxglove WebSocket, ``ws://localhost:8765``, and the
arm's layout ``docs/foxglove/ftc_<robot>.json`` (the paper preset's: ``ftc_puma560_3dof.json``;
``ftc_recording.layout`` makes the others): the same channels as a bag of the graph, so the
same layout.  Off unless started.

The server is the Foxglove SDK's (``foxglove-sdk``): it speaks the Foxglove WebSocket protocol
under the subprotocol name ``foxglove.sdk.v1`` only, as the official foxglove_bridge 3.x does,
and closes at once a client that offers only the older name ``foxglove.websocket.v1`` (the
default of ``@foxglove/ws-protocol`` 0.8.0's client, and of older Lichtblick releases).  The
Foxglove app connects; ``test/recording/test_foxglove_bridge.py`` connects with Foxglove's
own client library asking for ``foxglove.sdk.v1``.

A viewer may publish (the protocol's client publish) on the topics of ``client_topics``
(default: the controller's trajectory input, ``/ftc_controller/joint_trajectory``), in
``cdr`` (the bytes go out as they are) or ``json`` (the fields set on the ROS message, names
as in the message definition): e.g. a trajectory from Foxglove's Publish panel.  A channel a
client advertises on another topic, or with a schema that is not a ROS 2 message type, is
refused with a status message to that client and a warning.

Topics are discovered while running (polled from the ROS graph, as the recorder does) and
subscribed with ``raw=True``: the CDR bytes the publishers sent go to the server as they are,
on a channel with ``cdr`` message encoding and the full ``ros2msg`` definition as its schema
(what a bag's MCAP channel holds, and what Foxglove's own ROS 2 bridge serves).  Latched
topics (``/robot_description``, ``/tf_static``, the fault status): the last message is sent
again to each client that subscribes later.  The server binds to ``host`` (default
127.0.0.1: this machine only).
"""

from __future__ import annotations

import json
import re
import sys
import threading
import time

from ftc_common.exit_codes import EXIT_OK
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
        "client_topics",
        "/ftc_controller/joint_trajectory",
        "Comma-separated topics a client may publish on (client publish); empty = none.",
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

            self.client_topics = {t.strip() for t in v["client_topics"].split(",") if t.strip()}
            self.client_pubs: dict = {}  # (client id, client channel id) -> (publisher, encoding)

            class Listener(foxglove.ServerListener):
                def on_subscribe(self, client, channel) -> None:
                    with bridge.lock:
                        data = bridge.latched.get(channel.topic)
                        ch = bridge.channels.get(channel.topic)
                    if data is not None and ch is not None:
                        ch.log(data, log_time=time.time_ns())

                def on_client_advertise(self, client, channel) -> None:
                    bridge.client_advertise(client.id, channel)

                def on_client_unadvertise(self, client, client_channel_id) -> None:
                    with bridge.lock:
                        bridge.client_pubs.pop((client.id, client_channel_id), None)

                def on_message_data(self, client, client_channel_id, data) -> None:
                    bridge.client_message(client.id, client_channel_id, data)

            from foxglove.websocket import Capability

            self.server = foxglove.start_server(
                name="ftc_puma560",
                host=v["host"],
                port=v["port"],
                server_listener=Listener(),
                capabilities=[Capability.ClientPublish] if self.client_topics else [],
                supported_encodings=["cdr", "json"],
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
                "(protocol foxglove.sdk.v1; clients may publish on "
                f"{', '.join(sorted(self.client_topics)) or 'no topic'})"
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

        # --- client publish (the SDK's thread calls these) -----------------------------
        def client_advertise(self, client_id: int, channel) -> None:
            from foxglove.websocket import StatusLevel

            why = None
            if channel.topic not in self.client_topics:
                allowed = ", ".join(sorted(self.client_topics)) or "none"
                why = f"not a topic clients may publish on ({allowed})"
            elif channel.encoding not in ("cdr", "json"):
                why = f"encoding {channel.encoding!r}: cdr or json"
            else:
                try:
                    cls = self._class(channel.schema_name)
                except (ImportError, AttributeError, ValueError) as err:
                    why = f"schema {channel.schema_name!r} is not a ROS 2 message type ({err})"
            if why is not None:
                text = f"client channel {channel.topic} refused: {why}"
                self.get_logger().warning(text)
                self.server.publish_status(text, StatusLevel.Warning)
                return
            with self.lock:
                pub = self.create_publisher(cls, channel.topic, 10)
                self.client_pubs[(client_id, channel.id)] = (pub, channel.encoding, cls)
            self.get_logger().info(
                f"client {client_id} publishes on {channel.topic} [{channel.schema_name}, "
                f"{channel.encoding}]"
            )

        def client_message(self, client_id: int, channel_id: int, data: bytes) -> None:
            from foxglove.websocket import StatusLevel

            with self.lock:
                entry = self.client_pubs.get((client_id, channel_id))
            if entry is None:
                return
            pub, encoding, cls = entry
            try:
                if encoding == "cdr":
                    pub.publish(bytes(data))
                else:
                    pub.publish(from_json(cls, json.loads(bytes(data))))
            except (ValueError, TypeError, AttributeError, KeyError) as err:
                text = f"client message on {pub.topic_name} refused: {err}"
                self.get_logger().warning(text, throttle_duration_sec=1.0)
                self.server.publish_status(text, StatusLevel.Warning)

        def close(self) -> None:
            self.server.stop()

    return Bridge()


def from_json(cls, value: dict):
    """A ROS message of class ``cls`` with the fields of ``value`` (a JSON object: field names
    as in the message definition, nested messages as objects, sequences as lists); fields
    not given keep their defaults, an unknown field is a ValueError."""
    import importlib

    msg = cls()
    types = cls.get_fields_and_field_types()
    if not isinstance(value, dict):
        raise ValueError(f"{cls.__name__}: expected an object, got {value!r}")
    for name, v in value.items():
        if name not in types:
            raise ValueError(f"{cls.__name__} has no field {name!r}")
        kind = types[name]
        seq = kind.startswith("sequence<") or kind.endswith("]")
        inner = kind[len("sequence<") : -1] if kind.startswith("sequence<") else kind
        inner = inner.split("[")[0]
        if "/" in inner:
            package, typename = inner.split("/")
            sub = getattr(importlib.import_module(f"{package}.msg"), typename)
            v = [from_json(sub, x) for x in v] if seq else from_json(sub, v)
        setattr(msg, name, v)
    return msg


def usage() -> str:
    """``--help``: this module's text and the node's parameters."""
    lines = [__doc__.strip(), "", "parameters (--ros-args -p name:=value):"]
    for p in NODE_PARAMETERS:
        lines.append(f"  {p.name} (default {p.default!r}): {p.description}")
    return "\n".join(lines)


def main(args=None):
    from rclpy.utilities import remove_ros_args

    from ftc_ros import runtime

    if {"-h", "--help"} & set(remove_ros_args(sys.argv if args is None else args)[1:]):
        print(usage())
        return EXIT_OK

    return runtime.run_node(
        make_node, "ftc_recording foxglove_bridge", args, on_exit=lambda node: node.close()
    )


if __name__ == "__main__":
    sys.exit(main())
