"""The graph on another arm than the paper's: the Panda (7 joints) over ROS, lockstep.

One run of ``python -m ftc_bringup.run_scenario`` on the shipped Panda scenario
(module-scoped: the slow part), then checks on its bag: every per-tick topic sized by the
arm, the run equal to the headless run of the same scenario bit for bit (the comparison
``ftc_analysis.analyze --compare-headless`` makes), and ``/tf`` drawing the Panda's links
where the arm's forward kinematics puts them.
"""

import math
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from arm_model.kernels import forward_kinematics
from arm_model.robot import load_robot
from ftc_analysis.bag_series import scenario_of_bag, series_from_bag
from ftc_analysis.headless import scenario_for

from rosutil import record_run

pytestmark = pytest.mark.graph

ROBOT = "panda"
DURATION, ONSET, RATE = 1.5, 1.0, 1000.0
TICKS = int(DURATION * RATE) + 1


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """A 1.5 s lockstep run of the Panda scenario, its fault (joints 2 and 3) at 1 s."""
    tmp = tmp_path_factory.mktemp("graph_arms")
    _, out = record_run(tmp, ROBOT, DURATION, ONSET, ("--mode", "ftc"), base=scenario_for(ROBOT))
    return {"bag": tmp / "bags" / ROBOT, "stdout": out.stdout}


def messages(bag: Path, topics: list):
    (mcap_file,) = bag.glob("*.mcap")
    with open(mcap_file, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        return [(c.topic, m) for _, c, _, m in reader.iter_decoded_messages(topics=topics)]


def test_every_per_tick_topic_carries_the_arm_s_joints(run):
    robot = load_robot(ROBOT)
    got = messages(
        run["bag"],
        [
            "/joint_states",
            "/ftc_controller/torque",
            "/fault_injector/fault",
            "/ftc_observers/fault",
        ],
    )
    by_topic = {}
    for topic, m in got:
        by_topic.setdefault(topic, []).append(m)
    assert {t: len(v) for t, v in by_topic.items()} == dict.fromkeys(by_topic, TICKS)
    for m in by_topic["/joint_states"] + by_topic["/ftc_controller/torque"]:
        assert tuple(m.name) == robot.joint_names
    assert {len(m.position) for m in by_topic["/joint_states"]} == {robot.n}
    assert {len(m.effort) for m in by_topic["/ftc_controller/torque"]} == {robot.n}
    for topic in ("/fault_injector/fault", "/ftc_observers/fault"):
        assert {len(m.data) for m in by_topic[topic]} == {robot.n}
    # the fault (the paper's shape on joints 2 and 3) was applied after its onset
    assert any(m.data[1] != 0.0 for m in by_topic["/fault_injector/fault"])


def test_panda_graph_reproduces_the_headless_run_bit_for_bit(run, tmp_path):
    from ftc_analysis.analyze import COMPARED, compare_headless

    s = series_from_bag(run["bag"])
    assert s.mode == "ftc" and s.info["ticks"] == TICKS and s.q.shape == (TICKS, 7)
    recorded = tmp_path / "recorded.yaml"
    recorded.write_text(scenario_of_bag(run["bag"])[0])
    diff = compare_headless(s, recorded)
    assert diff["ticks_compared"] == TICKS - 1
    assert {k: v for k, v in diff.items() if k != "ticks_compared"} == dict.fromkeys(COMPARED, 0.0)
    # the true uncertainty is the Panda's (not zero, not the PUMA's three columns)
    assert s.delta.shape == (TICKS, 7) and np.abs(s.delta).max() > 0.0


def _matrix(t) -> np.ndarray:
    x, y, z, w = t.rotation.x, t.rotation.y, t.rotation.z, t.rotation.w
    m = np.eye(4)
    m[:3, :3] = [
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ]
    m[:3, 3] = t.translation.x, t.translation.y, t.translation.z
    return m


def test_tf_draws_the_panda_s_links_at_its_forward_kinematics(run):
    robot = load_robot(ROBOT)
    got = messages(
        run["bag"], ["/tf", "/tf_static", "/robot_description", "/puma_sim/ground_truth"]
    )
    (description,) = [m.data for topic, m in got if topic == "/robot_description"]
    assert description == robot.urdf_xml
    static = {
        (t.header.frame_id, t.child_frame_id): t.transform
        for topic, m in got
        if topic == "/tf_static"
        for t in m.transforms
    }
    assert ("world", "true/panda_link0") in static
    assert ("true/panda_link7", "true/panda_link8") in static  # the flange, fixed
    moving = {}
    for topic, m in got:
        if topic == "/tf":
            for t in m.transforms:
                ns = t.header.stamp.sec * 10**9 + t.header.stamp.nanosec
                moving.setdefault((t.child_frame_id, ns), (t.header.frame_id, t.transform))
    links = robot.link_names  # panda_link0 .. panda_link8
    children = {child for child, _ in moving if child.startswith("true/")}
    assert children == {f"true/{name}" for name in links[1:8]}
    # One drawn state of the true arm, composed down the tree, is the arm's forward
    # kinematics at the ground truth of that stamp.
    truth = {
        m.header.stamp.sec * 10**9 + m.header.stamp.nanosec: np.array(m.position)
        for topic, m in got
        if topic == "/puma_sim/ground_truth"
    }
    stamps = sorted(ns for child, ns in moving if child == "true/panda_link7" and ns > 0)
    ns = stamps[len(stamps) // 2]
    fk = forward_kinematics(robot.model, truth[ns])
    pose = np.eye(4)
    for i, name in enumerate(links[1:8], start=1):
        parent, transform = moving[(f"true/{name}", ns)]
        assert parent == f"true/{links[i - 1]}"
        pose = pose @ _matrix(transform)
        np.testing.assert_allclose(pose, fk[i], atol=1e-9)
    flange = pose @ _matrix(static[("true/panda_link7", "true/panda_link8")])
    np.testing.assert_allclose(flange, fk[8], atol=1e-9)
    assert not math.isclose(float(np.abs(truth[ns]).sum()), 0.0)
