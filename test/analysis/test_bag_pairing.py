"""The analysis puts the injector's fault (no stamp) at its own tick, in whatever order the
recorder received it.

A bag written here the way the recorder writes one under rclpy's EventsExecutor (send time =
receive time, sequence = the recorder's count of the topic), with the receive order of the
processes layout (one process per node): there the plant's delivery of a ground truth to
the recorder races the injector, which gets the same ground truth, answers it and reaches
the recorder first, now and then (about 3 % of the ticks of a 5 s run); once in a while the
fault comes after the next tick's ground truth instead.  Every fault carries its own tick
number, so a fault at the wrong tick shows.
"""

from pathlib import Path

import numpy as np
import pytest

from ftc_analysis import bag_series
from ftc_analysis.bag_series import series_from_bag
from ftc_recording.bag import BagWriter
from ftc_ros import cdr, topics
from puma560_model.joints import JOINT_NAMES

TICK_NS = 1_000_000  # the paper scenario's 1 kHz
N = 600
T0 = 1_700_000_000_000_000_000  # receive time of step 0 (ns, wall clock)
#: Ticks whose ground truth reaches the recorder after the tick's fault (processes layout;
#: a run of 30 in a row too, more than a step of the offset costs).
LATE_TRUTH = {0, 3, 17, 18, 19, 20, 101, 250, 251, 399, 598, 599, *range(120, 150)}
#: Ticks whose fault reaches the recorder after the next tick's ground truth.
LATE_FAULT = {40, 300}

TYPES = {
    topics.JOINT_STATES: "sensor_msgs/msg/JointState",
    topics.GROUND_TRUTH: "sensor_msgs/msg/JointState",
    topics.UNCERTAINTY_ESTIMATE: "std_msgs/msg/Float64MultiArray",
    topics.FAULT_ESTIMATE: "std_msgs/msg/Float64MultiArray",
    topics.TORQUE_FAULT_ESTIMATE: "std_msgs/msg/Float64MultiArray",
    topics.VELOCITY_ESTIMATE: "sensor_msgs/msg/JointState",
    topics.TORQUE: "sensor_msgs/msg/JointState",
    topics.REFERENCE: "sensor_msgs/msg/JointState",
    topics.FAULT: "std_msgs/msg/Float64MultiArray",
}


def the_fault(k: int) -> tuple:
    """The fault of tick k: its own tick number, to check where it went."""
    return (0.0, float(k), -float(k))


def tick_messages(k: int) -> list:
    """[(receive offset µs after step k's measurement, topic, bytes)] of tick k."""
    ns = k * TICK_NS
    q = (0.1 * k * 1e-3, 0.2, 0.3)

    def js(*fields):
        return cdr.encode_joint_state(ns, JOINT_NAMES, *fields)

    arr = cdr.encode_float64_multi_array
    truth_at = 300 if k in LATE_TRUTH else 20
    fault_at = 1050 if k in LATE_FAULT else 60
    return [
        (0, topics.JOINT_STATES, js(q)),
        (truth_at, topics.GROUND_TRUTH, js(q, (0.0,) * 3, (1.0,) * 3)),
        (fault_at, topics.FAULT, arr(the_fault(k))),
        (100, topics.UNCERTAINTY_ESTIMATE, arr((0.0,) * 3)),
        (110, topics.FAULT_ESTIMATE, arr((0.0,) * 3)),
        (120, topics.TORQUE_FAULT_ESTIMATE, arr((0.0,) * 3)),
        (130, topics.VELOCITY_ESTIMATE, js(q, (0.0,) * 3)),
        (200, topics.TORQUE, js((), (), (1.0,) * 3)),
        (210, topics.REFERENCE, js(q, (0.0,) * 3, (0.0,) * 3)),
    ]


