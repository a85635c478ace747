"""The bag player (``ros2 run ftc_recording play``): lockstep replay into an observer node
under test, bit for bit against ``analyze --replay``; time-based playback; bad bags.

One short recorded run of the graph (module-scoped: the slow part) is the source bag.
"""

import io
import json
import os
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

from ftc_analysis.bag_series import series_from_bag
from ftc_recording import playback
from ftc_recording.player import main as play_main

from rosutil import record_run

DURATION, ONSET = 3.0, 2.6
#: The observer parameter changed in the replay, and its value (the recorded run, noise-free
#: with the default robust method, used the full 500 rad/s).
CHANGE = ("eso_max_bandwidth", 200.0)
ESTIMATES = ("x1_hat", "x2_hat", "delta_hat", "fault_hat", "status")


def _install_exe(pkg: str, exe: str) -> str:
    from ament_index_python.packages import get_package_prefix

    return str(Path(get_package_prefix(pkg)) / "lib" / pkg / exe)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """A 3 s lockstep run of the graph (NN learning off, fault at 2.6 s), recorded."""
    tmp = tmp_path_factory.mktemp("player")
    scenario, _ = record_run(tmp, "source", DURATION, ONSET, ("--no-analysis",))
    return {"bag": tmp / "bags" / "source", "scenario": scenario, "tmp": tmp}


def _stop(proc, name: str) -> str:
    proc.send_signal(signal.SIGINT)
    try:
        out, _ = proc.communicate(timeout=30)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
        pytest.fail(f"{name} did not stop on SIGINT:\n{out}")
    return out


