"""What the bag player plays, and in which order: the ROS-free part of :mod:`ftc_recording.player`.

:func:`load` reads a rosbag2 directory (metadata.yaml and its MCAP file) into memory, the
serialized bytes of every message as they were recorded, and refuses a missing, empty or
damaged bag with :class:`PlaybackError` saying what is wrong, before anything is
published.  :func:`select` applies the ``--topics`` / ``--exclude-topics`` / ``--regex`` /
``--exclude-regex`` filters of ``ros2 bag play``.

:func:`lockstep_plan` groups the recorded messages into ticks for one node under test
(:data:`TARGETS`): tick k holds that node's inputs for its step k (for the observer the
measurement stamped t_k and the torque stamped t_{k-1}, docs/graph_contract.md), and every
other recorded message (ground truth, reference, fault, ...) goes where it was recorded,
between the ticks.  The node's own recorded outputs are left out: the node under test
publishes them anew.  The player publishes tick k only once the node has answered tick
k - 1 (its answer topic with the stamp t_{k-1}), so the replay is deterministic whatever
the machine's load.
"""

from __future__ import annotations

import bisect
import dataclasses
import re
import struct
from pathlib import Path

import yaml

from ftc_recording.bag import MCAP_MAGIC, BagMetadataError, mcap_messages, read_metadata


class PlaybackError(ValueError):
    """The bag cannot be played; the message says why."""


@dataclasses.dataclass(frozen=True)
class Topic:
    name: str
    type: str  # e.g. sensor_msgs/msg/JointState
    qos: tuple  # the recorded offered_qos_profiles (dicts, metadata.yaml version 9)


@dataclasses.dataclass(frozen=True)
class Message:
    topic: str
    log_time_ns: int  # when the recorder received it (wall clock)
    data: bytes  # the serialized (CDR) message as recorded


@dataclasses.dataclass
class Bag:
    path: Path
    topics: dict  # name -> Topic
    messages: list  # [Message] in log-time order (stable: file order for equal times)

    @property
    def start_ns(self) -> int:
        return self.messages[0].log_time_ns if self.messages else 0

    @property
    def end_ns(self) -> int:
        return self.messages[-1].log_time_ns if self.messages else 0


def load(path) -> Bag:
    """Every message of the rosbag2 directory ``path``; PlaybackError if it cannot be read."""
    from mcap.exceptions import McapError

    path = Path(path)
    if not path.exists():
        raise PlaybackError(f"{path}: no such bag directory")
    if not path.is_dir():
        raise PlaybackError(f"{path}: not a bag directory (a rosbag2 bag is a directory)")
    try:
        info = read_metadata(path)
    except BagMetadataError as err:
        raise PlaybackError(str(err)) from None
    meta_path = path / "metadata.yaml"
    try:
        files = list(info["relative_file_paths"])
        meta_topics = {
            t["topic_metadata"]["name"]: t["topic_metadata"]
            for t in info["topics_with_message_count"]
        }
    except (KeyError, TypeError) as err:
        raise PlaybackError(f"{meta_path}: not rosbag2 metadata ({err})") from None
    if info.get("storage_identifier") != "mcap":
        raise PlaybackError(
            f"{path}: storage {info.get('storage_identifier')!r}; this player reads MCAP bags"
        )
    if len(files) != 1:
        raise PlaybackError(f"{path}: {len(files)} storage files; this player reads one")
    mcap_path = path / files[0]
    if not mcap_path.is_file():
        raise PlaybackError(f"{path}: metadata.yaml names {files[0]}, which is missing")
    with open(mcap_path, "rb") as f:
        if f.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
            raise PlaybackError(f"{mcap_path}: not an MCAP file (no MCAP magic at its start)")
    topics: dict = {}
    messages: list = []
    try:
        for schema, channel, msg in mcap_messages(mcap_path, log_time_order=True):
            if channel.topic not in topics:
                if schema is None:
                    raise PlaybackError(f"{mcap_path}: topic {channel.topic} has no schema")
                md = meta_topics.get(channel.topic, {})
                qos = md.get("offered_qos_profiles")
                if qos is None or isinstance(qos, str):
                    qos = yaml.safe_load(qos or channel.metadata.get("offered_qos_profiles", "[]"))
                topics[channel.topic] = Topic(
                    channel.topic, md.get("type", schema.name), tuple(qos or ())
                )
            messages.append(Message(channel.topic, msg.log_time, bytes(msg.data)))
    except PlaybackError:
        raise
    except (McapError, EOFError, OSError, ValueError, KeyError, struct.error) as err:
        raise PlaybackError(
            f"{mcap_path}: cannot read the bag, the file is damaged "
            f"({type(err).__name__}: {err}); try python -m ftc_recording.bag_tools recover {path}"
        ) from None
    except Exception as err:  # noqa: BLE001 - a damaged file fails in the reader's depths
        raise PlaybackError(
            f"{mcap_path}: cannot read the bag, the file is damaged "
            f"({type(err).__name__}: {err}); try python -m ftc_recording.bag_tools recover {path}"
        ) from None
    if not messages:
        raise PlaybackError(f"{path}: the bag holds no messages")
    return Bag(path, topics, messages)