def write_bag(path: Path, keep=lambda topic, k: True, sequence=None) -> Path:
    """The bag of N ticks in receive order.  ``keep(topic, k)`` False leaves a message out;
    ``sequence(topic, k)`` (default: none given, the writer's count) is its MCAP sequence."""
    msgs = []
    for k in range(N):
        for offset_us, topic, data in tick_messages(k):
            if keep(topic, k):
                msgs.append((T0 + k * TICK_NS + offset_us * 1000, topic, data, k))
    w = BagWriter(path)
    for topic, msgtype in TYPES.items():
        w.add_topic(topic, msgtype, [])
    for log_ns, topic, data, k in sorted(msgs, key=lambda m: m[0]):
        w.write(topic, log_ns, data, None, sequence(topic, k) if sequence else None)
    w.close()
    return path


def faults_by_tick(s) -> np.ndarray:
    """The tick number each series tick's fault carries."""
    return np.asarray(s.fault)[:, 1]


def test_the_receive_order_is_that_of_the_processes_layout(tmp_path):
    """The bag's faults are received before their ground truth, or after the next one."""
    rec = bag_series.read_bag(write_bag(tmp_path / "bag"))
    truth = {bag_series._stamp(r.msg): r.log_ns for r in rec.messages[topics.GROUND_TRUTH]}
    faults = rec.messages[topics.FAULT]
    early = {k for k, r in enumerate(faults) if r.sent_ns < truth[k * TICK_NS]}
    late = {k for k, r in enumerate(faults[:-1]) if r.sent_ns > truth[(k + 1) * TICK_NS]}
    assert early == LATE_TRUTH and late == LATE_FAULT
    assert [r.seq for r in faults] == list(range(N))  # the recorder's count


def test_every_fault_is_at_its_own_tick_whatever_the_receive_order(tmp_path):
    s = series_from_bag(write_bag(tmp_path / "bag"))
    assert s.info["gaps"] == {}
    assert s.info["ticks"] == N
    np.testing.assert_array_equal(faults_by_tick(s), np.arange(N))


@pytest.mark.parametrize("gone", [0, 17, 40, 250, N - 1])
def test_a_fault_missing_from_the_bag_leaves_its_tick_out_and_moves_nothing(tmp_path, gone):
    """A gap in the sequence: a message deleted from the bag (or, where the bag has the
    publisher's publication numbers, one the recorder did not get)."""
    bag = write_bag(
        tmp_path / "bag",
        keep=lambda topic, k: (topic, k) != (topics.FAULT, gone),
        sequence=lambda topic, k: k,  # the recorder's count, as it wrote it
    )
    s = series_from_bag(bag)
    assert s.info["gaps"] == {
        topics.FAULT: {
            "missing": 1,
            "first_missing_s": [pytest.approx(gone * 1e-3)],
            "unpaired": 0,
            "duplicates": 0,
        }
    }
    expected = np.delete(np.arange(N), gone)
    np.testing.assert_array_equal(faults_by_tick(s), expected)
    np.testing.assert_allclose(s.t, expected * 1e-3)


def test_a_fault_the_recorder_never_got_is_found_by_the_send_times(tmp_path):
    """Without publication numbers the recorder's count has no gap where it lost one:
    the send times of the faults after it say that their offset moved by one."""
    gone = 200
    bag = write_bag(
        tmp_path / "bag",
        keep=lambda topic, k: (topic, k) != (topics.FAULT, gone),
        sequence=lambda topic, k: k - (topic == topics.FAULT and k > gone),
    )
    s = series_from_bag(bag)
    assert s.info["gaps"][topics.FAULT]["missing"] == 1
    assert s.info["gaps"][topics.FAULT]["first_missing_s"] == [pytest.approx(gone * 1e-3)]
    np.testing.assert_array_equal(faults_by_tick(s), np.delete(np.arange(N), gone))


def test_with_publication_numbers_a_ground_truth_missing_moves_no_fault(tmp_path):
    """The publisher's numbers start at 1; a ground truth missing from the bag costs its
    tick (a tick needs every value), never the fault its neighbours' ticks got."""
    bag = write_bag(
        tmp_path / "bag",
        keep=lambda topic, k: (topic, k) != (topics.GROUND_TRUTH, 300),
        sequence=lambda topic, k: k + 1,
    )
    s = series_from_bag(bag)
    assert set(s.info["gaps"]) == {topics.GROUND_TRUTH}
    np.testing.assert_array_equal(faults_by_tick(s), np.delete(np.arange(N), 300))
