"""The fast paths of ftc_ros.cdr and ftc_ros.validation: the same results as the full decoder
and the full checks, for the graph's messages and for every message that must fall back
(other names, lengths or counts, big endian, NaN and inf, values out of range)."""

import math
import struct

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState

from ftc_common.lockstep import Match, TickMatcher
from ftc_ros import cdr, validation
from puma560_model.joints import JOINT_NAMES

SETTINGS = settings(max_examples=200, deadline=None, database=None)


def bits(values):
    return [struct.pack("<d", v) for v in values]


def same(a, b) -> bool:
    return (
        a.header == b.header
        and tuple(a.name) == tuple(b.name)
        and all(
            bits(getattr(a, f)) == bits(getattr(b, f)) for f in ("position", "velocity", "effort")
        )
    )


def encoded(ns, names, position=(), velocity=(), effort=(), frame_id=""):
    return cdr.encode_joint_state(ns, names, position, velocity, effort, frame_id)


def rclpy_bytes(ns, names, position=(), velocity=(), effort=(), frame_id="") -> bytes:
    m = JointState(name=list(names), position=position, velocity=velocity, effort=effort)
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(ns, 1_000_000_000)
    m.header.frame_id = frame_id
    return serialize_message(m)


def big_endian(ns, names, position=(), velocity=(), effort=()) -> bytes:
    out = bytearray(b"\x00\x00\x00\x00")
    out += struct.pack(">iI", *divmod(ns, 1_000_000_000))

    def string(text):
        raw = text.encode() + b"\0"
        out.extend(b"\0" * (-(len(out) - 4) % 4))
        out.extend(struct.pack(">I", len(raw)) + raw)

    string("")
    out.extend(b"\0" * (-(len(out) - 4) % 4))
    out.extend(struct.pack(">I", len(names)))
    for n in names:
        string(n)
    for seq in (position, velocity, effort):
        out.extend(b"\0" * (-(len(out) - 4) % 4))
        out.extend(struct.pack(">I", len(seq)))
        if seq:
            out.extend(b"\0" * (-(len(out) - 4) % 8))
            out.extend(struct.pack(f">{len(seq)}d", *seq))
    return bytes(out)


#: The layouts of the graph's JointState topics: (position, velocity, effort) lengths.
GRAPH_COUNTS = ((3, 0, 0), (3, 3, 0), (3, 3, 3), (0, 0, 3))


def values(n, start):
    return tuple(start + 0.25 * i for i in range(n))


@pytest.mark.parametrize("counts", GRAPH_COUNTS)
@pytest.mark.parametrize("make", [encoded, rclpy_bytes])
def test_graph_messages_take_the_fast_path_and_decode_the_same(counts, make):
    seqs = [values(n, 1.0 + j) for j, n in enumerate(counts)]
    first = make(1_000_000, JOINT_NAMES, *seqs)
    cdr.decode_joint_state(first)  # the full decoder remembers the layout
    assert any(len(first) == n for n in cdr._fast_layouts)
    for k in range(2, 5):
        data = make(k * 1_000_000 + 7 * 10**9, JOINT_NAMES, *[values(n, k) for n in counts])
        view = cdr.decode_joint_state(data)
        assert same(view, cdr._decode_joint_state_full(data))
        assert view.header.stamp == (7, k * 1_000_000)
        assert view.name is JOINT_NAMES  # what validation's fast path knows
        assert type(view.position) is tuple


def test_same_length_other_names_counts_or_encoding_fall_back():
    base = encoded(5, JOINT_NAMES, (1.0, 2.0, 3.0))
    cdr.decode_joint_state(base)
    others = [
        encoded(6, ("joint_1", "joint_2", "joint_x"), (1.0, 2.0, 3.0)),  # same length
        encoded(6, ("joint_3", "joint_2", "joint_1"), (1.0, 2.0, 3.0)),  # reordered
        encoded(6, JOINT_NAMES, (), (), (1.0, 2.0, 3.0)),  # the counts moved
        encoded(6, JOINT_NAMES, (), (1.0, 2.0, 3.0)),
        encoded(6, JOINT_NAMES, (1.0, 2.0, 3.0), frame_id="abc"),  # longer
        encoded(6, JOINT_NAMES, (1.0, 2.0)),  # shorter
        encoded(6, JOINT_NAMES, (math.nan, math.inf, -0.0)),
        big_endian(6, JOINT_NAMES, (1.0, 2.0, 3.0)),
        big_endian(6, ("joint_1", "joint_2", "joint_x"), (1.0, 2.0, 3.0)),
    ]
    for data in others:
        for _ in range(2):  # first through the full decoder, then (if cached) the fast path
            view = cdr.decode_joint_state(data)
            assert same(view, cdr._decode_joint_state_full(data)), data
        assert same(cdr.decode_joint_state(base), cdr._decode_joint_state_full(base))


