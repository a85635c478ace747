"""The whole graph as a user runs it: real node processes, lockstep, fault by service, bag.

One run of ``python -m ftc_bringup.run_scenario`` (module-scoped: the slow part), then
checks on its bag with two independent readers, its analysis and its consistency with the
headless run of the same scenario.
"""

import json
from pathlib import Path

import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from ftc_analysis.bag_series import series_from_bag

from rosutil import record_run

pytestmark = pytest.mark.graph

# Onset just after the diagnosis' calibration (0.5 s + 2 s), where joint 3's fault
# 4 sin(t) is 2.06 rad/s^2 (at the paper's 10 s it is 2.18): not a near-zero start.
DURATION, ONSET, RATE = 3.5, 2.6, 1000.0
TICKS = int(DURATION * RATE) + 1  # steps 0..N, each published once
FIXED_RATE = (
    "/clock",
    "/joint_states",
    "/puma_sim/ground_truth",
    "/ftc_controller/torque",
    "/ftc_controller/reference",
    "/fault_injector/fault",
    "/ftc_observers/velocity",
    "/ftc_observers/uncertainty",
    "/ftc_observers/fault",
    "/ftc_observers/torque_fault",
)
#: The observer's latched diagnosis topics: one message at the first measurement, one more
#: on each change.  The paper fault flags joints 2 and 3 (on one tick or two); the paper
#: method has no actuator view, so its actuator topics say NaN once; the robust method's
#: actuator view flags actuators 2 and 3, and 1, which φ also loads in torque space (on
#: three ticks, or two).
LATCHED = {
    "/ftc_observers/fault_status": 2,
    "/ftc_observers/fault_onset": 2,
    "/ftc_observers/fault_flag_time": 2,
}
ACTUATOR_TOPICS = ("/ftc_observers/actuator_status", "/ftc_observers/actuator_onset")


#: (layout, executor, diagnosis method) of the runs: the runner's default layout with the
#: default method, and one process per node on a standalone node's default executor with
#: the paper's method.
RUNS = (("container", "events", "robust"), ("processes", "single", "paper"))


@pytest.fixture(scope="module", params=RUNS, ids=["-".join(r) for r in RUNS])
def run(tmp_path_factory, request):
    """A 3.5 s lockstep run of the paper's graph, fault at 2.6 s.

    ``paper``: NN learning off, so the diagnosis calibrates its thresholds on
    [0.5 s, 2.5 s) (with the paper scenario's in-run learning it would be armed only after
    8.2 s); ``robust``: the pretrained NN, armed at 0.5 s.
    """
    tmp = tmp_path_factory.mktemp("graph")
    layout, executor, method = request.param
    args = ("--mode", "ftc", "--layout", layout, "--executor", executor)
    args += ("--set", f"ftc_observers.method={method}")
    scenario, out = record_run(tmp, "graph", DURATION, ONSET, args)
    return {
        "bag": tmp / "bags" / "graph",
        "results": tmp / "results" / "graph",
        "stdout": out.stdout,
        "scenario": scenario,
        "layout": layout,
        "method": method,
    }


def metadata(bag: Path) -> dict:
    return yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]


def test_bag_has_every_topic_and_one_message_per_tick(run):
    info = metadata(run["bag"])
    counts = {
        t["topic_metadata"]["name"]: t["message_count"] for t in info["topics_with_message_count"]
    }
    for topic in FIXED_RATE:
        assert counts.get(topic) == TICKS, f"{topic}: {counts.get(topic)} != {TICKS}"
    for topic in ("/diagnostics", "/fault_injector/state", "/rosout"):
        assert counts.get(topic, 0) > 0, topic
    # at most as many as the changes: joints 2 and 3 may be flagged on one tick or two
    actuator_changes = {"paper": 1, "robust": 3}[run["method"]]
    latched = LATCHED | dict.fromkeys(ACTUATOR_TOPICS, actuator_changes)
    for topic, least in latched.items():
        assert least <= counts.get(topic, 0) <= least + 1, (topic, counts.get(topic))
    assert info["message_count"] == sum(counts.values())
    assert info["duration"]["nanoseconds"] > 0
    from ftc_bringup.graph import NODES

    processes = {"container": "1 process", "processes": f"{len(NODES)} processes"}[run["layout"]]
    assert "bag: " in run["stdout"] and f"graph connected: {processes}, " in run["stdout"]


def test_bag_read_by_mcap_with_ros2_decoder(run):
    info = metadata(run["bag"])
    (mcap_file,) = run["bag"].glob("*.mcap")
    assert info["relative_file_paths"] == [mcap_file.name]
    with open(mcap_file, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        schemas = {s.name: s for s in summary.schemas.values()}
        assert {s.encoding for s in schemas.values()} == {"ros2msg"}
        assert b"float64[] position" in schemas["sensor_msgs/msg/JointState"].data
        assert {c.message_encoding for c in summary.channels.values()} == {"cdr"}
        stamps = [
            m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
            for *_, m in reader.iter_decoded_messages(topics=["/joint_states"])
        ]
    assert stamps == [k * 1_000_000 for k in range(TICKS)]


def test_analysis_finds_the_fault_on_joints_2_and_3(run):
    m = json.loads((run["results"] / "bag_metrics.json").read_text())["metrics"]
    assert m["faulty_joints"] == [2, 3]
    assert m["flagged_joints"] == [2, 3] and m["false_alarm_joints"] == []
    # onset estimate and flag time (from /ftc_observers/fault_flag_time), named apart: the
    # paper method raises the flag diag_persistence - 1 = 4 ticks after the onset estimate
    assert m["flag_time_recorded"] is True
    for onset_error, flag_delay in zip(m["onset_error"][1:], m["flag_delay"][1:], strict=True):
        assert 0.0 <= onset_error < flag_delay < 0.02  # within 20 ms of onset
        if run["method"] == "paper":
            assert flag_delay - onset_error == pytest.approx(0.004, abs=1e-9)
    assert m["onset_error"][0] is None and m["flag_delay"][0] is None
    assert m["isolation_view"] == "joint" and m["isolation_correct"] is True
    assert "| flag delay after T_f (s) | – / 0.0" in run["stdout"]
    assert "| onset estimate after T_f (s) | – / " in run["stdout"]
    assert len(list((run["results"] / "figures").glob("*.png"))) >= 4


def test_graph_reproduces_the_headless_run_bit_for_bit(run, tmp_path):
    from ftc_analysis.analyze import COMPARED, compare_headless
    from ftc_analysis.bag_series import scenario_of_bag

    s = series_from_bag(run["bag"])
    assert s.mode == "ftc" and s.info["ticks"] == TICKS
    # the scenario as the run resolved it (the file with the runner's --set on top)
    recorded = tmp_path / "recorded.yaml"
    recorded.write_text(scenario_of_bag(run["bag"])[0])
    diff = compare_headless(s, recorded)
    assert diff["ticks_compared"] == TICKS - 1
    assert {k: v for k, v in diff.items() if k != "ticks_compared"} == dict.fromkeys(COMPARED, 0.0)
