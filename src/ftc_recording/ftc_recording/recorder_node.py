"""recorder: records every topic of the graph, as received, into a rosbag2 MCAP bag.

Topics are discovered while running (polled from the ROS graph) and subscribed with
``raw=True``, so the exact serialized bytes the publishers sent are stored (re-serializing
with these wheels appends junk bytes).  The subscription QoS is adapted to the publishers,
as ``ros2 bag record`` does: reliable unless a publisher is best-effort, transient-local
when every publisher is (latched state topics), depth ``queue_depth``.

A subscription callback only appends the bytes and their receive time to a buffer; every
``write_period`` the buffer goes through a pipe to a writer process of the recorder's own
(:mod:`ftc_recording.bag_pipe`), which writes the MCAP file.  So the recorder's executor
does little per message and never waits for the disk, which is what matters when it shares
a process and an executor with the graph's nodes (the runner's ``graph_container``, as
rosbag2's recorder is loaded into a component container so that recording costs no
traffic between processes; BENCHMARKS.md, section 4).

On SIGINT or SIGTERM, and if the recorder is killed hard, the writer finishes the bag
(summary, index, metadata.yaml) with everything handed over to it.  Once a second the
writer flushes the chunk in progress to disk, so if both are killed (or the power fails)
``python -m ftc_recording.bag_tools recover <bag>`` loses at most the last second.

Each message is stored with its receive time (MCAP log time), its publisher's send time
(the middleware's source timestamp: MCAP publish time, as rosbag2 stores it) and the
publisher's publication sequence number (MCAP sequence), from the subscription's message
info (under rclpy's EventsExecutor, which cannot pass it, the send time is the receive time
and the sequence the topic's count).

With ``scenario_file`` set, that file (the parameter file the graph's nodes were given)
goes into the bag as the attachment ``scenario.yaml`` and as metadata.yaml's
``custom_data`` entry of the same name (:meth:`ftc_recording.bag.BagWriter.attach`); the
analysis reads it back.

Once a second (wall clock) it reports its per-topic counts on ``/diagnostics``.

If the writer process fails (a full disk, a read-only file system) the recorder prints one
line on standard error, ``recorder: bag writer failed: the writer of <bag> exited with 5:
bag_pipe: <bag>: disk error, recording stopped: <cause>; ...``, reports it on
``/diagnostics`` (level ERROR) and exits with ``EXIT_DISK`` (5, :mod:`ftc_common.exit_codes`):
the bag could not be written.
"""

from __future__ import annotations

import importlib
import re
import sys
import time
from datetime import datetime
from pathlib import Path

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from ftc_common.exit_codes import EXIT_DISK
from ftc_recording.bag import SCENARIO_ATTACHMENT, message_definition
from ftc_recording.bag_pipe import BagPipe, WriterFailed
from ftc_recording.recorder_parameters import NODE_PARAMETERS
from ftc_ros import params, runtime, topics


def message_class(msgtype: str):
    """Python class of e.g. ``sensor_msgs/msg/JointState`` (what rosidl_runtime_py does)."""
    package, kind, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{package}.{kind}"), name)


