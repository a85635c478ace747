"""ftc_ros.cdr against two independent serializers: rclpy's (the middleware's) and rosbags'.

Every field survives both ways, bit for bit (NaN and signed zeros included), for any names,
frame ids and sequence lengths; big-endian messages decode too; and bytes that are not a
message are refused with reason ``malformed``, never another exception.
"""

import math
import struct

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from hypothesis import given, settings
from hypothesis import strategies as st
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.typesys import Stores, get_typestore
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from ftc_ros import cdr, messages, validation
from puma560_model.akb_model import JOINT_NAMES

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
SETTINGS = settings(max_examples=300, deadline=None, database=None)

doubles = st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=7)
#: Text a ROS string can carry: UTF-8 encodable (no lone surrogates), no NUL.
ros_text = st.characters(blacklist_categories=("Cs",), blacklist_characters="\0")
names = st.lists(st.text(ros_text, max_size=9), max_size=5)
stamps = st.integers(0, 2**31 * 10**9 - 1)


def bits(values):
    """Values as their IEEE 754 bit patterns (NaN == NaN, -0.0 != 0.0)."""
    return [struct.pack("<d", v) for v in values]


def same_joint_state(view, msg) -> bool:
    return (
        view.header.stamp == (msg.header.stamp.sec, msg.header.stamp.nanosec)
        and view.header.frame_id == msg.header.frame_id
        and list(view.name) == list(msg.name)
        and all(
            bits(getattr(view, f)) == bits(getattr(msg, f))
            for f in ("position", "velocity", "effort")
        )
    )


def joint_state(ns, name, position, velocity, effort, frame_id=""):
    m = JointState(name=name, position=position, velocity=velocity, effort=effort)
    m.header.stamp = messages.stamp(ns)
    m.header.frame_id = frame_id
    return m


@SETTINGS
@given(stamps, names, doubles, doubles, doubles, st.text(ros_text, max_size=4))
def test_joint_state_both_ways_with_rclpy(ns, name, position, velocity, effort, frame_id):
    msg = joint_state(ns, name, position, velocity, effort, frame_id)
    ours = cdr.encode_joint_state(ns, name, position, velocity, effort, frame_id)
    assert same_joint_state(cdr.decode_joint_state(ours), deserialize_message(ours, JointState))
    # rclpy's bytes: uninitialised padding and trailing bytes; decoded twice (names cache)
    theirs = serialize_message(msg)
    assert same_joint_state(cdr.decode_joint_state(theirs), msg)
    assert same_joint_state(cdr.decode_joint_state(theirs), msg)


@SETTINGS
@given(stamps, names, doubles, doubles, doubles, st.booleans())
def test_joint_state_against_rosbags_either_endianness(
    ns, name, position, velocity, effort, little
):
    ours = cdr.encode_joint_state(ns, name, position, velocity, effort)
    theirs = TYPESTORE.deserialize_cdr(ours, "sensor_msgs/msg/JointState")  # exact size only
    assert list(theirs.name) == name and bits(theirs.effort) == bits(effort)
    be = TYPESTORE.serialize_cdr(theirs, "sensor_msgs/msg/JointState", little_endian=little)
    view = cdr.decode_joint_state(be)
    assert view.name == tuple(name) and view.header.stamp == divmod(ns, 10**9)
    assert [bits(getattr(view, f)) for f in ("position", "velocity", "effort")] == [
        bits(position),
        bits(velocity),
        bits(effort),
    ]


@SETTINGS
@given(
    doubles,
    st.lists(
        st.tuples(
            st.text(ros_text, max_size=5), st.integers(0, 2**32 - 1), st.integers(0, 2**32 - 1)
        ),
        max_size=3,
    ),
    st.integers(0, 2**32 - 1),
)
def test_float64_multi_array_with_any_layout(data, dims, offset):
    msg = Float64MultiArray(data=data)
    msg.layout.dim = [MultiArrayDimension(label=a, size=b, stride=c) for a, b, c in dims]
    msg.layout.data_offset = offset
    assert bits(cdr.decode_float64_multi_array(serialize_message(msg)).data) == bits(data)
    ours = cdr.encode_float64_multi_array(data)
    back = deserialize_message(ours, Float64MultiArray)
    assert bits(back.data) == bits(data) and back.layout.data_offset == 0 and not back.layout.dim
    assert bits(TYPESTORE.deserialize_cdr(ours, "std_msgs/msg/Float64MultiArray").data) == bits(
        data
    )
    types = TYPESTORE.types
    rosbags_msg = types["std_msgs/msg/Float64MultiArray"](
        layout=types["std_msgs/msg/MultiArrayLayout"](
            dim=[
                types["std_msgs/msg/MultiArrayDimension"](label=a, size=b, stride=c)
                for a, b, c in dims
            ],
            data_offset=offset,
        ),
        data=np.array(data, dtype=np.float64),
    )
    for little in (True, False):
        be = TYPESTORE.serialize_cdr(
            rosbags_msg, "std_msgs/msg/Float64MultiArray", little_endian=little
        )
        assert bits(cdr.decode_float64_multi_array(be).data) == bits(data)


