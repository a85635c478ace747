#!/usr/bin/env python3
"""Cost of one publish + take of a JointState within one process, deserialized or raw.

What is measured: one node on an EventsExecutor publishes a sensor_msgs/JointState (3 names,
3 positions) on DATA_QOS and takes it back in its own callback, which publishes the next
one, ``--messages`` times; wall and CPU time per message.  Variants: the subscription takes
a Python message or the serialized bytes (``raw=True``); the publisher publishes a message
or bytes; a second subscription on the same topic (one more take per message); and the
graph's own path: raw take decoded by ``ftc_ros.cdr``, bytes encoded by it for each publish.

Why: in the graph_container every tick is ~10 takes and 9 publications within one process;
this says what raw (serialized) subscriptions and publications would save per message, and
(last row) what one more subscriber in another process, such as a recorder of its own,
costs the publishing process for each message.

    python bench/message_costs.py
"""

from __future__ import annotations

import argparse
import os
import struct
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from benchinfo import machine_info, write_results  # noqa: E402

#: A subscriber in a process of its own (what a recorder in another process is to the graph).
REMOTE_SUBSCRIBER = """
import sys, rclpy, rclpy.executors
from rclpy.experimental import EventsExecutor
from sensor_msgs.msg import JointState
from ftc_ros import topics
rclpy.init(domain_id=int(sys.argv[1]))
node = rclpy.create_node("message_costs_remote")
node.create_subscription(JointState, "/message_costs", lambda m: None, topics.DATA_QOS, raw=True)
ex = EventsExecutor()
ex.add_node(node)
try:
    while rclpy.ok():
        ex.spin_once(timeout_sec=0.1)
except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
    pass                                     # SIGTERM/SIGINT at the end of the row
"""


def one(
    raw_sub: bool,
    raw_pub: bool,
    subscribers: int,
    n: int,
    domain: int,
    codec: bool = False,
    remote: bool = False,
) -> dict:
    import rclpy
    from rclpy.experimental import EventsExecutor
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState

    from ftc_ros import cdr, topics

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain)
    node = rclpy.create_node("message_costs", context=ctx)
    executor = EventsExecutor(context=ctx)
    executor.add_node(node)
    pub = node.create_publisher(JointState, "/message_costs", topics.DATA_QOS)
    msg = JointState(name=["joint_1", "joint_2", "joint_3"], position=[0.1, 0.2, 0.3])
    data = serialize_message(msg)
    count = [0]

    def on_message(m):
        count[0] += 1
        if codec:
            cdr.decode_joint_state(m).position[0]
        elif raw_sub:
            struct.unpack_from("<iI", m, 4)  # the stamp, as a raw reader would
        else:
            m.position[0]
        if count[0] < n:
            if codec:
                pub.publish(cdr.encode_joint_state(count[0], msg.name, msg.position))
            else:
                pub.publish(data if raw_pub else msg)

    for i in range(subscribers):
        node.create_subscription(
            JointState,
            "/message_costs",
            on_message if i == 0 else (lambda m: None),
            topics.DATA_QOS,
            raw=raw_sub,
        )
    far = None
    if remote:
        far = subprocess.Popen([sys.executable, "-c", REMOTE_SUBSCRIBER, str(domain)])
        deadline = time.monotonic() + 30.0
        while pub.get_subscription_count() < subscribers + 1:  # readiness, polled
            if time.monotonic() > deadline:
                far.kill()
                raise SystemExit("message_costs: the remote subscriber never matched")
            executor.spin_once(timeout_sec=0.05)
    cpu0, wall0 = time.process_time(), time.perf_counter()
    pub.publish(data if raw_pub else msg)
    while count[0] < n:
        executor.spin_once(timeout_sec=1.0)
    wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
    if far is not None:
        far.terminate()
        far.wait(10)
    executor.shutdown()
    node.destroy_node()
    ctx.try_shutdown()
    return {
        "raw_subscription": raw_sub,
        "raw_publish": raw_pub,
        "cdr_codec": codec,
        "subscribers": subscribers,
        "remote_subscriber": remote,
        "messages": n,
        "wall_us_per_message": wall / n * 1e6,
        "cpu_us_per_message": cpu / n * 1e6,
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--messages", type=int, default=20000)
    ap.add_argument("--domain-id", type=int, default=150 + os.getpid() % 80)
    ap.add_argument(
        "--out", type=Path, help="JSON output (default bench/results/message_costs.json)"
    )
    args = ap.parse_args(argv)
    machine = machine_info()
    one(False, False, 1, min(args.messages, 2000), args.domain_id)  # warm-up, discarded
    rows = [
        one(rs, rp, k, args.messages, args.domain_id, codec, remote)
        for rs, rp, k, codec, remote in (
            (False, False, 1, False, False),
            (True, False, 1, False, False),
            (False, True, 1, False, False),
            (True, True, 1, False, False),
            (False, False, 2, False, False),
            (True, True, 1, True, False),
            (True, True, 1, True, True),
        )
    ]
    print(
        "publish + take of one JointState in one process (EventsExecutor), per message; "
        "CPU of this process only:"
    )
    print(
        "raw take  raw publish  ftc_ros.cdr  subscribers  + one in another process  "
        "wall µs  CPU µs"
    )
    for r in rows:
        print(
            f"{str(r['raw_subscription']):9s} {str(r['raw_publish']):12s} "
            f"{str(r['cdr_codec']):13s} {r['subscribers']:11d}  "
            f"{str(r['remote_subscriber']):25s}"
            f"  {r['wall_us_per_message']:7.1f} {r['cpu_us_per_message']:7.1f}"
        )
    path = write_results(
        "message_costs",
        {
            "command": "python bench/message_costs.py " + " ".join(argv or sys.argv[1:]),
            "results": rows,
        },
        machine,
        args.out,
    )
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