def select(
    bag: Bag,
    topics=None,
    exclude_topics=None,
    regex: str | None = None,
    exclude_regex: str | None = None,
) -> Bag:
    """The bag with only the topics ``ros2 bag play``'s filters keep.

    ``topics`` and ``regex`` together keep a topic named in one or matched by the other
    (neither given: every topic); ``exclude_topics`` and ``exclude_regex`` then remove.
    Unknown names in ``topics`` are an error (a typo would otherwise play nothing).
    """
    names = set(bag.topics)
    unknown = sorted(set(topics or ()) - names)
    if unknown:
        raise PlaybackError(f"{bag.path}: no topic {', '.join(unknown)} in the bag")
    keep = set(names)
    if topics or regex:
        pattern = re.compile(regex) if regex else None
        keep = {n for n in names if n in set(topics or ()) or (pattern and pattern.search(n))}
    keep -= set(exclude_topics or ())
    if exclude_regex:
        pattern = re.compile(exclude_regex)
        keep = {n for n in keep if not pattern.search(n)}
    if not keep:
        raise PlaybackError(f"{bag.path}: the topic filters leave nothing to play")
    return Bag(
        bag.path,
        {n: t for n, t in bag.topics.items() if n in keep},
        [m for m in bag.messages if m.topic in keep],
    )


def header_stamp_ns(data: bytes) -> int:
    """The header stamp (ns) of a serialized message whose first field is a std_msgs/Header
    (JointState, DiagnosticArray, TFMessage's transforms excepted), read from its CDR bytes."""
    if len(data) < 12:
        raise PlaybackError("message too short for a header stamp")
    endian = "<" if data[1] & 1 else ">"  # encapsulation: CDR_LE = 0x0001, CDR_BE = 0x0000
    sec, nanosec = struct.unpack_from(endian + "iI", data, 4)
    return sec * 1_000_000_000 + nanosec


# --- lockstep --------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class Input:
    """One input topic of the node under test.

    ``align`` says which tick a message belongs to: ``"stamp"`` by its header stamp, in the
    tick of the trigger stamped the same (``shift`` 0) or of the next trigger (``shift`` 1:
    the observer's torque stamped t_{k-1} is an input of step k); ``"order"`` for unstamped
    messages: the i-th belongs with the i-th message of the topic ``order_of``.
    """

    topic: str
    align: str = "stamp"
    shift: int = 0
    order_of: str | None = None


@dataclasses.dataclass(frozen=True)
class Target:
    """A node under test in lockstep: its inputs, the topic whose stamp says it answered a
    tick, and what it publishes itself (left out of the replay)."""

    node: str
    trigger: str  # the input that starts a step, stamped t_k
    inputs: tuple  # (Input, ...), in the order they are published within a tick
    answer: str  # stamped t_k once the node has done step k
    output_prefix: str  # its topics: /ftc_observers/...
    diagnostics_prefix: str  # its /diagnostics statuses: "ftc_observers: ..."


