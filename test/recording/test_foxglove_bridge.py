"""The live Foxglove bridge (``ros2 run ftc_recording foxglove_bridge``) serves the graph's
topics to a client speaking the Foxglove WebSocket protocol: channels advertised with their
ROS 2 schemas, the published CDR bytes as message data, latched topics to late subscribers."""

import json
import os
import signal
import socket
import struct
import subprocess
import threading
import time
from pathlib import Path

import pytest
from sensor_msgs.msg import JointState

from ftc_ros import cdr
from puma560_model.joints import JOINT_NAMES

from rosutil import spin_until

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
        subscribed, waiting = {}, {}  # sub id -> topic; sub id -> (channel id, when sent)
        next_id = 0

        def subscribe(channel_id, topic):
            nonlocal next_id
            next_id += 1
            subscribed[next_id] = topic
            waiting[next_id] = (channel_id, time.monotonic())
            ws.send(
                json.dumps(
                    {
                        "op": "subscribe",
                        "subscriptions": [{"id": next_id, "channelId": channel_id}],
                    }
                )
            )

        deadline = time.monotonic() + 60
        k = 0
        while time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.01)
            # A subscription with nothing after 2 s is sent again: the Foxglove SDK's server
            # can take one sent right after an advertise before it has registered the
            # channel, and drop it ("attempted to subscribe to unknown channel").
            for sid, (cid, when) in list(waiting.items()):
                if time.monotonic() - when > 2.0:
                    del waiting[sid]
                    ws.send(json.dumps({"op": "unsubscribe", "subscriptionIds": [sid]}))
                    subscribe(cid, subscribed.pop(sid))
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
                            subscribe(ch["id"], ch["topic"])
                continue
            assert frame[0] == 0x01  # message data
            sub_id, _log_time = struct.unpack_from("<IQ", frame, 1)
            waiting.pop(sub_id, None)
            if sub_id not in subscribed:  # one sent again: the first was not dropped after all
                continue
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


#: Foxglove's own client library (@foxglove/ws-protocol, pinned in package.json; installed by
#: ``make test``) driven by a small script.
CLIENT = Path(__file__).resolve().parents[1] / "foxglove_client" / "client.mjs"


def _bridge(port, *params):
    from conftest import DOMAIN_ID

    env = {**os.environ, "ROS_DOMAIN_ID": str(DOMAIN_ID)}
    args = ["-p", f"port:={port}"] + [w for p in params for w in ("-p", p)]
    return subprocess.Popen(
        [_exe("ftc_recording", "foxglove_bridge"), "--ros-args", *args],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )


def _node_client(port, *args, timeout=60):
    """Foxglove's client library against the bridge, retried until the server is up; the
    client's events (one JSON object per line) and its exit code."""
    deadline = time.monotonic() + timeout
    while True:
        out = subprocess.run(
            ["node", str(CLIENT), f"ws://127.0.0.1:{port}", *map(str, args)],
            capture_output=True,
            text=True,
            timeout=timeout,
        )
        events = [json.loads(line) for line in out.stdout.splitlines() if line.startswith("{")]
        refused = any("ECONNREFUSED" in str(e.get("message")) for e in events)
        if not refused or time.monotonic() > deadline:
            return events, out.returncode, out.stderr
        time.sleep(0.2)  # the server's socket is not bound yet: poll


def test_foxglove_client_library_with_the_sdk_subprotocol(ros_context, executor):
    """Foxglove's client library asking for foxglove.sdk.v1 gets the server's info (client
    publish among its capabilities), the channels with their schemas and the published
    bytes; offering only foxglove.websocket.v1 (its default) it is closed at once."""
    from rclpy.node import Node

    from ftc_ros import topics

    node = Node("bridge_test_publisher", context=ros_context)
    executor.add_node(node)
    pub = node.create_publisher(JointState, "/joint_states", topics.DATA_QOS)
    port = _free_port()
    bridge = _bridge(port)
    sent = []
    stop = threading.Event()

    def publish():
        k = 0
        while not stop.is_set():
            k += 1
            data = cdr.encode_joint_state(k * 1_000_000, JOINT_NAMES, (0.1 * k, 0.2, 0.3))
            sent.append(data)
            pub.publish(data)
            time.sleep(0.02)

    feeder = threading.Thread(target=publish, daemon=True)
    feeder.start()
    try:
        events, code, err = _node_client(
            port, "--subprotocol", SUBPROTOCOL, "--topics", "/joint_states", "--count", "5"
        )
        old, old_code, _ = _node_client(port, "--subprotocol", "foxglove.websocket.v1")
    finally:
        stop.set()
        feeder.join(5)
        bridge.send_signal(signal.SIGINT)
        out, _ = bridge.communicate(timeout=30)
    assert code == 0, (events, err, out)
    kinds = [e["event"] for e in events]
    assert kinds[0] == "open" and events[0]["protocol"] == SUBPROTOCOL
    (info,) = [e for e in events if e["event"] == "serverInfo"]
    assert "clientPublish" in info["capabilities"] and {"cdr", "json"} <= set(
        info["supportedEncodings"]
    ), info
    (js,) = [e for e in events if e["event"] == "advertise" and e["topic"] == "/joint_states"]
    assert js["schemaName"] == "sensor_msgs/msg/JointState" and js["encoding"] == "cdr"
    got = [bytes.fromhex(e["hex"]) for e in events if e["event"] == "message"]
    assert len(got) == 5 and all(g in sent for g in got), (len(got), out)
    # the older subprotocol name alone: no server info, the connection ends at once
    assert old_code != 0 and not any(e["event"] == "serverInfo" for e in old), old
    assert any(e["event"] in ("close", "error") for e in old), old


