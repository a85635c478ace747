"""play: a bag of this graph played back over ROS 2, by time or in lockstep with a node under test.

    ros2 run ftc_recording play bags/<run>                       # by recorded time
    ros2 run ftc_recording play bags/<run> --rate 2 --loop --clock
    ros2 run ftc_recording play bags/<run> --lockstep observer   # into an observer under test

The recorded bytes are published as they are (raw publishers: no decode, no re-encode),
each topic with the QoS its publishers offered when it was recorded
(``offered_qos_profiles`` in metadata.yaml, adapted as ``ros2 bag play`` adapts them:
reliable and transient-local only if every recorded publisher was), overridable with
``--qos-profile-overrides-path``.

By time (the default), messages go out at their recorded receive times, scaled by
``--rate``, from ``--start-offset`` s into the bag, over and over with ``--loop``.
``--clock [HZ]`` publishes ``/clock`` from the recorded simulation time (the recorded
``/clock`` values, at most HZ times a wall second; the recorded ``/clock`` topic itself is
then not replayed).  ``--start-paused`` waits for ``~/resume``; the node ``ftc_player`` offers
``~/pause``, ``~/resume``, ``~/toggle_paused``, ``~/play_next`` (one message, or one tick in
lockstep, while paused) and ``~/is_paused``, the names of rosbag2's player, as
std_srvs/srv/Trigger (rosbag2_interfaces has no wheel).

``--lockstep observer`` (or ``controller``) plays the recorded run into that node tick by
tick (:func:`ftc_recording.playback.lockstep_plan`): the node's inputs of tick k go out only
once it has answered tick k - 1, so the run is deterministic, and the node's own recorded
outputs are left out (it publishes them anew).  Recorded with the recorder, the replay of an
observer with changed parameters gives exactly the estimates of
``python -m ftc_analysis.analyze <bag> --replay <name>=<value>``.

Exit codes (:mod:`ftc_common.exit_codes`): 0 played to the end (or stopped by SIGINT), 2 a
bag that cannot be played or a bad option, 3 the node under test did not answer a tick, 7
the subscribers did not come within ``--wait-timeout`` s.
"""

from __future__ import annotations

import argparse
import importlib
import sys
import threading
import time

from ftc_common.exit_codes import (
    EXIT_OK,
    EXIT_STALLED,
    EXIT_UNREACHABLE,
    EXIT_USAGE,
)
from ftc_recording.playback import TARGETS, PlaybackError, header_stamp_ns, load, select

NODE_NAME = "ftc_player"
#: Keep-last depth of a played topic whose recorded depth is unknown: the graph's data
#: topics' (ftc_ros.topics.DATA_QOS), what a subscriber that falls behind can catch up.
UNKNOWN_DEPTH = 10_000
CLOCK = "/clock"


def message_class(msgtype: str):
    """Python class of e.g. ``sensor_msgs/msg/JointState``."""
    package, kind, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{package}.{kind}"), name)


def playback_qos(recorded: list, override: dict | None = None):
    """The QoS to play a topic with: adapted to its recorded publishers' offers.

    Reliable unless a recorded publisher was best-effort, transient-local only if every one
    was, as rosbag2's player adapts them; keep-last with the deepest recorded depth.  The
    middleware reports no depth for remote endpoints (metadata.yaml has 0), so then: 1 for a
    latched topic, else :data:`UNKNOWN_DEPTH` (the graph's data topics' depth,
    docs/graph_contract.md).  ``override`` (one topic's entry of the overrides file:
    history, depth, reliability, durability) wins.
    """
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    recorded = list(recorded or ())
    best_effort = any(q.get("reliability") == "best_effort" for q in recorded)
    latched = bool(recorded) and all(q.get("durability") == "transient_local" for q in recorded)
    depth = max([int(q.get("depth", 0) or 0) for q in recorded] + [0])
    depth = depth or (1 if latched else UNKNOWN_DEPTH)
    values = {
        "history": "keep_last",
        "depth": depth,
        "reliability": "best_effort" if best_effort else "reliable",
        "durability": "transient_local" if latched else "volatile",
    }
    for key, value in (override or {}).items():
        if key not in values:
            raise PlaybackError(
                f"QoS override {key!r}: one of history, depth, reliability, durability"
            )
        values[key] = value
    try:
        return QoSProfile(
            history=HistoryPolicy[str(values["history"]).upper()],
            depth=int(values["depth"]),
            reliability=ReliabilityPolicy[str(values["reliability"]).upper()],
            durability=DurabilityPolicy[str(values["durability"]).upper()],
        )
    except KeyError as err:
        raise PlaybackError(f"QoS override: unknown value {err}") from None