#: The nodes the player can drive in lockstep (``--lockstep observer``).
TARGETS = {
    "observer": Target(
        node="ftc_observers",
        trigger="/joint_states",
        inputs=(Input("/ftc_controller/torque", shift=1), Input("/joint_states")),
        answer="/ftc_observers/velocity",
        output_prefix="/ftc_observers/",
        diagnostics_prefix="ftc_observers:",
    ),
    "controller": Target(
        node="ftc_controller",
        trigger="/joint_states",
        inputs=(
            Input("/joint_states"),
            Input("/ftc_observers/uncertainty", "order", order_of="/ftc_observers/velocity"),
            Input("/ftc_observers/fault", "order", order_of="/ftc_observers/velocity"),
            Input("/ftc_observers/velocity"),
        ),
        answer="/ftc_controller/torque",
        output_prefix="/ftc_controller/",
        diagnostics_prefix="ftc_controller",
    ),
}


@dataclasses.dataclass
class Tick:
    stamp_ns: int | None  # the trigger's stamp t_k: the answer to wait for (None: no step)
    before: list  # [Message] recorded before this tick's inputs (context, not inputs)
    inputs: list  # [Message] the node's inputs for this step, in publishing order


def _is_target_diagnostics(data: bytes, prefix: str) -> bool:
    from ftc_recording.bag import typestore

    msg = typestore().deserialize_cdr(data, "diagnostic_msgs/msg/DiagnosticArray")
    return any(s.name.startswith(prefix) for s in msg.status)


def lockstep_plan(bag: Bag, target: Target) -> tuple[list, list]:
    """(ticks, tail): the bag as :class:`Tick` s for ``target``, and what comes after the
    last tick.  Raises PlaybackError if the bag lacks the target's inputs."""
    missing = [i.topic for i in target.inputs if i.topic not in bag.topics]
    if missing:
        raise PlaybackError(
            f"{bag.path}: no {', '.join(missing)} in the bag (or filtered out): "
            f"cannot drive the {target.node} node in lockstep"
        )
    by_topic: dict = {}
    for m in bag.messages:
        by_topic.setdefault(m.topic, []).append(m)
    triggers = sorted({header_stamp_ns(m.data) for m in by_topic[target.trigger]})
    n_ticks = len(triggers) + 1  # a last tick for inputs after the last trigger (no step)
    inputs = [[] for _ in range(n_ticks)]
    first_log = [None] * n_ticks
    for order, inp in enumerate(target.inputs):
        msgs = by_topic[inp.topic]
        if inp.align == "stamp":
            stamps = [header_stamp_ns(m.data) for m in msgs]
        else:
            ref = by_topic.get(inp.order_of, [])
            stamps = [header_stamp_ns(m.data) for m in ref[: len(msgs)]]
            msgs = msgs[: len(stamps)]
        for m, s in zip(msgs, stamps, strict=True):
            k = (bisect.bisect_left if inp.shift == 0 else bisect.bisect_right)(triggers, s)
            inputs[k].append((order, s, m))
            if first_log[k] is None or m.log_time_ns < first_log[k]:
                first_log[k] = m.log_time_ns
    input_topics = {i.topic for i in target.inputs}
    context = []
    for m in bag.messages:
        if m.topic in input_topics or m.topic.startswith(target.output_prefix):
            continue
        if m.topic == "/diagnostics" and _is_target_diagnostics(m.data, target.diagnostics_prefix):
            continue
        context.append(m)
    ticks, c, bound = [], 0, None
    for k in range(n_ticks):
        if first_log[k] is not None:
            bound = first_log[k] if bound is None else max(bound, first_log[k])
        before = []
        while bound is not None and c < len(context) and context[c].log_time_ns < bound:
            before.append(context[c])
            c += 1
        ordered = [m for _, _, m in sorted(inputs[k], key=lambda e: (e[0], e[1]))]
        ticks.append(Tick(triggers[k] if k < len(triggers) else None, before, ordered))
    return ticks, context[c:]
