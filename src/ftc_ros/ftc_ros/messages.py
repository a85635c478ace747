"""Stamps, raw subscriptions decoded by :mod:`ftc_ros.cdr`, and publishing the hot types."""

from __future__ import annotations

from builtin_interfaces.msg import Time
from rclpy.event_handler import SubscriptionEventCallbacks
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from ftc_common.senders import FOREIGN, SenderGuard
from ftc_ros import cdr
from ftc_ros.topics import DATA_QOS, PUBLISHER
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

    On a topic of the contract (``topics.PUBLISHER``) a :class:`SenderGuard`
    (``refusals.guard``) checks each message's publication sequence number first: a message
    of a publisher the contract does not name is refused (``foreign_publisher``) before it is
    decoded, and a second publisher matching the subscription is looked up at once (matched
    event).  Under rclpy's EventsExecutor, which passes no message info, a foreign publisher
    makes the input untrusted as soon as it matches.
    """
    from ftc_ros.runtime import process_executor

    decode = DECODERS[msg_type]
    sender = PUBLISHER.get(topic)
    guard = None
    # rclpy's EventsExecutor of these wheels fails on a callback that takes message info.
    sequence = process_executor() != "events"
    if sender is not None:

        def publishers():
            return [i.node_name for i in node.get_publishers_info_by_topic(topic)]

        guard = refusals.guard = SenderGuard(topic, sender, publishers, sequence)

    def refuse_foreign() -> None:
        names = ", ".join(guard.foreign) or "another publisher"
        refusals.refuse(BadMessage(FOREIGN, f"from {names}, not {guard.sender}"))
        refusals.sender_changed()

    def on_data(data: bytes) -> None:
        try:
            msg = decode(data)
        except BadMessage as err:
            refusals.refuse(err)
            return
        callback(msg)

    if guard is None:
        on_bytes = on_data
    elif sequence:

        def on_bytes(data: bytes, info) -> None:
            if guard.admit(info["publication_sequence_number"]) is not None:
                refuse_foreign()
                return
            on_data(data)

    else:
        admit = guard.admit

        def on_bytes(data: bytes) -> None:
            # The sender's message in a clean run (trusted, its first message seen): decode
            # and hand on in this one frame, as guard.admit(None) would take it.
            if guard.untrusted is None and guard.last is not None:
                try:
                    msg = decode(data)
                except BadMessage as err:
                    refusals.refuse(err)
                    return
                callback(msg)
                return
            if admit(None) is not None:
                refuse_foreign()
                return
            on_data(data)

    events = None
    if guard is not None:

        def on_matched(status) -> None:
            if status.current_count > 1:
                guard.matched()
                refusals.sender_changed()

        events = SubscriptionEventCallbacks(matched=on_matched)
    return node.create_subscription(
        msg_type,
        topic,
        wrap(on_bytes) if wrap else on_bytes,
        qos,
        raw=True,
        event_callbacks=events,
    )


def publish_joint_state(
    publisher, stamp_ns: int, position=(), velocity=(), effort=(), names: tuple = JOINT_NAMES
) -> None:
    """Publish a JointState of the joints ``names`` (the node's robot's,
    :func:`ftc_ros.validation.joint_names`; default the PUMA preset's), serialized by
    :mod:`ftc_ros.cdr`."""
    publisher.publish(cdr.encode_joint_state(stamp_ns, names, position, velocity, effort))


def publish_array(publisher, values) -> None:
    """Publish a Float64MultiArray (empty layout), serialized by :mod:`ftc_ros.cdr`."""
    publisher.publish(cdr.encode_float64_multi_array(values))