def _duration(d) -> dict:
    return {"sec": d.nanoseconds // 1_000_000_000, "nsec": d.nanoseconds % 1_000_000_000}


def qos_dict(q) -> dict:
    """An endpoint's QoS as rosbag2 metadata version 9 writes it."""
    return {
        "history": q.history.name.lower(),
        "depth": q.depth,
        "reliability": q.reliability.name.lower(),
        "durability": q.durability.name.lower(),
        "deadline": _duration(q.deadline),
        "lifespan": _duration(q.lifespan),
        "liveliness": q.liveliness.name.lower(),
        "liveliness_lease_duration": _duration(q.liveliness_lease_duration),
        "avoid_ros_namespace_conventions": q.avoid_ros_namespace_conventions,
    }


class Recorder(Node):
    def __init__(self, **kwargs):
        super().__init__("recorder", **kwargs)
        v = params.declare_table(self, NODE_PARAMETERS)
        out = v["output"] or str(Path("bags") / datetime.now().strftime("%Y%m%d_%H%M%S"))
        self.exclude = re.compile(v["exclude"]) if v["exclude"] else None
        self.depth = v["queue_depth"]
        scenario = Path(v["scenario_file"]).read_bytes() if v["scenario_file"] else None
        self.bag = BagPipe(out, compression=v["compression"])
        if scenario is not None:
            self.bag.attach(*SCENARIO_ATTACHMENT, scenario, time.time_ns())
        self.failed: str | None = None
        # EventsExecutor (these wheels) fails on a callback that takes message info.
        self.message_info = runtime.process_executor() != "events"
        self.subs = {}
        self.skipped: set[str] = set()
        self.pub_diag = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, topics.DATA_QOS)
        self.create_timer(v["discovery_period"], self.discover)
        self.create_timer(v["write_period"], self.hand_over)
        self.create_timer(v["flush_period"], self.bag.flush)
        self.create_timer(1.0, self.report)
        self.get_logger().info(f"recording every topic into {self.bag.path}")
        self.discover()

    def discover(self) -> None:
        for topic, types in self.get_topic_names_and_types():
            if topic in self.subs or topic in self.skipped:
                continue
            if self.exclude and self.exclude.search(topic):
                self.skipped.add(topic)
                continue
            infos = self.get_publishers_info_by_topic(topic)
            if not infos:
                continue  # only subscribers so far: nothing to record
            msgtype = types[0]
            try:
                message_definition(msgtype)
                cls = message_class(msgtype)
            except (KeyError, ImportError, AttributeError, ValueError) as err:
                self.get_logger().warning(f"not recording {topic} [{msgtype}]: {err}")
                self.skipped.add(topic)
                continue
            qos = self.subscription_qos(infos)
            digest = None
            if infos[0].topic_type_hash is not None:
                digest = str(infos[0].topic_type_hash)
            self.bag.add_topic(
                topic,
                msgtype,
                [qos_dict(i.qos_profile) for i in infos],
                digest if digest and digest.startswith("RIHS01_") else None,
            )
            self.subs[topic] = self.create_subscription(
                cls, topic, self.callback(topic), qos, raw=True
            )
            self.get_logger().info(f"recording {topic} [{msgtype}]")

    def callback(self, topic: str):
        """The subscription callback of ``topic``: with the message info (send time, sequence
        number) where the executor passes it; rclpy's EventsExecutor of these wheels fails on
        such a callback, so under it (FTC_EXECUTOR=events) the send time is the receive time."""
        write = self.bag.write
        if not self.message_info:
            return lambda data: write(topic, time.time_ns(), data)
        return lambda data, info: write(
            topic,
            info.get("received_timestamp") or time.time_ns(),
            data,
            info.get("source_timestamp"),
            info.get("publication_sequence_number"),
        )

    def subscription_qos(self, infos) -> QoSProfile:
        reliable = all(i.qos_profile.reliability == ReliabilityPolicy.RELIABLE for i in infos)
        latched = all(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in infos)
        return QoSProfile(
            history=HistoryPolicy.KEEP_LAST,
            depth=self.depth,
            reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
            durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
        )

    def hand_over(self) -> None:
        if self.failed:
            return  # said once; the process is on its way out
        try:
            self.bag.hand_over()
        except WriterFailed as err:
            self.failed = str(err)
            print(f"recorder: bag writer failed: {err}", file=sys.stderr, flush=True)
            self.report()
            raise SystemExit(EXIT_DISK) from None

    def report(self) -> None:
        counts = [KeyValue(key=name, value=str(n)) for name, n in self.bag.counts.items()]
        status = DiagnosticStatus(
            level=DiagnosticStatus.ERROR if self.failed else DiagnosticStatus.OK,
            name="recorder",
            message=f"bag writer failed: {self.failed}"
            if self.failed
            else f"{self.bag.message_count} messages in {self.bag.path}",
            hardware_id=str(self.bag.path),
            values=counts,
        )
        self.pub_diag.publish(DiagnosticArray(status=[status]))

    def close(self) -> None:
        code = self.bag.close(relay=not self.failed)  # a failure was said once already
        # The context may be shut down already (signal): print rather than log to /rosout.
        if code == 0:
            print(
                f"recorder: bag closed: {self.bag.path} ({self.bag.message_count} messages)",
                file=sys.stderr,
            )
        elif not self.failed:  # else said already
            print(f"recorder: {self.bag.failure()}", file=sys.stderr)


def main(args=None):
    return runtime.run_node(Recorder, "recorder", args, on_exit=Recorder.close)


if __name__ == "__main__":
    sys.exit(main())