def parse_args(argv=None):
    ap = argparse.ArgumentParser(prog="play", description=__doc__.split("\n\n")[0])
    ap.add_argument("bag", help="rosbag2 directory (metadata.yaml and one MCAP file)")
    ap.add_argument("-r", "--rate", type=float, default=1.0, help="playback rate (default 1)")
    ap.add_argument("-l", "--loop", action="store_true", help="play the bag over and over")
    ap.add_argument(
        "--start-offset", type=float, default=0.0, help="s into the bag to start at (default 0)"
    )
    ap.add_argument("--topics", nargs="+", metavar="TOPIC", help="play only these topics")
    ap.add_argument("--exclude-topics", nargs="+", metavar="TOPIC", help="do not play these")
    ap.add_argument("-e", "--regex", help="play the topics matching this regular expression")
    ap.add_argument("-x", "--exclude-regex", help="do not play the topics matching this")
    ap.add_argument(
        "--clock",
        type=float,
        nargs="?",
        const=40.0,
        default=None,
        metavar="HZ",
        help="publish /clock from the recorded simulation time, at most HZ per wall second "
        "(default 40 when given; 0 = on every change)",
    )
    ap.add_argument(
        "-p", "--start-paused", action="store_true", help="wait for ~/resume (or ~/play_next)"
    )
    ap.add_argument(
        "--qos-profile-overrides-path",
        metavar="YAML",
        help="QoS per topic, {topic: {history, depth, reliability, durability}}",
    )
    ap.add_argument(
        "--lockstep",
        choices=sorted(TARGETS),
        help="play tick by tick into this node under test, waiting for its answers",
    )
    ap.add_argument(
        "--wait-for-subscribers",
        type=int,
        default=0,
        metavar="N",
        help="start only once every played topic has N matched subscriptions besides the "
        "node under test (e.g. 1: a recorder), and in lockstep the node's own outputs too",
    )
    ap.add_argument(
        "--wait-timeout",
        type=float,
        default=30.0,
        help="s to wait for subscribers, and in lockstep for each answer (default 30)",
    )
    ap.add_argument(
        "-d", "--delay", type=float, default=0.0, help="s to sleep before playing (default 0)"
    )
    args, ros_args = ap.parse_known_args(argv)
    if args.rate <= 0:
        ap.error("--rate must be > 0")
    if args.start_offset < 0:
        ap.error("--start-offset must be >= 0")
    if args.clock is not None and args.clock < 0:
        ap.error("--clock must be >= 0 Hz")
    return args, ros_args


class NoSubscribers(TimeoutError):
    """Not every subscriber came within ``--wait-timeout`` s (exit ``EXIT_UNREACHABLE``)."""