@given(stamps)
def test_clock_both_ways(ns):
    ours = cdr.encode_clock(ns)
    assert deserialize_message(ours, Clock).clock == Time(sec=ns // 10**9, nanosec=ns % 10**9)
    msg = Clock(clock=messages.stamp(ns))
    assert cdr.decode_clock(serialize_message(msg)).clock == divmod(ns, 10**9)


def test_views_pass_the_same_validation_as_messages():
    ns = 1_234_000_000
    view = cdr.decode_joint_state(cdr.encode_joint_state(ns, JOINT_NAMES[::-1], (3.0, 2.0, 1.0)))
    assert validation.joint_vector(view, "position") == (1.0, 2.0, 3.0)  # reordered by name
    assert messages.stamp_ns(view.header.stamp) == ns
    with pytest.raises(validation.BadMessage, match="wrong_length"):
        validation.joint_vector(view, "effort")
    nan = cdr.decode_float64_multi_array(cdr.encode_float64_multi_array((1.0, math.nan, 0.0)))
    with pytest.raises(validation.BadMessage, match="non_finite"):
        validation.array_vector(nan)


DECODERS = (cdr.decode_joint_state, cdr.decode_float64_multi_array, cdr.decode_clock)


def test_every_truncation_is_refused():
    full = {
        cdr.decode_joint_state: cdr.encode_joint_state(5, JOINT_NAMES, (1.0,) * 3, (2.0,) * 3),
        cdr.decode_float64_multi_array: cdr.encode_float64_multi_array((1.0, 2.0, 3.0)),
        cdr.decode_clock: cdr.encode_clock(5),
    }
    for decode, data in full.items():
        decode(data)
        for n in range(len(data)):
            with pytest.raises(validation.BadMessage) as err:
                decode(data[:n])
            assert err.value.reason == "malformed", (decode.__name__, n)


def test_absurd_counts_and_encodings_are_refused_without_allocating():
    huge = cdr.CDR_LE + b"\0\0" + struct.pack("<III", 0, 0, 2**32 - 1)  # 4 billion doubles
    with pytest.raises(validation.BadMessage, match="doubles announced"):
        cdr.decode_float64_multi_array(huge)
    names = (
        cdr.CDR_LE
        + b"\0\0"
        + struct.pack("<iII", 0, 0, 1)
        + b"\0\0\0\0"
        + struct.pack("<I", 2**31)
    )
    with pytest.raises(validation.BadMessage, match="elements announced"):
        cdr.decode_joint_state(names)
    xcdr2 = b"\x00\x07\x00\x00" + cdr.encode_clock(0)[4:]
    with pytest.raises(validation.BadMessage, match="not plain CDR"):
        cdr.decode_clock(xcdr2)
    bad_utf8 = cdr.CDR_LE + b"\0\0" + struct.pack("<iII", 0, 0, 2) + b"\xff\0"
    with pytest.raises(validation.BadMessage, match="utf-8"):
        cdr.decode_joint_state(bad_utf8)


@settings(max_examples=2000, deadline=None, database=None)
@given(
    st.sampled_from(DECODERS),
    st.binary(max_size=120),
    st.sampled_from([b"", cdr.CDR_LE + b"\0\0", cdr.CDR_BE + b"\0\0"]),
)
def test_any_bytes_decode_or_are_refused_as_malformed(decode, data, prefix):
    try:
        decode(prefix + data)
    except validation.BadMessage as err:
        assert err.reason == "malformed"