def test_truncated_and_corrupted_messages_are_still_refused_after_caching():
    data = encoded(5, JOINT_NAMES, (1.0, 2.0, 3.0), (4.0, 5.0, 6.0))
    cdr.decode_joint_state(data)
    for n in range(len(data)):
        with pytest.raises(validation.BadMessage) as err:
            cdr.decode_joint_state(data[:n])
        assert err.value.reason == "malformed"
    # the effort count (the last 4 bytes) announcing a double that is not there
    bad = data[:-4] + struct.pack("<I", 1)
    with pytest.raises(validation.BadMessage):
        cdr.decode_joint_state(bad)


joint_names = st.lists(
    st.sampled_from(["joint_1", "joint_2", "joint_3", "joint_x", ""]), max_size=4
)
doubles = st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=4)


@SETTINGS
@given(st.lists(st.tuples(joint_names, doubles, doubles, doubles), min_size=1, max_size=6))
def test_any_sequence_of_messages_decodes_as_the_full_decoder(messages):
    for i, (name, p, v, e) in enumerate(messages):
        for data in (encoded(i, name, p, v, e), rclpy_bytes(i, name, p, v, e)):
            assert same(cdr.decode_joint_state(data), cdr._decode_joint_state_full(data))


def full_joint_vector(msg, field, limit=None):
    """validation.joint_vector as it was: the full checks only."""
    return validation.joint_vector(msg._replace(name=list(msg.name)), field, limit)


vector = st.lists(
    st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.sampled_from([1e3, -1e3])),
    min_size=2,
    max_size=4,
)


def outcome(f, *args):
    try:
        return ("ok", bits(f(*args)))
    except validation.BadMessage as err:
        return ("refused", err.reason)


@SETTINGS
@given(vector, st.sampled_from([None, 1e3, 0.5, math.inf]))
def test_validation_fast_path_gives_the_full_checks_outcome(position, limit):
    msg = cdr.decode_joint_state(encoded(1, JOINT_NAMES, position))
    assert outcome(validation.joint_vector, msg, "position", limit) == outcome(
        full_joint_vector, msg, "position", limit
    )
    array = cdr.decode_float64_multi_array(cdr.encode_float64_multi_array(position))
    list_msg = array._replace(data=list(array.data))
    assert outcome(validation.array_vector, array, limit) == outcome(
        validation.array_vector, list_msg, limit
    )


def test_validation_fast_path_refuses_what_the_full_checks_refuse():
    for bad, reason in (
        ((1.0, math.nan, 0.0), "non_finite"),
        ((math.inf, 0.0, 0.0), "non_finite"),
        ((2e3, 0.0, 0.0), "out_of_range"),
        ((1.0, 2.0), "wrong_length"),
    ):
        msg = cdr.decode_joint_state(encoded(1, JOINT_NAMES, bad))
        with pytest.raises(validation.BadMessage) as err:
            validation.joint_vector(msg, "position", limit=1e3)
        assert err.value.reason == reason
    msg = cdr.decode_joint_state(encoded(1, ("joint_3", "joint_2", "joint_1"), (1.0, 2.0, 3.0)))
    assert validation.joint_vector(msg, "position") == (3.0, 2.0, 1.0)


def test_matcher_fast_path_hands_out_what_ready_would():
    a = TickMatcher({"y": 0, "tau": 10})
    a.start_after(0)
    assert a.put("tau", 0, "t0") == []
    assert a.put("y", 10, "y1") == [Match(10, {"tau": "t0", "y": "y1"}, ())]
    assert a.pending == {} and a.done_ns == 10
    assert a.put("y", 20, "y2", required=("y",)) == [Match(20, {"y": "y2"}, ())]
    assert a.put("y", 20, "again").reason == "stale_stamp"
    # two pending: the general path (the older one missed once the newer completes)
    assert a.put("y", 30, "y3") == []
    assert a.put("tau", 30, "t3") == []
    assert [m.missing for m in a.put("y", 40, "y4")] == [("tau",), ()]


def test_stamp_gate_fast_path_agrees_with_check():
    from ftc_common.lockstep import Horizon, StampGate

    for lead in (0, 5):
        for horizon in (None, 10, "h"):
            fast, slow = StampGate(lead_ns=lead), StampGate(lead_ns=lead)
            h = Horizon(min_lead_ns=3)
            for ns in (1, 2, 2, 1, 9, 12, 14, 16, 30, 31, 13, 40):
                if horizon == "h":
                    h.see(ns - 1)
                arg = h if horizon == "h" else horizon
                expected = slow.check(ns, arg)
                if expected is None:
                    slow.last_ns = ns
                assert fast.admit(ns, arg) == expected
                assert fast.last_ns == slow.last_ns
