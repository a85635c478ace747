"""Bags: the writer read back by two independent readers, recovery, the recorder process."""

import os
import shutil
import signal
from pathlib import Path

import pytest
import rclpy
import yaml
from diagnostic_msgs.msg import DiagnosticArray
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from ftc_bringup.processes import NodeProcess, pids_with, ros_args
from ftc_recording.bag import BagWriter, recover, typestore
from ftc_recording.bag_pipe import BagPipe
from ftc_ros import services, topics

from rosutil import spin_until

QOS = [{"history": "keep_last", "depth": 100, "reliability": "reliable", "durability": "volatile"}]


def joint_state_cdr(k):
    store = typestore()
    JS = store.types["sensor_msgs/msg/JointState"]
    Header, Time = store.types["std_msgs/msg/Header"], store.types["builtin_interfaces/msg/Time"]
    import numpy as np

    msg = JS(
        header=Header(stamp=Time(sec=k // 1000, nanosec=(k % 1000) * 1_000_000), frame_id=""),
        name=["joint_1", "joint_2", "joint_3"],
        position=np.array([k, 2.0 * k, 3.0 * k]),
        velocity=np.array([], dtype=float),
        effort=np.array([], dtype=float),
    )
    return bytes(store.serialize_cdr(msg, "sensor_msgs/msg/JointState"))


def rosbags_read(path):
    with AnyReader([Path(path)], default_typestore=typestore()) as r:
        return [(c.topic, t, r.deserialize(raw, c.msgtype)) for c, t, raw in r.messages()]


def write_bag(path, n, compression="none"):
    w = BagWriter(path, compression=compression)
    w.add_topic("/joint_states", "sensor_msgs/msg/JointState", QOS)
    for k in range(n):
        w.write("/joint_states", 1_000_000_000 + k * 1_000_000, joint_state_cdr(k))
    return w


@pytest.mark.parametrize("compression", ["none", "zstd", "lz4"])
def test_bag_read_back_by_rosbags_and_mcap(tmp_path, compression):
    w = write_bag(tmp_path / "bag", 500, compression)
    w.close()
    meta = yaml.safe_load((tmp_path / "bag" / "metadata.yaml").read_text())
    info = meta["rosbag2_bagfile_information"]
    assert info["version"] == 9 and info["storage_identifier"] == "mcap"
    assert info["message_count"] == 500
    assert info["starting_time"]["nanoseconds_since_epoch"] == 1_000_000_000
    assert info["duration"]["nanoseconds"] == 499 * 1_000_000
    topic = info["topics_with_message_count"][0]
    assert topic["message_count"] == 500 and topic["topic_metadata"][
        "type_description_hash"
    ].startswith("RIHS01_")
    msgs = rosbags_read(tmp_path / "bag")
    assert [m.position[1] for _, _, m in msgs] == [2.0 * k for k in range(500)]
    with open(tmp_path / "bag" / "bag_0.mcap", "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        decoded = list(reader.iter_decoded_messages())
    assert decoded[0][0].encoding == "ros2msg" and decoded[0][1].message_encoding == "cdr"
    assert "MSG: std_msgs/Header" in decoded[0][0].data.decode()  # definitions embedded
    assert [d.header.stamp.nanosec for *_, d in decoded][:3] == [0, 1_000_000, 2_000_000]


def test_flushed_data_survives_a_hard_kill_and_recovers(tmp_path):
    w = write_bag(tmp_path / "bag", 300)
    w.flush()  # what the recorder does once a second
    for k in range(300, 350):  # written after the last flush: may be lost
        w.write("/joint_states", 1_000_000_000 + k * 1_000_000, joint_state_cdr(k))
    # A hard kill leaves the file as it is on disk now: no summary, no metadata.yaml.
    killed = tmp_path / "killed"
    killed.mkdir()
    shutil.copy(tmp_path / "bag" / "bag_0.mcap", killed / "killed_0.mcap")
    assert not (killed / "metadata.yaml").exists()
    meta = recover(killed)
    count = meta["rosbag2_bagfile_information"]["message_count"]
    assert 300 <= count <= 350
    msgs = rosbags_read(killed)
    assert [m.position[0] for _, _, m in msgs] == list(range(count))


def test_one_metadata_reader_for_the_analysis_the_player_and_the_tools(tmp_path, capsys):
    from ftc_analysis.bag_series import BagError, recorded_scenario
    from ftc_recording import bag_tools, playback
    from ftc_recording.bag import BagMetadataError, read_metadata

    write_bag(tmp_path / "bag", 5).close()
    info = read_metadata(tmp_path / "bag")
    assert info["relative_file_paths"] == ["bag_0.mcap"] and info["message_count"] == 5
    assert recorded_scenario(tmp_path / "bag") == (None, "none recorded")
    assert "Messages:          5" in bag_tools.info(tmp_path / "bag")
    (tmp_path / "bare").mkdir()
    (tmp_path / "odd").mkdir()
    (tmp_path / "odd" / "metadata.yaml").write_text("rosbag2_bagfile_information: {}\n")
    for bad, why in (("nothing", "not a bag directory"), ("bare", "no metadata.yaml"),
                     ("odd", "not rosbag2 metadata")):  # fmt: skip
        with pytest.raises(BagMetadataError, match=why):
            read_metadata(tmp_path / bad)
        with pytest.raises(BagError, match=why):
            recorded_scenario(tmp_path / bad)
        if bad != "nothing":  # the player says so in its own words
            with pytest.raises(playback.PlaybackError, match=why):
                playback.load(tmp_path / bad)
        assert bag_tools.main(["info", str(tmp_path / bad)]) == 2
        assert why in capsys.readouterr().err


def test_one_mcap_reader_gives_the_messages_and_attachments_to_analysis_and_player(tmp_path):
    from ftc_analysis.bag_series import SCENARIO_NAME, read_bag, recorded_scenario
    from ftc_recording import playback
    from ftc_recording.bag import mcap_attachments, mcap_messages

    w = write_bag(tmp_path / "bag", 20)
    w.attach(SCENARIO_NAME, "application/yaml", b"puma_sim: {}\n", 1_000_000_000)
    w.close()
    mcap = tmp_path / "bag" / "bag_0.mcap"
    logged = [m.log_time for _, _, m in mcap_messages(mcap)]
    assert logged == [1_000_000_000 + k * 1_000_000 for k in range(20)]
    assert [a.name for a in mcap_attachments(mcap)] == [SCENARIO_NAME]
    assert recorded_scenario(tmp_path / "bag") == ("puma_sim: {}\n", f"attachment {SCENARIO_NAME}")
    rec = read_bag(tmp_path / "bag")
    assert rec.attachments == {SCENARIO_NAME: b"puma_sim: {}\n"}
    assert [r.log_ns for r in rec.messages["/joint_states"]] == logged
    bag = playback.load(tmp_path / "bag")
    assert [m.log_time_ns for m in bag.messages] == logged


def test_bag_pipe_writes_what_it_was_handed_and_finishes_the_bag(tmp_path):
    """The recorder's writer process (ftc_recording.bag_pipe): every message handed over is in
    the finished bag, in order, with its receive time, after any number of hand-overs."""
    pipe = BagPipe(tmp_path / "bag")
    pipe.add_topic("/joint_states", "sensor_msgs/msg/JointState", QOS)
    for k in range(3000):
        pipe.write("/joint_states", 1_000_000_000 + k * 1_000_000, joint_state_cdr(k))
        if k % 100 == 99:
            pipe.hand_over()
        if k == 1500:
            pipe.flush()
    assert pipe.counts == {"/joint_states": 3000}
    assert pipe.close() == 0
    info = yaml.safe_load((tmp_path / "bag" / "metadata.yaml").read_text())[
        "rosbag2_bagfile_information"
    ]
    assert info["message_count"] == 3000
    msgs = rosbags_read(tmp_path / "bag")
    assert [m.position[0] for _, _, m in msgs] == list(range(3000))
    assert [t for _, t, _ in msgs][-1] == 1_000_000_000 + 2999 * 1_000_000


def test_bag_pipe_refuses_a_used_directory_and_reports_a_dead_writer(tmp_path):
    (tmp_path / "used").mkdir()
    (tmp_path / "used" / "x").write_text("")
    with pytest.raises(FileExistsError):
        BagPipe(tmp_path / "used")
    pipe = BagPipe(tmp_path / "bag")
    pipe.proc.kill()
    pipe.proc.wait(10)
    with pytest.raises(RuntimeError, match="exited"):
        pipe.hand_over()
    assert pipe.close() != 0


def start_when_recorded(executor, probe, plant):
    """Start the plant (autostart off) once the recorder subscribes to all its topics.

    The recorder subscribes topic by topic as it discovers them; a plant that started on the
    first matched subscription could publish before the others are matched.
    """
    plant.start()
    plant_topics = (topics.CLOCK, topics.GROUND_TRUTH, topics.JOINT_STATES)
    spin_until(
        executor,
        lambda: all(
            probe.count_subscribers(t) >= (2 if t == topics.JOINT_STATES else 1)
            for t in plant_topics
        ),
        timeout=30,
        what="the recorder to subscribe to the plant's topics",
    )
    client = probe.create_client(Trigger, "/puma_sim/start")
    answer = services.call_service(probe, client, Trigger.Request(), 30.0, executor=executor)
    assert answer.success, answer.message


def recorder_and_plant(ros_context, executor, ros_env, tmp_path):
    """A recorder process, a real-time 200 Hz plant process (not started yet), and a probe
    node that keeps every /joint_states it receives: (bag, recorder, plant, probe, seen)."""
    bag = tmp_path / "run"
    rec = NodeProcess(
        "ftc_recording",
        "recorder",
        ros_args({"output": str(bag)}),
        env=ros_env,
        log_path=tmp_path / "recorder.log",
    ).start()
    plant = NodeProcess(
        "puma_sim",
        "plant",
        ros_args({"timing": "realtime", "rate": 200.0, "autostart": False, "start_nodes": "none"}),
        env=ros_env,
        log_path=tmp_path / "plant.log",
    )
    probe = rclpy.create_node("probe", context=ros_context)
    seen = []
    probe.create_subscription(JointState, topics.JOINT_STATES, seen.append, topics.DATA_QOS)
    executor.add_node(probe)
    return bag, rec, plant, probe, seen


def test_recorder_process_records_every_message_and_closes_on_sigterm(
    ros_context, executor, ros_env, tmp_path
):
    bag, rec, plant, probe, seen = recorder_and_plant(ros_context, executor, ros_env, tmp_path)
    reports = []  # the recorder's /joint_states count, 1 Hz
    probe.create_subscription(
        DiagnosticArray,
        topics.DIAGNOSTICS,
        lambda m: reports.extend(
            int(kv.value)
            for s in m.status
            if s.name == "recorder"
            for kv in s.values
            if kv.key == topics.JOINT_STATES
        ),
        topics.DATA_QOS,
    )
    try:
        start_when_recorded(executor, probe, plant)
        spin_until(executor, lambda: len(seen) >= 300, timeout=30, what="300 ticks")
        assert plant.stop() == 0
        # What the recorder received is what it must write: let it take its queue first
        # (as the runner does), then SIGTERM.
        spin_until(
            executor,
            lambda: len(reports) >= 2 and reports[-1] == reports[-2] > 0,
            timeout=30,
            what="the recorder's count to settle",
        )
        rec.proc.send_signal(signal.SIGTERM)
        rec_code = rec.proc.wait(30)
    finally:
        plant.stop()
        rec.stop()
    assert rec_code == 0, rec.output()
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    counts = {
        t["topic_metadata"]["name"]: t["message_count"] for t in info["topics_with_message_count"]
    }
    msgs = [m for topic, _, m in rosbags_read(bag) if topic == "/joint_states"]
    stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in msgs]
    # No gap, and everything the recorder had received when it got SIGTERM is in the bag.
    # (Whether its subscriptions matched before step 0 is the starter's business: the graph
    # runner waits for that, and test_graph.py checks the bag from step 0.)
    first = stamps[0] // 5_000_000
    assert stamps == [(first + k) * 5_000_000 for k in range(len(stamps))]
    assert counts["/joint_states"] == len(stamps) >= max(reports) >= len(seen) - 1 - first
    # SIGINT may land between a real-time step's measurement (first) and its ground truth
    # and clock (once its command is here, or at the next tick): at most one tick apart.
    assert abs(counts["/clock"] - counts["/joint_states"]) <= 1
    assert abs(counts["/puma_sim/ground_truth"] - counts["/clock"]) <= 1


def seconds_lost(seen, msgs) -> float:
    """Stamp of the last /joint_states the probe saw less the bag's last one (s)."""
    last, kept = seen[-1].header.stamp, msgs[-1].header.stamp
    return (last.sec + last.nanosec * 1e-9) - (kept.sec + kept.nanosec * 1e-9)


def test_recorder_killed_hard_leaves_a_finished_bag(ros_context, executor, ros_env, tmp_path):
    """SIGKILL of the recorder node: its writer process gets the end of its pipe and
    finishes the bag with everything handed over (every write_period, 0.02 s)."""
    bag, rec, plant, probe, seen = recorder_and_plant(ros_context, executor, ros_env, tmp_path)
    try:
        start_when_recorded(executor, probe, plant)
        spin_until(executor, lambda: len(seen) >= 500, timeout=30, what="500 ticks")
        (writer,) = pids_with("ftc_recording.bag_pipe", str(bag))
        rec.proc.kill()  # SIGKILL: no chance to close anything
        rec.proc.wait(10)
        n_seen = len(seen)
        spin_until(
            executor,
            lambda: not pids_with("ftc_recording.bag_pipe", str(bag)),
            timeout=30,
            what=f"the writer (pid {writer}) to finish the bag",
        )
    finally:
        plant.stop()
        rec.stop()
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    msgs = [m for topic, _, m in rosbags_read(bag) if topic == "/joint_states"]
    assert info["message_count"] >= len(msgs) > 0
    assert seconds_lost(seen[:n_seen], msgs) <= 0.5  # hand-over every 0.02 s, + slack


def test_recorder_and_writer_killed_hard_lose_at_most_the_last_second(
    ros_context, executor, ros_env, tmp_path
):
    """Both processes SIGKILLed (a power loss): recover keeps every flushed chunk."""
    bag, rec, plant, probe, seen = recorder_and_plant(ros_context, executor, ros_env, tmp_path)
    try:
        start_when_recorded(executor, probe, plant)
        spin_until(executor, lambda: len(seen) >= 500, timeout=30, what="500 ticks")
        (writer,) = pids_with("ftc_recording.bag_pipe", str(bag))
        os.kill(writer, signal.SIGKILL)  # no chance to close the bag
        rec.proc.kill()
        rec.proc.wait(10)
        n_seen = len(seen)
    finally:
        plant.stop()
        rec.stop()
    assert not (bag / "metadata.yaml").exists()
    meta = recover(bag)["rosbag2_bagfile_information"]
    msgs = [m for topic, _, m in rosbags_read(bag) if topic == "/joint_states"]
    assert meta["message_count"] > 0
    assert seconds_lost(seen[:n_seen], msgs) <= 1.5  # flush every 1 s, + delivery slack