class Player:
    """The ``ftc_player`` node and its playback loop (run in the caller's thread)."""

    def __init__(self, context, bag, args, overrides: dict):
        from rclpy.node import Node
        from std_srvs.srv import Trigger

        self.bag, self.args = bag, args
        self.node = Node(NODE_NAME, context=context)
        self.log = self.node.get_logger()
        self.target = TARGETS[args.lockstep] if args.lockstep else None
        self.publishers = {}
        for name, topic in bag.topics.items():
            if args.clock is not None and name == CLOCK:
                continue  # replaced by the player's own /clock
            try:
                cls = message_class(topic.type)
            except (ImportError, AttributeError, ValueError) as err:
                self.log.warning(f"not playing {name} [{topic.type}]: no type support ({err})")
                continue
            self.publishers[name] = self.node.create_publisher(
                cls, name, playback_qos(topic.qos, overrides.get(name))
            )
        self.clock_pub = None
        if args.clock is not None:
            from rosgraph_msgs.msg import Clock

            self.clock_pub = self.node.create_publisher(
                Clock, CLOCK, playback_qos([], overrides.get(CLOCK))
            )
        self.sim_ns = None  # the recorded simulation time reached, for --clock
        self.clock_sent_ns = None
        self.last_clock_wall = 0.0
        self.paused = args.start_paused
        self.next_requests = 0
        self.cond = threading.Condition()
        self.answers: set = set()
        self.answer_sub = None
        self.reports: dict = {}
        if self.target is not None:
            from diagnostic_msgs.msg import DiagnosticArray

            t = self.target
            cls = message_class(bag.topics[t.trigger].type)
            self.answer_sub = self.node.create_subscription(
                cls,
                t.answer,
                self.on_answer,
                playback_qos(bag.topics[t.trigger].qos),
                raw=True,
            )
            self.node.create_subscription(DiagnosticArray, "/diagnostics", self.on_diag, 100)
        for name, fn in (
            ("pause", self.srv_pause),
            ("resume", self.srv_resume),
            ("toggle_paused", self.srv_toggle),
            ("play_next", self.srv_play_next),
            ("is_paused", self.srv_is_paused),
        ):
            self.node.create_service(Trigger, f"~/{name}", fn)

    # --- callbacks (executor thread) -------------------------------------------------
    def on_answer(self, data: bytes) -> None:
        with self.cond:
            self.answers.add(header_stamp_ns(data))
            self.cond.notify_all()

    def on_diag(self, msg) -> None:
        from ftc_ros.instrumentation import MATCHED_STATUS

        name = f"{self.target.node}: {MATCHED_STATUS}"
        for status in msg.status:
            if status.name == name:
                with self.cond:
                    self.reports = {kv.key: int(kv.value) for kv in status.values}

    def _set_paused(self, paused: bool) -> None:
        with self.cond:
            self.paused = paused
            self.cond.notify_all()

    def srv_pause(self, request, response):
        self._set_paused(True)
        response.success, response.message = True, "paused"
        return response

    def srv_resume(self, request, response):
        self._set_paused(False)
        response.success, response.message = True, "playing"
        return response

    def srv_toggle(self, request, response):
        with self.cond:
            paused = not self.paused
        self._set_paused(paused)
        response.success, response.message = True, "paused" if paused else "playing"
        return response

    def srv_play_next(self, request, response):
        with self.cond:
            if not self.paused:
                response.success, response.message = False, "not paused: play_next needs pause"
                return response
            self.next_requests += 1
            self.cond.notify_all()
        response.success, response.message = True, "next " + ("tick" if self.target else "message")
        return response

    def srv_is_paused(self, request, response):
        with self.cond:
            response.success = self.paused
        response.message = "paused" if response.success else "playing"
        return response

    # --- waiting ---------------------------------------------------------------------
    def _wait(self, predicate, timeout: float, what: str) -> None:
        deadline = time.monotonic() + timeout
        with self.cond:
            while not predicate():
                left = deadline - time.monotonic()
                if left <= 0:
                    raise TimeoutError(what)
                self.cond.wait(min(left, 0.05))

    def _hold_while_paused(self) -> bool:
        """Block while paused; True if a ~/play_next let one step through."""
        with self.cond:
            while self.paused and self.next_requests == 0:
                if not self.node.context.ok():
                    return False
                self.cond.wait(0.1)
            if self.paused:
                self.next_requests -= 1
                return True
        return False

    def wait_for_subscribers(self) -> None:
        n, t = self.args.wait_for_subscribers, self.target
        inputs = {i.topic for i in t.inputs} if t else set()

        def ready() -> bool:
            for name, pub in self.publishers.items():
                matched = pub.get_subscription_count()
                wanted = n + (1 if name in inputs else 0)
                if matched < max(wanted, self.node.count_subscribers(name)):
                    return False
            if t is None:
                return True
            if self.answer_sub.get_publisher_count() < 1:
                return False
            # the node under test reports its own publishers' matches (MatchReport)
            if not self.reports:
                return False
            for topic, matched in self.reports.items():
                if matched < max(self.node.count_subscribers(topic), n):
                    return False
            return True

        try:
            self._wait(ready, self.args.wait_timeout, "subscribers")
        except TimeoutError:
            counts = {name: p.get_subscription_count() for name, p in self.publishers.items()}
            extra = ""
            if t is not None:
                extra = (
                    f"; {t.node}: answer publisher "
                    f"{self.answer_sub.get_publisher_count()}, its report {self.reports or 'none'}"
                )
            raise NoSubscribers(
                f"not every subscriber came within {self.args.wait_timeout:g} s "
                f"(matched per topic {counts}{extra})"
            ) from None

    # --- publishing ------------------------------------------------------------------
    def publish(self, m) -> None:
        pub = self.publishers.get(m.topic)
        if m.topic == CLOCK:
            self.sim_ns = header_stamp_ns_clock(m.data)
        if pub is not None:
            pub.publish(m.data)
        self.maybe_clock()

    def maybe_clock(self, force: bool = False) -> None:
        if self.clock_pub is None or self.sim_ns is None or self.sim_ns == self.clock_sent_ns:
            return
        now = time.monotonic()
        hz = self.args.clock
        if not force and hz and now - self.last_clock_wall < 1.0 / hz:
            return
        from rosgraph_msgs.msg import Clock

        from ftc_ros.messages import stamp

        self.clock_pub.publish(Clock(clock=stamp(self.sim_ns)))
        self.clock_sent_ns, self.last_clock_wall = self.sim_ns, now

    def play_by_time(self) -> int:
        msgs = self.bag.messages
        start = self.bag.start_ns + int(self.args.start_offset * 1e9)
        msgs = [m for m in msgs if m.log_time_ns >= start]
        if not msgs:
            raise PlaybackError(
                f"{self.bag.path}: --start-offset {self.args.start_offset:g} s is past the end "
                f"({(self.bag.end_ns - self.bag.start_ns) * 1e-9:.3f} s)"
            )
        sent = 0
        while True:
            wall0, bag0 = time.monotonic(), msgs[0].log_time_ns
            for m in msgs:
                if not self.node.context.ok():
                    return sent
                if self.paused:
                    stepped = self._hold_while_paused()
                    # resume (or step) from here: the schedule restarts at this message
                    wall0, bag0 = time.monotonic(), m.log_time_ns
                    if stepped:
                        self.publish(m)
                        sent += 1
                        continue
                due = wall0 + (m.log_time_ns - bag0) * 1e-9 / self.args.rate
                while True:
                    left = due - time.monotonic()
                    if left <= 0 or self.paused:
                        break
                    time.sleep(min(left, 0.05))
                if self.paused:  # paused while waiting: hold before this message
                    stepped = self._hold_while_paused()
                    wall0, bag0 = time.monotonic(), m.log_time_ns
                self.publish(m)
                sent += 1
            self.maybe_clock(force=True)
            if not self.args.loop:
                return sent

    def play_lockstep(self) -> int:
        from ftc_recording.playback import lockstep_plan

        ticks, tail = lockstep_plan(self.bag, self.target)
        timeout = self.args.wait_timeout
        pending = None  # the stamp of the last answer waited for
        steps = 0
        for k, tick in enumerate(ticks):
            if not self.node.context.ok():
                return steps
            for m in tick.before:
                self.publish(m)
            if pending is not None:
                try:
                    self._wait(lambda p=pending: p in self.answers, timeout, "answer")
                except TimeoutError:
                    raise TimeoutError(
                        f"{self.target.node} did not answer tick {k - 1} (stamp "
                        f"{pending * 1e-9:.3f} s, on {self.target.answer}) within {timeout:g} s"
                    ) from None
                self.answers.discard(pending)
                pending = None
            if self.paused:
                self._hold_while_paused()
            if tick.stamp_ns is not None:
                self.sim_ns = tick.stamp_ns
                self.maybe_clock(force=True)
            for m in tick.inputs:
                self.publish(m)
            if tick.stamp_ns is not None:
                pending = tick.stamp_ns
                steps += 1
        if pending is not None:
            self._wait(lambda: pending in self.answers, timeout, "answer")
        for m in tail:
            self.publish(m)
        return steps

    def drain(self, timeout: float = 10.0) -> None:
        """Wait until every reliable subscriber has acknowledged what was published."""
        from rclpy.duration import Duration

        for pub in self.publishers.values():
            try:
                pub.wait_for_all_acked(Duration(seconds=timeout))
            except Exception:  # noqa: BLE001 - best effort at the end of playback
                pass