def test_a_viewer_publishes_on_the_allowed_topic_only(ros_context, executor):
    """Client publish: a client channel on an allowed topic reaches ROS (cdr as sent, json
    as fields); one on another topic is refused with a warning and nothing is published."""
    from rclpy.node import Node
    from std_msgs.msg import String

    from ftc_recording.bag import typestore

    node = Node("bridge_test_listener", context=ros_context)
    executor.add_node(node)
    got = {"/viewer_cdr": [], "/viewer_json": [], "/not_allowed": []}
    for t, msgs in got.items():
        node.create_subscription(String, t, msgs.append, 10)
    port = _free_port()
    bridge = _bridge(port, "client_topics:=/viewer_cdr,/viewer_json")
    payload = typestore().serialize_cdr(
        typestore().types["std_msgs/msg/String"](data="from a viewer"), "std_msgs/msg/String"
    )
    results = {}
    try:
        for topic, encoding, data in (
            ("/viewer_cdr", "cdr", bytes(payload).hex()),
            ("/viewer_json", "json", json.dumps({"data": "json from a viewer"})),
            ("/not_allowed", "cdr", bytes(payload).hex()),
        ):
            done = threading.Event()

            def run(t=topic, e=encoding, d=data):
                results[t] = _node_client(
                    port,
                    "--subprotocol",
                    SUBPROTOCOL,
                    "--publish",
                    t,
                    "std_msgs/msg/String",
                    e,
                    d,
                    "--publish-for",
                    "8",
                )
                done.set()

            threading.Thread(target=run, daemon=True).start()
            deadline = time.monotonic() + 90
            while not done.is_set():
                assert time.monotonic() < deadline, "the client did not finish"
                executor.spin_once(timeout_sec=0.05)
        spin_until(executor, lambda: got["/viewer_cdr"] and got["/viewer_json"], timeout=30)
    finally:
        bridge.send_signal(signal.SIGINT)
        out, _ = bridge.communicate(timeout=30)
    for topic in ("/viewer_cdr", "/viewer_json", "/not_allowed"):
        events, code, err = results[topic]
        assert code == 0 and [e for e in events if e["event"] == "published"], (events, err)
    assert got["/viewer_cdr"][0].data == "from a viewer"
    assert got["/viewer_json"][0].data == "json from a viewer"
    assert got["/not_allowed"] == []
    assert "client channel /not_allowed refused: not a topic clients may publish on" in out, out


@pytest.mark.unit
def test_help_names_the_protocol_and_the_topics_a_viewer_may_publish_on(capsys):
    from ftc_recording import foxglove_bridge

    assert foxglove_bridge.main(["foxglove_bridge", "--help"]) == 0
    text = capsys.readouterr().out
    assert "``foxglove.sdk.v1`` only" in text and "foxglove.websocket.v1" in text
    assert "client_topics (default '/ftc_controller/joint_trajectory')" in text


@pytest.mark.unit
def test_json_fields_become_the_ros_message():
    """A viewer's JSON message: nested messages, sequences of messages, arrays; an unknown
    field refused."""
    from diagnostic_msgs.msg import DiagnosticArray

    from ftc_recording.foxglove_bridge import from_json

    msg = from_json(
        DiagnosticArray,
        {
            "header": {"stamp": {"sec": 3, "nanosec": 5}, "frame_id": "f"},
            "status": [{"name": "a", "level": b"\x01", "values": [{"key": "k", "value": "v"}]}],
        },
    )
    assert msg.header.stamp.sec == 3 and msg.header.stamp.nanosec == 5
    assert msg.status[0].name == "a" and msg.status[0].values[0].value == "v"
    js = from_json(JointState, {"name": list(JOINT_NAMES), "position": [0.1, 0.2, 0.3]})
    assert list(js.position) == [0.1, 0.2, 0.3] and list(js.name) == list(JOINT_NAMES)
    with pytest.raises(ValueError, match="has no field 'positions'"):
        from_json(JointState, {"positions": [1.0]})


THREE_D = {"puma560_3dof": "3D!puma560"}  # the preset's panel id
LAYOUTS = sorted((Path(__file__).resolve().parents[2] / "docs" / "foxglove").glob("ftc_*.json"))


@pytest.mark.unit
@pytest.mark.parametrize("path", LAYOUTS, ids=lambda p: p.name)
def test_layout_file_names_only_channels_of_the_graph(path):
    """Each Foxglove layout's panels read topics the graph's bags and the bridge carry."""
    layout = json.loads(path.read_text())
    robot = path.stem[len("ftc_") :]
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
        for layer in layout["configById"][THREE_D.get(robot, f"3D!{robot}")]["layers"].values()
        if layer.get("layerId") == "foxglove.Urdf"
    }
    from puma560_description.state_publisher import ARMS

    assert prefixes == {prefix for prefix, _ in ARMS}


@pytest.mark.unit
def test_a_layout_per_shipped_arm_generated_from_the_preset_s(tmp_path):
    """``python -m ftc_recording.layout --check`` holds for every shipped arm; an arm's
    layout has one path per joint in its per-joint panels."""
    from arm_model.robot import load_robot, shipped_robots
    from ftc_recording import layout as lay

    assert {p.stem[len("ftc_") :] for p in LAYOUTS} == set(shipped_robots())
    for robot in shipped_robots():
        assert lay.main(["--robot", robot, "--check"]) == 0, robot
    panda = json.loads((lay.LAYOUTS / "ftc_panda.json").read_text())
    torque = [p["value"] for p in panda["configById"]["Plot!torque"]["paths"]]
    assert torque == [f"/ftc_controller/torque.effort[{i}]" for i in range(load_robot("panda").n)]
    out = tmp_path / "x.json"
    assert lay.main(["--robot", "ur5", "--fault-joints", "7", "--out", str(out)]) == 2
    assert not out.exists()
