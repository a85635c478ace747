"""What the runner watches while the graph runs: its own node (graph checks, service calls,
the nodes' reports on ``/diagnostics``), the progress line, and the stall rules: when a
graph has stopped making progress, and where, from what the recorder counted.

The runner's node is named ``run_scenario``, on the run's own domain.
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.executors import SingleThreadedExecutor
from std_srvs.srv import Trigger

from ftc_bringup.graph import EDGES, PER_TICK, QUIET, TICK_ORDER
from ftc_common.senders import foreign_publishers, named
from ftc_ros import instrumentation, services, topics


class Progress:
    """One line that rewrites itself on a terminal, a line per 10 % elsewhere."""

    def __init__(self, total: float):
        self.total, self.tty, self.shown, self.t0 = (
            total,
            sys.stdout.isatty(),
            -1,
            time.monotonic(),
        )

    def update(self, t: float) -> None:
        tenth = int(10 * t / self.total)
        wall = time.monotonic() - self.t0
        line = f"  t = {t:6.2f} / {self.total:g} s simulated, {wall:5.1f} s wall"
        if self.tty:
            print("\r" + line, end="", flush=True)
        elif tenth > self.shown:
            print(line, flush=True)
        self.shown = tenth

    def done(self) -> None:
        if self.tty:
            print()

    def say(self, line: str) -> None:
        """A line of its own between progress updates (on a terminal, below the progress
        line, which is then drawn again)."""
        print(("\r\033[K" if self.tty else "") + line, flush=True)


class Watcher:
    """The runner's own node: graph checks, service calls, progress from /diagnostics."""

    def __init__(self, ctx):
        self.node = rclpy.create_node("run_scenario", context=ctx)
        self.executor = SingleThreadedExecutor(context=ctx)
        self.executor.add_node(self.node)
        self.sim_time = 0.0
        self.recorded: list[int] = []
        self.recorder_counts: dict[str, int] = {}  # the recorder's last per-topic report
        self.matched: dict[str, int] = {}  # per topic, as its publisher reports (MatchReport)
        self.refusals: dict[str, dict] = {}  # node -> {(topic, reason): count}, newest reports
        self.plant: dict[str, str] = {}  # the plant's newest report (late ticks, latency)
        # node -> {topic: (foreign publishers, why the input is untrusted or None)}, the
        # nodes' own reports ("<node>: publishers"), and topic -> foreign publishers the
        # runner itself found in the graph (docs/graph_contract.md, "One sender per input").
        self.foreign: dict[str, dict] = {}
        self.graph_foreign: dict[str, set] = {}
        self._polled = -math.inf
        self.timer_gaps: list = []  # (gap s, at simulated time s), as the plant reports them
        # Wall time (monotonic) of the newest progress: the plant's simulated time or the
        # recorder's /clock count advancing.
        self.progressed = time.monotonic()
        self.node.create_subscription(
            DiagnosticArray, topics.DIAGNOSTICS, self.on_diag, topics.DATA_QOS
        )

    def on_diag(self, msg):
        for s in msg.status:
            values = {kv.key: kv.value for kv in s.values}
            if s.name.endswith(instrumentation.MATCHED_STATUS):
                self.matched.update({k: int(v) for k, v in values.items()})
            elif (refused := instrumentation.parse_refusal_status(s, strict=False)) is not None:
                node, counts = refused
                mine = self.refusals.setdefault(node, {})
                for key, n in counts.items():  # counts only grow: keep the largest seen
                    mine[key] = max(n, mine.get(key, 0))
            elif (pubs := instrumentation.parse_publishers_status(s)) is not None:
                node, per_topic = pubs
                self.foreign[node] = per_topic
            elif s.name == "puma_sim: timer gap":
                self.timer_gaps.append((float(values["gap_s"]), float(values["at_time_s"])))
            elif s.name == "puma_sim: plant" and "time_s" in values:
                self.plant = values
                t = float(values["time_s"])
                if t > self.sim_time:
                    self.sim_time, self.progressed = t, time.monotonic()
            elif s.name == "recorder":
                clock = self.recorder_counts.get(topics.CLOCK, 0)
                self.recorder_counts = {k: int(v) for k, v in values.items()}
                if self.recorder_counts.get(topics.CLOCK, 0) > clock:
                    self.progressed = time.monotonic()
                # Data topics only: the recorder records its own reports and the log.
                self.recorded.append(
                    sum(n for k, n in self.recorder_counts.items() if k not in QUIET)
                )

    def poll_publishers(self, every: float = 0.5) -> None:
        """Every ``every`` s of wall time: the publishers of each topic of the contract, as
        the runner's graph view shows them; those the contract does not name are kept."""
        now = time.monotonic()
        if now - self._polled < every:
            return
        self._polled = now
        for topic, sender in topics.PUBLISHER.items():
            names = [i.node_name for i in self.node.get_publishers_info_by_topic(topic)]
            if found := foreign_publishers(names, sender):
                self.graph_foreign.setdefault(topic, set()).update(found)

    def foreign_publishers(self) -> dict:
        """{topic: foreign publishers' names}: what the runner saw and the nodes reported."""
        out = {t: set(n) for t, n in self.graph_foreign.items()}
        for per_topic in self.foreign.values():
            for topic, (names, _) in per_topic.items():
                out.setdefault(topic, set()).update(names)
        return {t: list(named(n)) for t, n in sorted(out.items()) if n}

    def untrusted(self) -> list:
        """(node, topic, why) of every input a node no longer trusts."""
        return [
            (node, topic, why)
            for node, per_topic in sorted(self.foreign.items())
            for topic, (_, why) in sorted(per_topic.items())
            if why
        ]

    def unrecorded(self, ticks: int, timing: str) -> list:
        """The PER_TICK topics of which the recorder reports fewer than ``ticks`` messages."""
        return [
            f"{t} ({self.recorder_counts.get(t, 0)} of {ticks})"
            for t in PER_TICK[timing]
            if self.recorder_counts.get(t, 0) < ticks
        ]

    def wait_quiet(self, recorder, timeout: float = 30.0) -> None:
        """Until two successive recorder reports (1 s apart) show the same data count."""
        seen, deadline = len(self.recorded), time.monotonic() + timeout
        while len(self.recorded) < seen + 2 or self.recorded[-1] != self.recorded[-2]:
            if not recorder.alive():
                raise RuntimeError(
                    f"{recorder.name}, the recorder's process, exited with "
                    f"{recorder.proc.returncode}"
                )
            if time.monotonic() > deadline:
                raise RuntimeError(f"the recorder's count did not settle within {timeout:g} s")
            self.spin(0.1)

    def spin(self, seconds: float = 0.05):
        self.executor.spin_once(timeout_sec=seconds)

    def missing_edges(self):
        """The edges of EDGES not yet in the ROS graph, the recorder's subscriptions included,
        or not yet matched by their publisher (its MatchReport).

        The runner's own view of the graph is not enough: discovery is per participant
        (docs/graph_contract.md, "Start-up").
        """
        out = []
        for topic, pubs, subs in EDGES:
            p, s = self.node.count_publishers(topic), self.node.count_subscribers(topic)
            if p < pubs or s < subs:
                out.append(f"{topic} ({p}/{pubs} publishers, {s}/{subs} subscribers)")
            elif not any(
                i.node_name == "recorder" for i in self.node.get_subscriptions_info_by_topic(topic)
            ):
                out.append(f"{topic} (not subscribed by the recorder yet)")
            elif (m := self.matched.get(topic, 0)) < subs:
                out.append(f"{topic} ({m}/{subs} subscriptions matched by its publisher)")
        return out

    def trigger(self, service: str, timeout: float = 10.0):
        client = self.node.create_client(Trigger, service)
        try:
            return services.call_service(
                self.node, client, Trigger.Request(), timeout, executor=self.executor
            )
        except TimeoutError as err:
            raise RuntimeError(str(err)) from None

    def stalled(self, timeout: float, procs) -> str | None:
        """The stall rule: once simulated time has not advanced for ``timeout`` s of wall
        time, why (:func:`stall_reason`, and any of ``procs`` stopped by SIGSTOP); else None."""
        idle = time.monotonic() - self.progressed
        if idle <= timeout:
            return None
        stopped = [
            p.name for p in procs if p.proc is not None and process_state(p.proc.pid) == "T"
        ]
        return (
            f"stalled: simulated time has not advanced for {idle:.0f} s of wall time "
            f"(t = {self.sim_time:g} s): "
            + stall_reason(self.recorder_counts, self.refusals, self.foreign_publishers())
            + (f"; process stopped (SIGSTOP): {', '.join(stopped)}" if stopped else "")
        )


