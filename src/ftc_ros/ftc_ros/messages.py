"""Stamps, raw subscriptions decoded by :mod:`ftc_ros.cdr`, and publishing the hot types."""

from __future__ import annotations

from builtin_interfaces.msg import Time
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from ftc_ros import cdr
from ftc_ros.topics import DATA_QOS
from ftc_ros.validation import BadMessage, Refusals
from puma560_model.joints import JOINT_NAMES


def stamp(ns: int) -> Time:
    """builtin_interfaces/Time from integer nanoseconds."""
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def stamp_ns(t: Time) -> int:
    """Integer nanoseconds of a builtin_interfaces/Time."""
    return t.sec * 1_000_000_000 + t.nanosec


#: Decoder of each message type the nodes subscribe to (raw, see :func:`subscribe`).
DECODERS = {
    JointState: cdr.decode_joint_state,
    Float64MultiArray: cdr.decode_float64_multi_array,
    Clock: cdr.decode_clock,
}


def subscribe(node, msg_type, topic: str, callback, refusals: Refusals, qos=DATA_QOS, wrap=None):
    """A raw subscription whose bytes :mod:`ftc_ros.cdr` decodes before ``callback``.

    ``callback`` gets a view with the message's field names, as it would a message.  Bytes
    that are not a well-formed ``msg_type`` are refused (reason ``malformed``) and counted
    in ``refusals``.  ``wrap`` (e.g. :meth:`CallbackTime.wrap`) wraps decoding and callback.
    rclpy's own conversion costs about 10 µs more per message (BENCHMARKS.md, section 6).
    """
    decode = DECODERS[msg_type]

    def on_bytes(data: bytes) -> None:
        try:
            msg = decode(data)
        except BadMessage as err:
            refusals.refuse(err)
            return
        callback(msg)

    return node.create_subscription(
        msg_type, topic, wrap(on_bytes) if wrap else on_bytes, qos, raw=True
    )


def publish_joint_state(publisher, stamp_ns: int, position=(), velocity=(), effort=()) -> None:
    """Publish a JointState of the three joints, serialized by :mod:`ftc_ros.cdr`."""
    publisher.publish(cdr.encode_joint_state(stamp_ns, JOINT_NAMES, position, velocity, effort))


def publish_array(publisher, values) -> None:
    """Publish a Float64MultiArray (empty layout), serialized by :mod:`ftc_ros.cdr`."""
    publisher.publish(cdr.encode_float64_multi_array(values))
