"""send_trajectory: send the controller a joint trajectory and wait until it is done.

Sends a ``trajectory_msgs/JointTrajectory`` to ``/ftc_controller/joint_trajectory`` (the
joint_trajectory_controller's topic and semantics) and follows the controller's
``"ftc_controller: trajectory"`` statuses on ``/diagnostics`` for it::

    send_trajectory moves.yaml                   # a YAML file (joint_names, points, start)
    send_trajectory moves.csv --start 4.0        # a CSV file, from t = 4 s of simulation time
    send_trajectory --to 0.3 -0.2 0.1 --duration 2.0   # one pose in 2 s, minimum jerk
    send_trajectory --stop                       # an empty trajectory: stop where it is

The start (``header.stamp``) is ``--start`` s of simulation time, else the file's
``start``, else zero: the controller's next tick.  The controller checks the trajectory
(names, values, times, its limits) and says why it refuses one; this tool only reads the
file.

Exit codes (:mod:`ftc_common.exit_codes`): 0 done (the reference reached the last point;
for ``--stop``, took effect); 2 bad usage or a file that cannot be read; 4 refused by the
controller (the reason is printed); 7 no controller subscribed within ``--timeout`` s, or
it went away before the trajectory was done; 8 replaced by another trajectory before it
was done; 9 not done within ``--wait-timeout`` s (wall); 130 interrupted.

Callable as ``send_trajectory`` (on PATH after ``. install/setup.sh``), ``python -m
ftc_controller.send_trajectory`` or ``ros2 run ftc_controller send_trajectory``.
"""

from __future__ import annotations

# First: Ctrl-C during the slow imports below ends the tool quietly (exit 130).
import ftc_ros.interrupt  # noqa: F401

# isort: split
import argparse
import math
import sys
import time

from ftc_common.exit_codes import (
    EXIT_INTERRUPTED,
    EXIT_OK,
    EXIT_REFUSED,
    EXIT_REPLACED,
    EXIT_TIMEOUT,
    EXIT_UNREACHABLE,
    EXIT_USAGE,
)
from ftc_controller import joint_trajectory as jt

#: The tool's outcomes, by their exit codes.
DONE, REFUSED, USAGE = EXIT_OK, EXIT_REFUSED, EXIT_USAGE
UNREACHABLE, REPLACED, WAIT_TIMEOUT = EXIT_UNREACHABLE, EXIT_REPLACED, EXIT_TIMEOUT
STATUS = "ftc_controller: trajectory"