def test_lockstep_into_a_changed_observer_is_analyze_replay_bit_for_bit(recorded, ros_env):
    """Recorder + fresh observer node with a changed parameter + ``play --lockstep observer``:
    the recorded estimates are those of ``analyze <bag> --replay <change>``, bit for bit."""
    from ftc_analysis.analyze import main as analyze_main
    from ftc_analysis.analyze import replay

    tmp, src, scenario = recorded["tmp"], recorded["bag"], recorded["scenario"]
    out_bag = tmp / "bags" / "played"
    env = {**os.environ, **ros_env}
    name, value = CHANGE
    recorder = subprocess.Popen(
        [_install_exe("ftc_recording", "recorder"), "--ros-args", "-p", f"output:={out_bag}"],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    observer = subprocess.Popen(
        [
            _install_exe("ftc_observers", "observer"),
            "--ros-args",
            "--params-file",
            str(scenario),
            "-p",
            f"{name}:={value}",
        ],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        play = subprocess.run(
            [
                _install_exe("ftc_recording", "play"),
                str(src),
                "--lockstep",
                "observer",
                "--wait-for-subscribers",
                "1",
                "--wait-timeout",
                "60",
            ],
            env=env,
            capture_output=True,
            text=True,
            timeout=300,
        )
    finally:
        obs_out = _stop(observer, "observer")
        rec_out = _stop(recorder, "recorder")
    assert play.returncode == 0, play.stdout + play.stderr + obs_out + rec_out
    assert recorder.returncode == 0, rec_out

    ref = series_from_bag(src)
    new = series_from_bag(out_bag)
    expected = replay(ref, scenario, {name: value})
    assert len(new.t) == len(ref.t) == int(DURATION * 1000) + 1
    # the played inputs are the recorded ones
    for field in ("t", "y", "tau", "q", "qd", "fault", "q_ref"):
        assert np.array_equal(getattr(new, field), getattr(ref, field)), field
    # the change matters: the replayed estimates are not the recorded ones
    assert not np.array_equal(expected.fault_hat, ref.fault_hat)
    for field in ESTIMATES:
        assert np.array_equal(getattr(new, field), getattr(expected, field)), field
    # the onset estimates travel as text with 6 decimals on /diagnostics
    assert np.array_equal(new.detection_time, np.round(expected.detection_time, 6), equal_nan=True)

    # and through the command line, as the README shows it
    res_ref, res_new = tmp / "res_ref", tmp / "res_new"
    assert (
        analyze_main(
            [
                str(src),
                "--scenario",
                str(scenario),
                "--replay",
                f"{name}={value}",
                "--out",
                str(res_ref),
                "--no-figures",
            ]
        )
        == 0
    )
    assert (
        analyze_main(
            [str(out_bag), "--scenario", str(scenario), "--out", str(res_new), "--no-figures"]
        )
        == 0
    )
    replayed = json.loads((res_ref / "bag_metrics.json").read_text())["replay"]["metrics"]
    played = json.loads((res_new / "bag_metrics.json").read_text())["metrics"]
    from ftc_analysis.analyze import OBSERVER_METRICS

    for key in OBSERVER_METRICS:
        if key == "onset_error":  # from the onset estimates, 6 decimals on /diagnostics
            assert played[key] == pytest.approx(replayed[key], abs=1e-6), key
        else:
            assert played[key] == replayed[key], key


def test_time_based_playback_at_rate_2_keeps_order_and_bytes(recorded, ros_context, executor):
    """``--rate 2``: every message of the played topics arrives, in recorded order, with its
    recorded bytes (so its stamps)."""
    import threading

    from conftest import DOMAIN_ID
    from rclpy.node import Node
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    topics = {
        "/joint_states": JointState,
        "/ftc_controller/torque": JointState,
        "/fault_injector/fault": Float64MultiArray,
    }
    bag = playback.select(playback.load(recorded["bag"]), list(topics))
    node = Node("rate_2_listener", context=ros_context)
    executor.add_node(node)
    got = {t: [] for t in topics}
    qos = QoSProfile(
        history=HistoryPolicy.KEEP_ALL, depth=1, reliability=ReliabilityPolicy.RELIABLE
    )
    for t, cls in topics.items():
        node.create_subscription(cls, t, lambda d, t=t: got[t].append(bytes(d)), qos, raw=True)
    env = {**os.environ, "ROS_DOMAIN_ID": str(DOMAIN_ID)}
    proc = subprocess.Popen(
        [
            _install_exe("ftc_recording", "play"),
            str(recorded["bag"]),
            "--rate",
            "2",
            "--topics",
            *topics,
            "--wait-for-subscribers",
            "1",
        ],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    done = threading.Event()
    threading.Thread(target=lambda: (proc.wait(), done.set()), daemon=True).start()
    expected = {t: [m.data for m in bag.messages if m.topic == t] for t in topics}
    while not done.is_set():
        executor.spin_once(timeout_sec=0.05)
    for _ in range(200):  # what is still in flight after the player's exit
        executor.spin_once(timeout_sec=0.01)
        if all(len(got[t]) >= len(expected[t]) for t in topics):
            break
    out = proc.stdout.read()
    assert proc.returncode == 0, out
    for t in topics:
        assert got[t] == expected[t], f"{t}: {len(got[t])} of {len(expected[t])}"
    stamps = [playback.header_stamp_ns(d) for d in got["/joint_states"]]
    assert stamps == sorted(stamps) and len(set(stamps)) == len(stamps)


def test_lockstep_plan_of_the_observer(recorded):
    """Tick k holds the torque stamped t_{k-1} then the measurement t_k, and none of the
    observer's own recorded outputs is replayed."""
    bag = playback.load(recorded["bag"])
    ticks, tail = playback.lockstep_plan(bag, playback.TARGETS["observer"])
    assert len(ticks) == int(DURATION * 1000) + 2  # steps 0..N and the last torque
    assert [m.topic for m in ticks[0].inputs] == ["/joint_states"]
    for k in (1, 2, len(ticks) // 2, len(ticks) - 2):
        torque, meas = ticks[k].inputs
        assert meas.topic == "/joint_states" and torque.topic == "/ftc_controller/torque"
        assert playback.header_stamp_ns(meas.data) == ticks[k].stamp_ns
        assert playback.header_stamp_ns(torque.data) == ticks[k - 1].stamp_ns
    assert ticks[-1].stamp_ns is None
    played = [m for tk in ticks for m in tk.before + tk.inputs] + tail
    assert not [m for m in played if m.topic.startswith("/ftc_observers/")]
    total = sum(1 for m in bag.messages if not m.topic.startswith("/ftc_observers/"))
    assert len(played) < total  # the observer's /diagnostics are left out too
    assert len(played) > total - 200


# --- bags the player refuses -------------------------------------------------------


def test_refuses_a_missing_bag(tmp_path, capsys):
    assert play_main([str(tmp_path / "nothing")]) == 2
    assert "no such bag directory" in capsys.readouterr().err


def test_refuses_a_bag_without_metadata(tmp_path, capsys):
    (tmp_path / "b").mkdir()
    (tmp_path / "b" / "b_0.mcap").write_bytes(b"")
    assert play_main([str(tmp_path / "b")]) == 2
    assert "no metadata.yaml" in capsys.readouterr().err


def _copy_bag(src: Path, dst: Path) -> Path:
    dst.mkdir()
    for f in src.iterdir():
        (dst / f.name).write_bytes(f.read_bytes())
    return dst


def test_refuses_a_corrupt_bag(recorded, tmp_path, capsys):
    bag = _copy_bag(recorded["bag"], tmp_path / "corrupt")
    mcap = next(bag.glob("*.mcap"))
    data = bytearray(mcap.read_bytes())
    data[len(data) // 3 : len(data) // 3 + 4096] = os.urandom(4096)
    mcap.write_bytes(bytes(data[: len(data) // 2]))
    assert play_main([str(bag)]) == 2
    err = capsys.readouterr().err
    assert "damaged" in err and "recover" in err


def test_refuses_a_file_that_is_not_mcap(recorded, tmp_path, capsys):
    bag = _copy_bag(recorded["bag"], tmp_path / "notmcap")
    next(bag.glob("*.mcap")).write_bytes(b"not an mcap file at all")
    assert play_main([str(bag)]) == 2
    assert "not an MCAP file" in capsys.readouterr().err


def test_refuses_unknown_topics(recorded, capsys):
    assert play_main([str(recorded["bag"]), "--topics", "/no_such_topic"]) == 2
    assert "no topic /no_such_topic" in capsys.readouterr().err


# --- the robot in the bag: /tf, /tf_static, /robot_description -------------------------


def test_bag_carries_tf_and_robot_description_that_decode(recorded):
    """Read with mcap and its ROS 2 decoder, and with rosbags: /tf holds the three arms'
    link frames at the model's forward kinematics, /robot_description the URDF."""
    import yourdfpy
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from rosbags.highlevel import AnyReader

    from puma560_model import kinematics as k

    mcap_file = next(recorded["bag"].glob("*.mcap"))
    got = {"/tf": [], "/tf_static": [], "/robot_description": []}
    with open(mcap_file, "rb") as f:
        for schema, channel, _, msg in make_reader(
            f, decoder_factories=[DecoderFactory()]
        ).iter_decoded_messages(topics=list(got)):
            assert schema.name in ("tf2_msgs/msg/TFMessage", "std_msgs/msg/String")
            got[channel.topic].append(msg)
    assert len(got["/robot_description"]) == 1 and len(got["/tf_static"]) == 1
    robot = yourdfpy.URDF.load(
        io.BytesIO(got["/robot_description"][0].data.encode()), load_meshes=False
    )
    assert list(robot.actuated_joint_names) == ["joint_1", "joint_2", "joint_3"]
    static = {t.child_frame_id: t.header.frame_id for t in got["/tf_static"][0].transforms}
    assert static["true/base_link"] == static["measured/base_link"] == "world"
    assert static["true/wrist_center"] == "true/link_3"
    # 50 per simulated second per arm, each with the three moving frames
    per_arm = {}
    for m in got["/tf"]:
        assert len(m.transforms) == 3
        prefix = m.transforms[0].child_frame_id.split("/")[0]
        per_arm.setdefault(prefix, []).append(m)
    assert set(per_arm) == {"measured", "true", "reference"}
    assert all(len(v) == int(DURATION * 50) + 1 for v in per_arm.values())
    # the true arm's frames are the model's FK of the recorded ground truth at that stamp
    series = series_from_bag(recorded["bag"])
    for m in per_arm["true"][:: len(per_arm["true"]) // 5]:
        stamp = m.transforms[0].header.stamp
        tick = round((stamp.sec + stamp.nanosec * 1e-9) * 1000)
        steps = k.link_transforms(series.q[tick])
        t2 = m.transforms[1].transform  # link_1 -> link_2
        assert [t2.translation.x, t2.translation.y, t2.translation.z] == pytest.approx(
            list(steps[1][:3, 3]), abs=1e-12
        )
        x, y, z, w = k.quaternion(steps[2][:3, :3])
        r = m.transforms[2].transform.rotation
        assert [r.x, r.y, r.z, r.w] == pytest.approx([x, y, z, w], abs=1e-12)
    # rosbags reads the same channels with its Jazzy type store
    from ftc_recording.bag import typestore

    with AnyReader([recorded["bag"]], default_typestore=typestore()) as reader:
        conns = [c for c in reader.connections if c.topic in got]
        n = sum(
            1
            for c, _, raw in reader.messages(connections=conns)
            if reader.deserialize(raw, c.msgtype)
        )
    assert n == sum(len(v) for v in got.values())


def test_start_paused_play_next_then_resume(recorded, ros_context, executor):
    """``--start-paused``: nothing until ``~/play_next`` (one message each), then
    ``~/resume`` plays the rest, in order; the services are std_srvs/Trigger."""
    import threading

    from conftest import DOMAIN_ID
    from rclpy.node import Node
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from std_srvs.srv import Trigger

    topic = "/ftc_controller/torque"
    expected = [m.data for m in playback.load(recorded["bag"]).messages if m.topic == topic]
    node = Node("paused_listener", context=ros_context)
    executor.add_node(node)
    got = []
    qos = QoSProfile(
        history=HistoryPolicy.KEEP_ALL, depth=1, reliability=ReliabilityPolicy.RELIABLE
    )
    node.create_subscription(JointState, topic, lambda d: got.append(bytes(d)), qos, raw=True)
    clients = {
        name: node.create_client(Trigger, f"/ftc_player/{name}")
        for name in ("play_next", "resume", "is_paused")
    }
    env = {**os.environ, "ROS_DOMAIN_ID": str(DOMAIN_ID)}
    proc = subprocess.Popen(
        [
            _install_exe("ftc_recording", "play"),
            str(recorded["bag"]),
            "--topics",
            topic,
            "--start-paused",
            "--rate",
            "4",
            "--wait-for-subscribers",
            "1",
        ],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )

    def call(name, retry=False):
        """The service's answer.  ``retry`` (idempotent services only): ask again while no
        answer came; right after discovery the server's reply writer may not have matched
        the client's reader yet, and that reply is lost (the request itself was served)."""
        client = clients[name]
        deadline = time.monotonic() + 30
        while not client.service_is_ready():
            assert time.monotonic() < deadline, f"no /ftc_player/{name}"
            executor.spin_once(timeout_sec=0.05)
        while True:
            future = client.call_async(Trigger.Request())
            executor.spin_until_future_complete(future, timeout_sec=2 if retry else 30)
            if future.done() or not retry or time.monotonic() > deadline:
                return future.result()
            client.remove_pending_request(future)

    try:
        assert call("is_paused", retry=True).success
        for n in (1, 2, 3):
            assert call("play_next").success
            deadline = time.monotonic() + 30
            while len(got) < n and time.monotonic() < deadline:
                executor.spin_once(timeout_sec=0.05)
            assert len(got) == n
        for _ in range(20):  # nothing more while paused
            executor.spin_once(timeout_sec=0.01)
        assert len(got) == 3
        assert call("resume").success
        done = threading.Event()
        threading.Thread(target=lambda: (proc.wait(), done.set()), daemon=True).start()
        while not done.is_set():
            executor.spin_once(timeout_sec=0.05)
        for _ in range(200):
            if len(got) >= len(expected):
                break
            executor.spin_once(timeout_sec=0.01)
    finally:
        if proc.poll() is None:
            proc.kill()
        out = proc.stdout.read()
    assert proc.returncode == 0, out
    assert got == expected


def test_qos_from_the_recorded_offers(recorded):
    """Latched topics stay latched, data topics keep their recorded depth, overrides win."""
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

    from ftc_recording.player import playback_qos

    bag = playback.load(recorded["bag"])
    state = playback_qos(bag.topics["/fault_injector/state"].qos)
    assert state.durability == DurabilityPolicy.TRANSIENT_LOCAL and state.depth == 1
    data = playback_qos(bag.topics["/joint_states"].qos)
    assert data.durability == DurabilityPolicy.VOLATILE and data.depth == 10_000
    assert data.reliability == ReliabilityPolicy.RELIABLE
    over = playback_qos(bag.topics["/joint_states"].qos, {"reliability": "best_effort"})
    assert over.reliability == ReliabilityPolicy.BEST_EFFORT
    with pytest.raises(playback.PlaybackError):
        playback_qos([], {"deph": 3})


def test_topic_filters_as_ros2_bag_play(recorded):
    bag = playback.load(recorded["bag"])
    only = playback.select(bag, topics=["/joint_states"], regex="^/ftc_controller/")
    assert set(only.topics) == {
        "/joint_states",
        "/ftc_controller/torque",
        "/ftc_controller/reference",
    }
    less = playback.select(bag, exclude_topics=["/rosout"], exclude_regex="^/ftc_observers/")
    assert "/rosout" not in less.topics and "/joint_states" in less.topics
    assert not [t for t in less.topics if t.startswith("/ftc_observers/")]
    with pytest.raises(playback.PlaybackError):
        playback.select(bag, regex="^/nothing$")
