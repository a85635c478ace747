"""The live Foxglove bridge (``ros2 run ftc_recording foxglove_bridge``) serves the graph's
topics to a client speaking the Foxglove WebSocket protocol: channels advertised with their
ROS 2 schemas, the published CDR bytes as message data, latched topics to late subscribers."""

import json
import os
import signal
import socket
import struct
import subprocess
import time
from pathlib import Path

import pytest

from ftc_ros import cdr
from puma560_model.joints import JOINT_NAMES

#: The Foxglove WebSocket protocol's subprotocol as the SDK's server (0.30) names it; the
#: older name ``foxglove.websocket.v1`` (ros-foxglove-bridge) is offered too, and refused.
SUBPROTOCOL = "foxglove.sdk.v1"
OFFERED = [SUBPROTOCOL, "foxglove.websocket.v1"]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _exe(pkg: str, exe: str) -> str:
    from ament_index_python.packages import get_package_prefix

    return str(Path(get_package_prefix(pkg)) / "lib" / pkg / exe)


def test_bridge_serves_channels_to_a_foxglove_websocket_client(ros_context, executor):
    from conftest import DOMAIN_ID
    from rclpy.node import Node
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String
    from websockets.sync.client import connect

    from ftc_ros import topics

    node = Node("bridge_test_publisher", context=ros_context)
    executor.add_node(node)
    pub = node.create_publisher(JointState, "/joint_states", topics.DATA_QOS)
    latched = QoSProfile(
        depth=1,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL,
    )
    desc = node.create_publisher(String, "/robot_description", latched)
    desc.publish(String(data="<robot name='puma560_3dof'/>"))

    port = _free_port()
    env = {**os.environ, "ROS_DOMAIN_ID": str(DOMAIN_ID)}
    bridge = subprocess.Popen(
        [_exe("ftc_recording", "foxglove_bridge"), "--ros-args", "-p", f"port:={port}"],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        ws = None
        deadline = time.monotonic() + 30
        while ws is None:
            try:
                ws = connect(f"ws://127.0.0.1:{port}", subprotocols=OFFERED, open_timeout=1)
            except OSError:
                assert bridge.poll() is None, bridge.stdout.read()
                assert time.monotonic() < deadline, "the bridge's server did not come up"
                executor.spin_once(timeout_sec=0.2)
        assert ws.subprotocol == SUBPROTOCOL
        channels, got, sent = {}, {}, []
        subscribed = {}
        deadline = time.monotonic() + 60
        k = 0
        while time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.01)
            if "/joint_states" in subscribed.values():
                k += 1
                data = cdr.encode_joint_state(k * 1_000_000, JOINT_NAMES, (0.1 * k, 0.2, 0.3))
                pub.publish(data)
                sent.append(data)
            try:
                frame = ws.recv(timeout=0.05)
            except TimeoutError:
                continue
            if isinstance(frame, str):
                msg = json.loads(frame)
                if msg["op"] == "advertise":
                    for ch in msg["channels"]:
                        channels[ch["id"]] = ch
                        if ch["topic"] in ("/joint_states", "/robot_description"):
                            sub_id = len(subscribed) + 1
                            subscribed[sub_id] = ch["topic"]
                            ws.send(
                                json.dumps(
                                    {
                                        "op": "subscribe",
                                        "subscriptions": [{"id": sub_id, "channelId": ch["id"]}],
                                    }
                                )
                            )
                continue
            assert frame[0] == 0x01  # message data
            sub_id, _log_time = struct.unpack_from("<IQ", frame, 1)
            got.setdefault(subscribed[sub_id], []).append(bytes(frame[13:]))
            if len(got.get("/joint_states", ())) >= 20 and got.get("/robot_description"):
                break
        ws.close()
    finally:
        bridge.send_signal(signal.SIGINT)
        out, _ = bridge.communicate(timeout=30)
    by_topic = {ch["topic"]: ch for ch in channels.values()}
    js = by_topic["/joint_states"]
    assert js["encoding"] == "cdr" and js["schemaName"] == "sensor_msgs/msg/JointState"
    assert js["schemaEncoding"] == "ros2msg" and "float64[] position" in js["schema"]
    assert len(got.get("/joint_states", ())) >= 20, out
    # the bytes published are the bytes served, in order (the first may predate the match)
    first = sent.index(got["/joint_states"][0])
    assert got["/joint_states"] == sent[first : first + len(got["/joint_states"])]
    from ftc_recording.bag import typestore

    text = typestore().deserialize_cdr(got["/robot_description"][0], "std_msgs/msg/String")
    assert text.data == "<robot name='puma560_3dof'/>"
    assert bridge.returncode == 0, out


@pytest.mark.unit
def test_layout_file_names_only_channels_of_the_graph():
    """The Foxglove layout's panels read topics the graph's bags and the bridge carry."""
    layout = json.loads(
        (Path(__file__).resolve().parents[1] / "docs/foxglove/ftc_puma560.json").read_text()
    )
    from ftc_ros import topics

    graph = {v for k, v in vars(topics).items() if k.isupper() and isinstance(v, str)} | {
        "/tf",
        "/tf_static",
        "/robot_description",
        "/studio_script/tracking_error",
    }
    paths = []
    for cfg in layout["configById"].values():
        paths += [p["value"] for p in cfg.get("paths", [])]
        for layer in cfg.get("layers", {}).values():
            if layer.get("sourceType") == "topic":
                paths.append(layer["topic"])
    assert paths
    for p in paths:
        assert p.split(".")[0] in graph, p
    script = layout["userNodes"]["tracking-error"]["sourceCode"]
    assert "/studio_script/tracking_error" in script
    prefixes = {
        layer["framePrefix"]
        for layer in layout["configById"]["3D!puma560"]["layers"].values()
        if layer.get("layerId") == "foxglove.Urdf"
    }
    from puma560_description.state_publisher import ARMS

    assert prefixes == {prefix for prefix, _ in ARMS}