def parse_args(argv=None):
    ap = argparse.ArgumentParser(
        prog="send_trajectory",
        description=__doc__.split("\n\n")[0],
        epilog=__doc__.split("\n\n", 1)[1].split("\n\nCallable")[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    what = ap.add_mutually_exclusive_group(required=True)
    what.add_argument("file", nargs="?", help="trajectory file (.yaml/.yml or .csv)")
    what.add_argument("--to", type=float, nargs="+", metavar="Q", help="target pose (rad)")
    what.add_argument("--stop", action="store_true", help="stop at the current position")
    ap.add_argument("--duration", type=float, help="s for --to")
    ap.add_argument("--start", type=float, help="start, s of simulation time (0 = next tick)")
    ap.add_argument("--node", default="/ftc_controller", help="controller (default %(default)s)")
    ap.add_argument(
        "--robot",
        default="puma560_3dof",
        help="the controller's robot: its joint names are the default ones (default %(default)s)",
    )
    ap.add_argument("--timeout", type=float, default=5.0, help="s to wait for the controller")
    ap.add_argument(
        "--wait-timeout", type=float, default=0.0, help="s (wall) to wait for done; 0 = no limit"
    )
    args = ap.parse_args(argv)
    if args.to is not None and not (
        args.duration is not None and math.isfinite(args.duration) and args.duration > 0
    ):
        ap.error("--to needs --duration T with T > 0 s")
    if not (math.isfinite(args.timeout) and args.timeout > 0):
        ap.error(f"--timeout must be a finite number of seconds > 0, got {args.timeout!r}")
    if args.start is not None and not (math.isfinite(args.start) and args.start >= 0):
        ap.error(f"--start must be a time >= 0 s, got {args.start!r}")
    return args


def build(args):
    """(names, times ns, positions, velocities, accelerations, stamp ns) to send."""
    from arm_model.robot import load_robot

    names = load_robot(getattr(args, "robot", "puma560_3dof")).joint_names
    start = None
    if args.stop:
        tr = None
    elif args.to is not None:
        tr = jt.move_to(names, args.to, args.duration)
    else:
        tr, start = jt.load_file(args.file, names)
    if args.start is not None:
        start = args.start
    stamp = 0 if not start else jt._ns(start)
    if tr is None:
        return [], [], [], [], [], stamp, None

    def rows(a):
        return [[] for _ in tr.times] if a is None else [[float(x) for x in r] for r in a]

    times_ns = [int(round(t * 1e9)) for t in tr.times]
    return (
        list(tr.names), times_ns, rows(tr.positions), rows(tr.velocities),
        rows(tr.accelerations), stamp, tr,
    )  # fmt: skip


def message(names, times_ns, pos, vel, acc, stamp):
    from builtin_interfaces.msg import Duration
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    from ftc_ros.messages import stamp as to_stamp

    msg = JointTrajectory(joint_names=list(names))
    msg.header.stamp = to_stamp(stamp)
    for t, p, v, a in zip(times_ns, pos, vel, acc, strict=True):
        d = Duration(sec=t // 1_000_000_000, nanosec=t % 1_000_000_000)
        msg.points.append(
            JointTrajectoryPoint(positions=p, velocities=v, accelerations=a, time_from_start=d)
        )
    return msg


def spin_until(node, predicate, deadline: float | None) -> bool:
    import rclpy

    while not predicate():
        if deadline is not None and time.monotonic() > deadline:
            return False
        rclpy.spin_once(node, timeout_sec=0.05)
    return True


def run(args, node) -> int:
    from diagnostic_msgs.msg import DiagnosticArray
    from trajectory_msgs.msg import JointTrajectory

    from ftc_ros import topics

    names, times_ns, pos, vel, acc, stamp, _ = build(args)
    dig = jt.digest(names, times_ns, pos, vel, acc, stamp)
    events = []

    def on_diag(msg):
        for s in msg.status:
            if s.name == STATUS:
                events.append({kv.key: kv.value for kv in s.values})

    # Transient local (depth 1): a recorder that discovers the topic after the message was
    # sent still gets it (and records it latched); the controller's volatile subscription
    # matches it as any publisher's.
    pub = node.create_publisher(
        JointTrajectory, args.node.rstrip("/") + "/joint_trajectory", topics.LATCHED_QOS
    )
    sub = node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, on_diag, topics.DATA_QOS)
    deadline = time.monotonic() + args.timeout
    if not spin_until(
        node, lambda: pub.get_subscription_count() > 0 and sub.get_publisher_count() > 0, deadline
    ):
        print(
            f"send_trajectory: no controller subscribed to {pub.topic_name} within "
            f"{args.timeout:g} s (is the run going, on this shell's ROS_DOMAIN_ID?)",
            file=sys.stderr,
        )
        return UNREACHABLE
    pub.publish(message(names, times_ns, pos, vel, acc, stamp))
    print(f"sent trajectory {dig}: {len(times_ns)} points, start {stamp * 1e-9:g} s")
    code = follow(node, pub, args, dig, not names, events)
    if code != UNREACHABLE:
        linger(node, pub)
    return code


def follow(node, pub, args, dig: str, stop: bool, events: list) -> int:
    """Until the controller says the trajectory ``dig`` is done, refused or replaced."""
    wait = time.monotonic() + args.wait_timeout if args.wait_timeout > 0 else None
    seen = 0
    active = False

    def gone() -> bool:
        return pub.get_subscription_count() == 0

    while True:
        if not spin_until(node, lambda n=seen: len(events) > n or gone(), wait):
            print(f"send_trajectory: not done within {args.wait_timeout:g} s", file=sys.stderr)
            return WAIT_TIMEOUT
        if len(events) == seen and gone():
            print("send_trajectory: the controller went away before the trajectory was done")
            return UNREACHABLE
        for ev in events[seen:]:
            mine = ev.get("digest") == dig
            kind = ev.get("event")
            if mine:
                print(f"{kind}: {ev.get('detail', '')}")
            if mine and kind == "refused":
                return REFUSED
            if mine and kind == "superseded":
                return REPLACED
            if mine and kind == "active":
                active = True
                if stop:  # a stop is done when it takes effect
                    return DONE
            if mine and kind == "done":
                return DONE
            if active and not mine and kind == "active":
                print(f"replaced by trajectory {ev.get('digest')} before it was done")
                return REPLACED
        seen = len(events)


def linger(node, pub, seconds: float = 2.0) -> None:
    """Before leaving: until every subscriber on the graph (a recorder that joined late) has
    the message, at most ``seconds`` s."""
    from rclpy.duration import Duration

    deadline = time.monotonic() + seconds
    spin_until(
        node, lambda: pub.get_subscription_count() >= node.count_subscribers(pub.topic_name),
        deadline,
    )  # fmt: skip
    pub.wait_for_all_acked(Duration(seconds=max(0.0, deadline - time.monotonic())))


def main(argv=None):
    args = parse_args(argv)
    try:
        build(args)
    except (OSError, ValueError) as err:  # jt.Refused is a ValueError; so is bad YAML
        print(f"send_trajectory: cannot send this: {err}", file=sys.stderr)
        return USAGE
    import rclpy

    rclpy.init()
    node = rclpy.create_node("send_trajectory")
    try:
        return run(args, node)
    except KeyboardInterrupt:
        return EXIT_INTERRUPTED
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    sys.exit(main())
