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

Once a second (wall clock) it reports its per-topic counts on ``/diagnostics``.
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

from ftc_recording.bag import message_definition
from ftc_recording.bag_pipe import BagPipe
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
        self.bag = BagPipe(out, compression=v["compression"])
        self.subs = {}
        self.skipped: set[str] = set()
        self.pub_diag = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, topics.DATA_QOS)
        self.create_timer(v["discovery_period"], self.discover)
        self.create_timer(v["write_period"], self.bag.hand_over)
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
                cls,
                topic,
                lambda data, t=topic: self.bag.write(t, time.time_ns(), data),
                qos,
                raw=True,
            )
            self.get_logger().info(f"recording {topic} [{msgtype}]")

    def subscription_qos(self, infos) -> QoSProfile:
        reliable = all(i.qos_profile.reliability == ReliabilityPolicy.RELIABLE for i in infos)
        latched = all(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in infos)
        return QoSProfile(
            history=HistoryPolicy.KEEP_LAST,
            depth=self.depth,
            reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
            durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
        )

    def report(self) -> None:
        counts = [KeyValue(key=name, value=str(n)) for name, n in self.bag.counts.items()]
        status = DiagnosticStatus(
            level=DiagnosticStatus.OK,
            name="recorder",
            message=f"{self.bag.message_count} messages in {self.bag.path}",
            hardware_id=str(self.bag.path),
            values=counts,
        )
        self.pub_diag.publish(DiagnosticArray(status=[status]))

    def close(self) -> None:
        code = self.bag.close()
        # The context may be shut down already (signal): print rather than log to /rosout.
        if code == 0:
            print(
                f"recorder: bag closed: {self.bag.path} ({self.bag.message_count} messages)",
                file=sys.stderr,
            )
        else:
            print(f"recorder: the writer of {self.bag.path} exited with {code}", file=sys.stderr)


def main(args=None):
    return runtime.run_node(Recorder, "recorder", args, on_exit=Recorder.close)


if __name__ == "__main__":
    sys.exit(main())