def header_stamp_ns_clock(data: bytes) -> int:
    """rosgraph_msgs/Clock's time (ns) from its CDR bytes (the same layout as a stamp)."""
    return header_stamp_ns(data)


def main(argv=None) -> int:
    import rclpy
    import yaml
    from rclpy.executors import SingleThreadedExecutor

    args, ros_args = parse_args(argv if argv is not None else sys.argv[1:])
    try:
        bag = select(
            load(args.bag), args.topics, args.exclude_topics, args.regex, args.exclude_regex
        )
        if args.clock is not None and CLOCK not in bag.topics:
            raise PlaybackError(f"{args.bag}: --clock needs the recorded /clock, not in the bag")
        overrides = {}
        if args.qos_profile_overrides_path:
            try:
                with open(args.qos_profile_overrides_path) as f:
                    overrides = yaml.safe_load(f) or {}
            except (OSError, yaml.YAMLError) as err:
                raise PlaybackError(f"--qos-profile-overrides-path: {err}") from None
            if not isinstance(overrides, dict):
                raise PlaybackError("--qos-profile-overrides-path: a mapping topic -> QoS")
    except (PlaybackError, ValueError) as err:
        print(f"play: {err}", file=sys.stderr)
        return EXIT_USAGE
    context = rclpy.Context()
    rclpy.init(args=["play", *ros_args], context=context)
    try:
        player = Player(context, bag, args, overrides)
    except PlaybackError as err:
        print(f"play: {err}", file=sys.stderr)
        context.try_shutdown()
        return EXIT_USAGE
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(player.node)
    stop = threading.Event()

    def spin() -> None:
        while context.ok() and not stop.is_set():
            executor.spin_once(timeout_sec=0.05)

    spinner = threading.Thread(target=spin, daemon=True)
    spinner.start()
    code = EXIT_OK
    try:
        if args.delay > 0:
            time.sleep(args.delay)
        player.wait_for_subscribers()
        mode = f"lockstep into {player.target.node}" if player.target else f"rate {args.rate:g}"
        print(
            f"play: {args.bag}: {len(bag.messages)} messages on {len(player.publishers)} "
            f"topics, {mode}" + (" (paused: call ~/resume)" if args.start_paused else ""),
            file=sys.stderr,
        )
        t0 = time.monotonic()
        if player.target is not None:
            n = player.play_lockstep()
            what = f"{n} ticks"
        else:
            n = player.play_by_time()
            what = f"{n} messages"
        player.drain()
        print(f"play: done, {what} in {time.monotonic() - t0:.2f} s", file=sys.stderr)
    except NoSubscribers as err:
        print(f"play: {err}", file=sys.stderr)
        code = EXIT_UNREACHABLE
    except TimeoutError as err:
        print(f"play: {err}", file=sys.stderr)
        code = EXIT_STALLED
    except PlaybackError as err:
        print(f"play: {err}", file=sys.stderr)
        code = EXIT_USAGE
    except KeyboardInterrupt:
        pass
    finally:
        stop.set()
        spinner.join(timeout=5.0)
        executor.shutdown(timeout_sec=1.0)
        player.node.destroy_node()
        context.try_shutdown()
    return code


if __name__ == "__main__":
    sys.exit(main())