def foreign_summary(foreign: dict) -> str:
    """One phrase of the foreign publishers ``{topic: [names]}``: who, on what, instead of
    whom (the contract's publisher)."""
    return "; ".join(
        f"{', '.join(names)} on {topic} (the graph contract names {topics.PUBLISHER[topic]})"
        for topic, names in foreign.items()
    )


def refusal_summary(refusals: dict) -> list:
    """The lines of the refusal summary, one per node, topic and reason with a count > 0."""
    return [
        f"{node}: {topic}: {reason} {n}"
        for node, counts in sorted(refusals.items())
        for (topic, reason), n in sorted(counts.items())
        if n > 0
    ]


def stall_reason(counts: dict, refusals: dict | None = None, foreign: dict | None = None) -> str:
    """What the graph shows where it stopped, from the recorder's per-topic counts (one
    message per tick in lockstep: the count is the newest tick recorded, plus one): the
    per-tick topics behind the others in tick order, the first of them the one that stopped
    first (all level: the plant's next measurement); then the refusals and the foreign
    publishers seen before it (``refusals``: {node: {(topic, reason): n}}, ``foreign``:
    {topic: [names]}), the likely cause when there are any."""
    if not counts:
        where = "no count from the recorder at all"
    else:
        got = [(t, node, counts.get(t, 0)) for t, node in TICK_ORDER]
        top = max(c for _, _, c in got)
        behind = [(t, node, c) for t, node, c in got if c < top]
        if behind:
            t, node, c = behind[0]
            where = f"{node} stopped publishing {t} ({c} recorded, {top} on the topics before it)"
            if len(behind) > 1:
                where += "; behind too: " + ", ".join(f"{t} ({c})" for t, _, c in behind[1:])
        else:
            where = (
                f"puma_sim did not publish the next {topics.JOINT_STATES} (every per-tick "
                f"topic has {top} messages recorded)"
            )
    if lines := refusal_summary(refusals or {}):
        where += "; refused before it: " + ", ".join(lines)
    if foreign:
        where += "; foreign publishers: " + foreign_summary(foreign)
    return where


def process_state(pid: int) -> str:
    """The state letter of a process (/proc/<pid>/stat: R, S, T = stopped ...), or "?"."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return "?"
