"""run_scenario: the paper's scenario over ROS 2, recorded to MCAP, then analysed.

A run is six phases (:class:`GraphRun`, one method each, which ``scripts/soak.py`` reuses):
**prepare** (the scenario file and the ``--set`` overrides validated in full and written,
typed, to ``results/<run>/scenario.yaml``, the one parameter file every node is given; the
run's own ROS domain), **start**, **wait for matching**, **inject**, **run** (until the
duration, watching for a graph that stops making progress), **stop**, then **analyse**.

Starts the recorder and the graph's four nodes (fault injector, observer, controller,
plant) -- by default all five in one ``graph_container`` process, with ``--layout processes``
each in its own -- every executable resolved through the ament index as ``ros2 run`` does and given
the scenario's parameter file; waits until the graph is connected (polling the ROS graph);
schedules the fault with the injector's services, as a user would with ``inject_fault``;
starts the plant; shows progress; stops every process cleanly (the recorder last, once it
has written every message); and analyses the bag.  On a full ROS 2 install the same nodes
run the same way with ``ros2 run <pkg> <exe> --ros-args --params-file <scenario>``.

    python -m ftc_bringup.run_scenario --mode ftc            # the paper's Fig. 5 run
    python -m ftc_bringup.run_scenario --mode ctc_nn --timing realtime
    python -m ftc_bringup.run_scenario --layout processes --executor single
"""

from __future__ import annotations

import argparse
import fcntl
import math
import os
import re
import shutil
import signal
import sys
import tempfile
import time
from datetime import datetime
from pathlib import Path

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.executors import SingleThreadedExecutor
from std_srvs.srv import Trigger

from ftc_bringup import idle_spin
from ftc_bringup.processes import NodeProcess, ros_args, share_path
from ftc_common.exit_codes import (
    EXIT_DISK,
    EXIT_FAILED,
    EXIT_INTERRUPTED,
    EXIT_OK,
    EXIT_REFUSED,
    EXIT_STALLED,
    EXIT_TIMER_GAP,
    EXIT_USAGE,
)
from ftc_common.senders import foreign_publishers, named
from ftc_ros import instrumentation, runtime, services, topics

#: The runner's exit codes (ftc_common.exit_codes: one meaning per code for every tool).
EXIT_CODES_HELP = """exit status:
  0    the run completed and was analysed
  1    the run failed: a node exited, the graph did not connect, the recorder missed messages
  2    refused before anything started: bad option, scenario file or --set override
  3    stalled: simulated time did not advance for --stall-timeout s (the reason is printed)
  4    a node refused input (summary per node, topic and reason; see --tolerate-refusals),
       or a publisher the graph contract does not name was on an input (named), before the
       start or, its messages not told apart from the real ones, during the run
  5    the bag or the results could not be written (read-only directory, no space left...)
  6    real time: the plant's timer did not run for longer than its timer_gap_limit (the
       gaps are printed; see --tolerate-timer-gaps)
  130  interrupted (Ctrl-C or SIGTERM): every node stopped
"""


class RunError(Exception):
    """A run that cannot go on: the one-line message and the runner's exit code."""

    def __init__(self, message: str, code: int = EXIT_FAILED, show_logs: bool = False):
        super().__init__(message)
        self.code, self.show_logs = code, show_logs


#: (package, executable) of the graph's nodes, in start order: the recorder first, so it
#: sees every topic from the first message; the plant last (it is the clock).
NODES = (
    ("ftc_recording", "recorder"),
    ("fault_injector", "injector"),
    ("ftc_observers", "observer"),
    ("ftc_controller", "controller"),
    ("puma_sim", "plant"),
    ("puma560_description", "state_publisher"),  # /tf and /robot_description for Foxglove
)

#: Wall time (s) from a node's word that it no longer trusts an input to the run's stop.
UNTRUSTED_GRACE_S = 1.0

#: Process layouts of the graph (``--layout``).
LAYOUTS = ("container", "processes")

#: (topic, minimum publishers, minimum subscribers) once every node is up, recorder included.
EDGES = (
    (topics.JOINT_STATES, 1, 3),
    (topics.GROUND_TRUTH, 1, 2),
    (topics.CLOCK, 1, 1),
    (topics.TORQUE, 1, 4),
    (topics.FAULT, 1, 2),
    (topics.VELOCITY_ESTIMATE, 1, 2),
    (topics.UNCERTAINTY_ESTIMATE, 1, 2),
    (topics.FAULT_ESTIMATE, 1, 2),
    (topics.TORQUE_FAULT_ESTIMATE, 1, 1),  # the recorder's alone
    (topics.REFERENCE, 1, 1),
)


#: Topics that keep changing while the graph is stopped (not counted for quiescence).
QUIET = (topics.DIAGNOSTICS, "/rosout", "/parameter_events")

#: Topics with one message per tick, so the bag must hold every one: in lockstep all the
#: data topics; in real time the plant's (the others skip the ticks their node missed).
PER_TICK = {
    "lockstep": tuple(topic for topic, _, _ in EDGES),
    "realtime": (topics.JOINT_STATES, topics.GROUND_TRUTH, topics.CLOCK),
}


def default_rt_priority(timing: str) -> int:
    """SCHED_FIFO priority of the graph nodes' executor thread: 50 in real time (what
    ros2_control's controller manager asks for), 0 (normal scheduling) in lockstep."""
    return 50 if timing == "realtime" else 0


def default_cpu_latency(timing: str) -> str:
    """CPU wake-up latency the graph's processes request (µs, ``runtime.request_cpu_latency``):
    0 in real time (what cyclictest asks for), "off" (no request) in lockstep, whose loop
    never idles."""
    return "0" if timing == "realtime" else "off"


def default_idle_spin(timing: str, cpu_latency: str) -> str:
    """ "on" in real time with a CPU wake-up latency request where the kernel cannot honour it
    (no cpuidle driver: ``idle_spin.needed``), else "off"."""
    wanted = timing == "realtime" and cpu_latency != "off"
    return "on" if wanted and idle_spin.needed() else "off"


def parse_args(argv=None):
    ap = argparse.ArgumentParser(
        prog="run_scenario",
        description=__doc__.split("\n\n")[0],
        epilog=EXIT_CODES_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    ap.add_argument(
        "--mode",
        choices=("ctc", "ctc_nn", "ftc"),
        default="ftc",
        help="controller mode (default %(default)s)",
    )
    ap.add_argument(
        "--plant",
        choices=("builtin", "mujoco"),
        help="the plant's physics: the built-in model or MuJoCo (puma_sim's `plant` parameter; "
        "default: the scenario's, builtin)",
    )
    ap.add_argument(
        "--model-error",
        help="the built-in plant's model error preset (arm_model.model_error: ideal, typical, "
        "hard; puma_sim's `model_error` parameter; default: the scenario's, ideal)",
    )
    ap.add_argument(
        "--model-error-seed",
        type=int,
        help="seed of the model error's draws (puma_sim's `model_error_seed`)",
    )
    ap.add_argument(
        "--timing",
        choices=("lockstep", "realtime"),
        default="lockstep",
        help="plant timing mode (default %(default)s)",
    )
    ap.add_argument("--duration", type=float, help="simulated seconds (default: the scenario's)")
    ap.add_argument(
        "--scenario",
        type=Path,
        help="scenario parameter file (default: share/ftc_analysis/scenarios/paper_scenario.yaml)",
    )
    ap.add_argument(
        "--robot",
        metavar="NAME",
        help="run the shipped scenario of the arm_model robot NAME: scenarios/NAME_scenario.yaml "
        "(the paper's for puma560_3dof); not with --scenario",
    )
    ap.add_argument(
        "--fault-onset",
        default=None,
        help="onset of the scenario's fault in s, 'none' for no fault "
        "(default: the scenario's fault.onset)",
    )
    ap.add_argument("--name", help="run name (default: <date>_<time>_<mode>)")
    ap.add_argument("--bags", type=Path, default=Path("bags"), help="bag folder (default bags/)")
    ap.add_argument(
        "--results",
        type=Path,
        default=Path("results"),
        help="folder for logs, report and figures (default results/)",
    )
    ap.add_argument(
        "--domain-id",
        type=int,
        default=None,
        help="ROS_DOMAIN_ID of the run (default: one of its own, printed)",
    )
    ap.add_argument(
        "--executor",
        choices=runtime.EXECUTORS,
        default=os.environ.get("FTC_EXECUTOR", "events"),
        help="rclpy executor of every node, given to each process as its --executor "
        "(default: $FTC_EXECUTOR, else events: the fastest measured, BENCHMARKS.md)",
    )
    ap.add_argument(
        "--layout",
        choices=LAYOUTS,
        default="container",
        help="container (default): the recorder, injector, observer, controller "
        "and plant in one graph_container process (the fastest measured, "
        "BENCHMARKS.md); processes: one process per node",
    )
    ap.add_argument(
        "--rt-priority",
        type=int,
        default=None,
        metavar="0-99",
        help="SCHED_FIFO priority of the graph nodes' executor thread, 0 = normal "
        "scheduling (default: 50 in real time, as ros2_control asks for; 0 in "
        "lockstep); a recorder process of its own and the recorder's "
        "writer process always run at normal priority",
    )
    ap.add_argument(
        "--cpu-latency",
        default=None,
        metavar="US|off",
        help="CPU wake-up latency (µs) the graph's processes request from the "
        "kernel while they run (PM QoS, /dev/cpu_dma_latency), off = none "
        "(default: 0 in real time, as cyclictest does; off in lockstep)",
    )
    ap.add_argument(
        "--idle-spin",
        choices=("auto", "on", "off"),
        default="auto",
        help="one SCHED_IDLE busy loop per CPU for the run, so that no CPU halts "
        "between ticks (ftc_bringup.idle_spin); auto (default): on in real "
        "time with a --cpu-latency request where the kernel has no cpuidle "
        "driver to honour it, else off",
    )
    ap.add_argument(
        "--set",
        nargs="+",
        default=[],
        metavar="NODE.NAME=VALUE",
        help="override a node parameter, e.g. ftc_observers.weights_file=w.npz "
        "(node names: puma_sim, fault_injector, ftc_observers, ftc_controller, "
        "recorder)",
    )
    ap.add_argument(
        "--foxglove",
        type=int,
        default=None,
        metavar="PORT",
        help="serve the running graph live to Foxglove on ws://127.0.0.1:PORT "
        "(ftc_recording foxglove_bridge, a process of its own; default: off)",
    )
    ap.add_argument("--no-analysis", action="store_true", help="record only")
    ap.add_argument(
        "--stall-timeout",
        type=float,
        default=10.0,
        metavar="S",
        help="stop the run (exit 3) when simulated time has not advanced for S s of wall "
        "time (default %(default)s)",
    )
    ap.add_argument(
        "--tolerate-refusals",
        action="store_true",
        help="a node that refused input is reported, but the run still exits 0",
    )
    ap.add_argument(
        "--tolerate-timer-gaps",
        action="store_true",
        help="real time: gaps of the plant's timer are reported, but the run still exits 0",
    )
    ap.add_argument(
        "--timeout",
        type=float,
        default=30.0,
        help="s to wait for the graph to connect (default %(default)s)",
    )
    args = ap.parse_args(argv)
    if args.robot is not None:
        if args.scenario is not None:
            ap.error("give --robot or --scenario, not both")
        from ftc_analysis.headless import scenario_for

        try:
            args.scenario = scenario_for(args.robot)
        except ValueError as err:
            ap.error(str(err))
    if args.duration is not None and not (args.duration > 0 and math.isfinite(args.duration)):
        ap.error(f"--duration must be a finite number of seconds > 0, got {args.duration!r}")
    if args.rt_priority is None:
        args.rt_priority = default_rt_priority(args.timing)
    if not 0 <= args.rt_priority <= 99:
        ap.error(f"--rt-priority must be in 0..99, got {args.rt_priority}")
    if args.cpu_latency is None:
        args.cpu_latency = default_cpu_latency(args.timing)
    if args.cpu_latency != "off" and not (args.cpu_latency.isdigit()):
        ap.error(
            f"--cpu-latency must be a whole number of µs >= 0 or 'off', got {args.cpu_latency!r}"
        )
    if args.idle_spin == "auto":
        args.idle_spin = default_idle_spin(args.timing, args.cpu_latency)
    if not (args.timeout > 0 and math.isfinite(args.timeout)):
        ap.error(f"--timeout must be a finite number of seconds > 0, got {args.timeout!r}")
    if not (args.stall_timeout > 0 and math.isfinite(args.stall_timeout)):
        ap.error(
            f"--stall-timeout must be a finite number of seconds > 0, got {args.stall_timeout!r}"
        )
    if args.fault_onset not in (None, "none"):
        try:
            onset = float(args.fault_onset)
        except ValueError:
            onset = math.nan
        if not math.isfinite(onset):
            ap.error(
                f"--fault-onset must be a number of seconds or 'none', got {args.fault_onset!r}"
            )
    try:
        args.overrides = parse_sets(args.set)
    except ValueError as err:
        ap.error(str(err))
    if args.domain_id is not None and not 0 <= args.domain_id <= 232:
        ap.error("--domain-id must be in 0..232")
    return args


#: Node name -> (package, executable) of the graph's processes.
NODE_NAMES = {
    "recorder": NODES[0],
    "fault_injector": NODES[1],
    "ftc_observers": NODES[2],
    "ftc_controller": NODES[3],
    "puma_sim": NODES[4],
    "puma560_state_publisher": NODES[5],
}


def parse_sets(items) -> dict:
    """{node name: {param: value}} from ``NODE.NAME=VALUE`` items (YAML values)."""
    from ftc_common.parameters import parse_value, suggest

    out: dict = {}
    for item in items:
        key, sep, value = item.partition("=")
        node, dot, name = key.partition(".")
        if not sep or not dot or not name:
            raise ValueError(f"--set takes NODE.NAME=VALUE, got {item!r}")
        if node not in NODE_NAMES:
            raise ValueError(
                f"--set {item!r}: unknown node {node!r}{suggest(node, NODE_NAMES)}; "
                f"one of {', '.join(NODE_NAMES)}"
            )
        try:
            out.setdefault(node, {})[name] = parse_value(value)
        except ValueError as err:
            raise ValueError(f"--set {item!r}: {err}") from None
    return out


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


#: How long to listen for other nodes on a candidate domain before using it (s).
DOMAIN_PROBE_S = 1.0


def _lock_domain(domain: int):
    """An exclusive lock on ``domain`` among this host's runners (open file), or None if taken.

    Held for the life of the run: two runners on one host can never pick the same domain.
    """
    path = Path(tempfile.gettempdir()) / f"ftc_ros_domain_{domain}.lock"
    try:
        f = open(path, "a")
    except OSError:
        return None  # another user's lock file: taken
    try:
        fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        f.close()
        return None
    return f


def domain_nodes(domain: int, probe_s: float = DOMAIN_PROBE_S) -> list:
    """Names of the ROS nodes already on ``domain`` (listening ``probe_s`` s for them)."""
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain)
    try:
        node = rclpy.create_node("run_scenario_domain_probe", context=ctx)
        deadline = time.monotonic() + probe_s
        while True:
            others = sorted(
                ns.rstrip("/") + "/" + n
                for n, ns in node.get_node_names_and_namespaces()
                if n != "run_scenario_domain_probe"
            )
            if others or time.monotonic() > deadline:
                node.destroy_node()
                return others
            time.sleep(0.05)
    finally:
        ctx.try_shutdown()


def reserve_domain(requested: int | None):
    """(domain, lock) for this run: ``requested``, or the first free one from 1 + pid % 100.

    A domain is free when no other runner of this host holds its lock and no ROS node is
    seen on it.  A requested domain that is not free is an error (ValueError) rather than a
    silent mix of two graphs.
    """
    candidates = (
        [requested] if requested is not None else [1 + (os.getpid() + i) % 100 for i in range(100)]
    )
    for domain in candidates:
        lock = _lock_domain(domain)
        if lock is None:
            if requested is not None:
                raise ValueError(
                    f"ROS_DOMAIN_ID {domain} is in use by another run_scenario "
                    "on this host; choose another --domain-id"
                )
            continue
        others = domain_nodes(domain)
        if not others:
            return domain, lock
        lock.close()
        if requested is not None:
            raise ValueError(
                f"ROS_DOMAIN_ID {domain} is in use (nodes {', '.join(others[:5])}); "
                "choose another --domain-id"
            )
    raise ValueError("no free ROS_DOMAIN_ID in 1..100")


#: The inject_fault option of each fault.* parameter of the scenario file.
FAULT_OPTIONS = {
    "fault.shape": "--shape",
    "fault.joints": "--joints",
    "fault.magnitude": "--magnitude",
    "fault.frequency": "--frequency",
    "fault.phase": "--phase",
    "fault.profile": "--profile",
    "fault.evolution_rate": "--rate",
}


def fault_argv(injector_params: dict, onset: str) -> list:
    """The ``inject_fault`` arguments for the fault the scenario file describes."""
    argv = []
    for name, option in FAULT_OPTIONS.items():
        if name in injector_params:
            value = injector_params[name]
            argv += [option, *map(str, value if isinstance(value, (list, tuple)) else [value])]
    return argv + ["--onset", str(onset)]


def resolve_scenario(path: Path, overrides: dict) -> dict:
    """The scenario file ``path`` with ``overrides`` ({node name: {name: value}}) on top,
    validated in full before anything starts; ValueError with one line saying what is wrong.

    :func:`ftc_common.parameters.validate_scenario` against every node's table
    (:data:`ftc_analysis.headless.NODE_TABLES`) refuses a section that is no node of the
    graph, a parameter a node does not declare (each with the closest known name), a value of
    the wrong type or out of range; :meth:`ftc_analysis.headless.Scenario.check` refuses
    nodes that disagree on what they share; the observer designs for the plant's sensor
    unless the scenario says otherwise (:func:`ftc_analysis.headless.follow_plant_sensor`).
    A whole number given for a float parameter
    becomes a float (``--set ftc_controller.kp=[50,50,50]``), as the nodes declare them.

    The result is a ROS 2 parameter file, ``{node: {"ros__parameters": {name: value}}}``,
    with every parameter of every node, typed.
    """
    from ftc_analysis.headless import (
        NODE_TABLES,
        Scenario,
        follow_plant_robot,
        follow_plant_sensor,
    )
    from ftc_common.parameters import read_yaml, validate_scenario

    values = follow_plant_sensor(
        validate_scenario(read_yaml(path), NODE_TABLES, overrides), path, overrides
    )
    follow_plant_robot(values, path, overrides)
    graph = {
        n: values[n] for n in ("puma_sim", "fault_injector", "ftc_observers", "ftc_controller")
    }
    # The plant's duration 0 (until stopped) is a graph run's choice too.
    Scenario(
        graph["puma_sim"] | {"duration": 1.0},
        graph["fault_injector"],
        graph["ftc_observers"],
        graph["ftc_controller"],
        str(path),
    ).check()
    return {node: {"ros__parameters": vals} for node, vals in values.items()}


def node_processes(
    layout: str, scenario: Path, process_argv: list, logs: Path, recorder_argv=None
) -> list:
    """The graph's processes, the one hosting the recorder first: one per node, or one
    graph_container hosting all five; each given ``scenario`` (the resolved scenario: every
    node's parameters, the runner's included) as its one parameter file and
    ``process_argv`` (:func:`ftc_ros.runtime.process_argv`) as its process settings.

    A recorder in a process of its own gets ``recorder_argv`` instead (default: normal
    scheduling, no CPU latency request): it must not preempt the loop, and its queues absorb
    a delay (topics.DATA_QOS).
    """
    if recorder_argv is None:
        recorder_argv = runtime.process_argv(process_argv[1], 0, "off")

    def proc(key, args):
        return NodeProcess(*key, args, log_path=logs / f"{key[1]}.log")

    if layout == "processes":
        return [
            proc(
                key,
                [
                    *(recorder_argv if key == NODES[0] else process_argv),
                    *ros_args(None, [scenario]),
                ],
            )
            for key in NODES
        ]
    from ftc_bringup.container import NODES as HOSTED

    return [
        proc(
            ("ftc_bringup", "graph_container"),
            ["--nodes", *HOSTED, *process_argv, *ros_args(None, [scenario])],
        )
    ]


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


#: The per-tick topics in the order one lockstep tick publishes them, and their publisher.
TICK_ORDER = tuple(
    (t, topics.PUBLISHER[t])
    for t in (
        topics.JOINT_STATES,
        topics.GROUND_TRUTH,
        topics.CLOCK,
        topics.VELOCITY_ESTIMATE,
        topics.UNCERTAINTY_ESTIMATE,
        topics.FAULT_ESTIMATE,
        topics.TORQUE_FAULT_ESTIMATE,
        topics.TORQUE,
        topics.REFERENCE,
        topics.FAULT,
    )
)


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


#: errno values of a bag or result that cannot be written, as the writer's log shows them.
DISK_ERRNOS = (13, 28, 30, 122, 5)  # EACCES, ENOSPC, EROFS, EDQUOT, EIO
_ERRNO_LINE = re.compile(r"(\w*Error): \[Errno (\d+)\] (.*)")


#: The bag writer's own line for a disk error (ftc_recording.bag_pipe).
_WRITER_LINE = re.compile(r"disk error, recording stopped: ([^;]*)")


def disk_error(text: str) -> str | None:
    """The cause of the last disk error in a log, or None: the bag writer's line
    ("disk error, recording stopped: no space left on device (ENOSPC): ..."), or an
    "<Error>: [Errno N] ..." line with a disk errno."""
    found = None
    for line in text.splitlines():
        w = _WRITER_LINE.search(line)
        m = _ERRNO_LINE.search(line)
        if w:
            found = w.group(1).strip()
        elif m and int(m.group(2)) in DISK_ERRNOS:
            found = f"[Errno {m.group(2)}] {m.group(3).strip()}"
    return found


def process_state(pid: int) -> str:
    """The state letter of a process (/proc/<pid>/stat: R, S, T = stopped ...), or "?"."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return "?"


class GraphRun:
    """One run of the graph, phase by phase::

        run = GraphRun(args)        # args: parse_args(...)
        try:
            run.prepare()           # scenario validated and written, domain, processes
            run.start()             # processes started
            run.wait_connected()    # every edge matched, as each publisher reports
            run.inject()            # the scenario's fault, by the injector's services
            run.go()                # the plant started
            run.run()               # until the duration (stall detection)
            run.stop()              # nodes stopped, the recorder last
        finally:
            run.close()
        run.report(); run.analyse()

    Every phase raises :class:`RunError` (message, exit code) when the run cannot go on.
    ``bag`` and ``results`` default to ``<args.bags>/<name>`` and ``<args.results>/<name>``;
    ``duration`` (s simulated, default the option's or the scenario's; 0 = until stopped).
    """

    def __init__(
        self,
        args,
        bag: Path | None = None,
        results: Path | None = None,
        duration: float | None = None,
    ):
        self.args = args
        self.name = args.name or f"{datetime.now():%Y%m%d_%H%M%S}_{args.mode}"
        self.bag = Path(bag) if bag else args.bags / self.name
        self.results = Path(results) if results else args.results / self.name
        self.logs = self.results / "logs"
        self.duration = duration
        self.scenario_in = Path(
            args.scenario or share_path("ftc_analysis", "scenarios", "paper_scenario.yaml")
        )
        self.scenario = self.results / "scenario.yaml"  # the resolved one, given to every node
        self.params: dict = {}
        self.procs: list = []
        self.watcher = None
        self.ctx = None
        self.spinners = None
        self.domain = self.domain_lock = None
        self.started = False  # the plant was started: the bag belongs to a run
        self.created: list = []  # directories this run created (removed if its start fails)
        self.t_run = None
        self.said: set = set()  # (topic, foreign publisher) said during the run
        self.untrusted_at = None  # when a node first said it no longer trusts an input
        self.gaps_said = 0
        self.wall = math.nan
        self.bag_counts: dict = {}

    # -- phase 1
    def runner_overrides(self, duration: float) -> dict:
        a = self.args
        return {
            "recorder": {"output": str(self.bag)},
            "fault_injector": {"arm_on_start": False},  # the service call arms it
            # The observer follows the plant's timing: a lockstep observer in a real-time
            # graph waits forever for the torque of a tick the controller skipped.
            "ftc_observers": {"timing": a.timing},
            "ftc_controller": {"mode": a.mode},
            # start_subscribers: the plant itself must have matched every /joint_states
            # subscriber the runner checks for before it publishes step 0.  wait_for_fault:
            # each step integrates the injector's fault for it (in real time, at the latest
            # at the next tick).
            "puma_sim": {
                **({"plant": a.plant} if a.plant else {}),
                **({"model_error": a.model_error} if a.model_error else {}),
                **(
                    {"model_error_seed": a.model_error_seed}
                    if a.model_error_seed is not None
                    else {}
                ),
                "timing": a.timing,
                "duration": duration,
                "autostart": False,
                "wait_for_fault": True,
                "start_subscribers": EDGES[0][2],
            },
        }

    def design_for(self, plant_cfg: dict) -> dict:
        """For a plant with model error (``--model-error``), the robust method's design for
        the robot's plants of that preset where one ships (``ftc_analysis.fit_diagnosis
        --model-error``: its weights and bounds); the scenario's observers otherwise, and
        ``--set ftc_observers.*`` over either."""
        from ftc_analysis.fit_diagnosis import load_design
        from ftc_common.parameters import load_node_parameters

        preset = self.args.model_error or plant_cfg.get("model_error", "ideal")
        obs_cfg = load_node_parameters(self.scenario_in, "ftc_observers")
        obs_cfg.update(self.args.overrides.get("ftc_observers", {}))
        if preset == "ideal" or obs_cfg.get("method", "robust") != "robust":
            return {}
        return load_design(str(plant_cfg.get("robot", "puma560_3dof")), preset) or {}

    def prepare(self) -> None:
        """Validate the scenario and the overrides in full, claim the run name and a ROS
        domain, write the resolved scenario; nothing is created before it is valid."""
        from ftc_common.parameters import load_node_parameters, write_scenario

        a = self.args
        where = f"scenario {self.scenario_in}"
        if not self.scenario_in.is_file():
            raise RunError(f"no scenario file {self.scenario_in}", EXIT_USAGE)
        try:
            plant_cfg = load_node_parameters(self.scenario_in, "puma_sim")
            plant_cfg.update(a.overrides.get("puma_sim", {}))
            duration = self.duration
            if duration is None:
                duration = a.duration or plant_cfg.get("duration") or 20.0
            if not isinstance(duration, (int, float)) or isinstance(duration, bool):
                raise ValueError(f"puma_sim.duration must be a number, got {duration!r}")
            if not (duration >= 0 and math.isfinite(duration)) or (
                self.duration is None and duration == 0
            ):
                raise ValueError(f"puma_sim duration must be > 0 for a run, got {duration!r}")
            overrides = self.runner_overrides(float(duration))
            if a.timing == "realtime":
                # The controller counts a gap of its measurements as the plant reports one.
                from puma_sim.plant import NODE_PARAMETERS

                limit = next(p.default for p in NODE_PARAMETERS if p.name == "timer_gap_limit")
                overrides["ftc_controller"]["gap_limit"] = plant_cfg.get("timer_gap_limit", limit)
            overrides["ftc_observers"].update(self.design_for(plant_cfg))
            for node, values in a.overrides.items():  # --set, on top of the runner's own
                overrides.setdefault(node, {}).update(values)
            overrides["puma_sim"]["duration"] = float(duration)
            self.params = resolve_scenario(self.scenario_in, overrides)
        except (ValueError, TypeError, OSError) as err:
            raise RunError(f"{where}: {err}", EXIT_USAGE) from None
        self.duration = float(duration)
        plant = self.params["puma_sim"]["ros__parameters"]
        self.rate = float(plant.get("rate", 1000.0))
        if self.bag.exists() and (not self.bag.is_dir() or any(self.bag.iterdir())):
            raise RunError(
                f"bag directory {self.bag} exists and is not empty (choose another "
                "--name or --bags)",
                EXIT_USAGE,
            )
        try:
            self.domain, self.domain_lock = reserve_domain(a.domain_id)  # held for the run
        except ValueError as err:
            raise RunError(str(err), EXIT_USAGE) from None
        # The recorder stores the scenario it was given in the bag (parameter scenario_file).
        self.params.setdefault("recorder", {"ros__parameters": {}})["ros__parameters"][
            "scenario_file"
        ] = str(self.scenario)
        for d in (self.bag, self.logs):
            self._mkdir(d)
        try:
            probe = self.bag / ".write_test"
            probe.write_bytes(b"")
            probe.unlink()
            write_scenario(
                {n: body["ros__parameters"] for n, body in self.params.items()},
                self.scenario,
                header=f"The scenario of run {self.name}: {self.scenario_in}\n"
                "with the runner's and the --set overrides, typed: every node's parameters.",
            )
        except OSError as err:
            raise RunError(
                f"cannot write {err.filename or self.bag}: {err.strerror}", EXIT_DISK
            ) from None
        argv = runtime.process_argv(a.executor, a.rt_priority, a.cpu_latency)
        self.procs = node_processes(a.layout, self.scenario, argv, self.logs)
        if a.foxglove is not None:  # the live view, at normal priority (docs/playback.md)
            self.procs.append(
                NodeProcess(
                    "ftc_recording",
                    "foxglove_bridge",
                    [*runtime.process_argv(a.executor, 0, "off"), *ros_args({"port": a.foxglove})],
                    log_path=self.logs / "foxglove_bridge.log",
                )
            )
        for p in self.procs:  # the run's own domain, whatever the caller's environment says
            p.env["ROS_DOMAIN_ID"] = str(self.domain)
            p.env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

    def _mkdir(self, d: Path) -> None:
        missing = [q for q in (d, *d.parents) if not q.exists()]
        try:
            d.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise RunError(
                f"cannot create {err.filename or d}: {err.strerror}", EXIT_DISK
            ) from None
        if missing:
            self.created.append(missing[-1])

    def header(self) -> str:
        a = self.args
        return (
            f"run {self.name}: mode {a.mode}, {a.timing}, plant {self.plant_name()}, "
            f"{self.duration:g} s simulated, "
            f"layout {a.layout}, executor {a.executor}, rt priority {a.rt_priority}, "
            f"cpu latency {a.cpu_latency}{'' if a.cpu_latency == 'off' else ' µs'}, "
            f"idle spin {a.idle_spin}, ROS_DOMAIN_ID={self.domain}, "
            f"scenario {self.scenario_in}"
            + (f", live view ws://127.0.0.1:{a.foxglove}" if a.foxglove is not None else "")
        )

    def plant_name(self) -> str:
        """The plant's physics, and its model error where it has one (``builtin, model error
        typical seed 3``)."""
        p = self.params.get("puma_sim", {}).get("ros__parameters", {})
        name = str(p.get("plant", "builtin"))
        if p.get("model_error", "ideal") != "ideal":
            name += f", model error {p['model_error']} seed {p.get('model_error_seed', 0)}"
        return name

    # -- phase 2
    def start(self) -> None:
        """The runner's own node on the run's domain, the idle spinners, every process."""
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, domain_id=self.domain)
        self.watcher = Watcher(self.ctx)
        if signal.getsignal(signal.SIGTERM) is _interrupt:
            # rclpy.init installs a SIGINT handler of its own (to wake executors); main()'s
            # takes SIGINT back (the runner's node spins with timeouts).
            signal.signal(signal.SIGINT, _interrupt)
        if self.args.idle_spin == "on":
            self.spinners = idle_spin.IdleSpinners()
            self.spinners.start()
            print(
                f"  idle spin: {self.spinners.count} SCHED_IDLE busy loops "
                f"(cpuidle driver: {idle_spin.cpuidle_driver()})"
            )
        for p in self.procs:
            p.start()
        self.t_start = time.monotonic()

    # -- phase 3
    def wait_connected(self, timeout: float | None = None) -> None:
        """Until every edge of the graph is matched, as its publisher reports."""
        timeout = self.args.timeout if timeout is None else timeout
        deadline = self.t_start + timeout
        while missing := self.watcher.missing_edges():
            if not all(p.alive() for p in self.procs):
                raise RunError("a node exited during start-up")
            if time.monotonic() > deadline:
                raise RunError(f"graph not connected after {timeout:g} s: {'; '.join(missing)}")
            self.watcher.spin(0.05)
        n = len(self.procs)
        print(
            f"  graph connected: {n} process{'es' if n > 1 else ''}, "
            f"{time.monotonic() - self.t_start:.1f} s after their start"
        )

    # -- phase 4
    def inject(self, onset: str | None = None) -> None:
        """The scenario's fault (``onset`` s, default --fault-onset or the scenario's), by the
        injector's services as ``inject_fault`` calls them; nothing with --fault-onset none."""
        onset = self.args.fault_onset if onset is None else onset
        if onset == "none":
            return
        from fault_injector import cli
        from ftc_common.parameters import load_node_parameters

        inj = self.params["fault_injector"]["ros__parameters"]
        onset = onset if onset is not None else str(inj["fault.onset"])
        # The fault as the scenario file and --set describe it, with the resolved values.
        given = {
            **load_node_parameters(self.scenario_in, "fault_injector"),
            **self.args.overrides.get("fault_injector", {}),
        }
        argv = fault_argv({k: v for k, v in inj.items() if k in given}, onset)
        print(f"  inject_fault {' '.join(argv)}: ", end="", flush=True)
        if cli.run(cli.parse_args(argv), self.watcher.node) != 0:
            raise RunError("the injector refused the scenario's fault")

    # -- phase 5
    def go(self) -> None:
        """Start the plant (its ~/start service): from here the bag is the run's.  Not with
        a publisher the contract does not name on the graph's topics: the receivers could not
        tell its messages from the real ones (exit 4)."""
        self.watcher.poll_publishers(every=0.0)
        if foreign := self.watcher.foreign_publishers():
            raise RunError(
                f"a publisher the graph contract does not name is on the graph's topics before "
                f"the start: {foreign_summary(foreign)}; the receivers could not tell its "
                "messages from the real ones, so the plant was not started",
                EXIT_REFUSED,
            )
        answer = self.watcher.trigger("/puma_sim/start")
        if not answer.success:
            raise RunError(f"plant did not start: {answer.message}")
        self.started = True
        self.t_run = time.monotonic()
        self.watcher.progressed = self.t_run

    def check_alive(self) -> None:
        if not all(p.alive() for p in self.procs):
            raise RunError("a node exited during the run")

    def check_stall(self) -> None:
        """RunError(EXIT_STALLED) once simulated time has not advanced for --stall-timeout s."""
        w = self.watcher
        idle = time.monotonic() - w.progressed
        if idle <= self.args.stall_timeout:
            return
        stopped = [
            p.name for p in self.procs if p.proc is not None and process_state(p.proc.pid) == "T"
        ]
        raise RunError(
            f"stalled: simulated time has not advanced for {idle:.0f} s of wall time "
            f"(t = {self.watcher.sim_time:g} s): "
            + stall_reason(w.recorder_counts, w.refusals, w.foreign_publishers())
            + (f"; process stopped (SIGSTOP): {', '.join(stopped)}" if stopped else ""),
            EXIT_STALLED,
        )

    def check_publishers(self, progress: Progress) -> None:
        """Say each foreign publisher and timer gap once, as they come; RunError(EXIT_REFUSED)
        once a node no longer trusts an input (its publishers cannot be told apart: the run
        cannot go on as the contract's)."""
        w = self.watcher
        w.poll_publishers()
        for topic, names in w.foreign_publishers().items():
            for name in names:
                if (topic, name) not in self.said:
                    self.said.add((topic, name))
                    progress.say(
                        f"  foreign publisher: {name} on {topic} (the graph contract names "
                        f"{topics.PUBLISHER[topic]}); its messages are refused"
                    )
        for gap, at in w.timer_gaps[self.gaps_said :]:
            progress.say(
                f"  timer gap: the plant's timer did not run for {gap:.3f} s at t = {at:.3f} s"
            )
        self.gaps_said = len(w.timer_gaps)
        if not (untrusted := w.untrusted()):
            return
        # A second for the safe hold to go round the graph into the bag, and for the
        # foreign publisher's node to be named, before the run is stopped.
        self.untrusted_at = self.untrusted_at or time.monotonic()
        if time.monotonic() - self.untrusted_at >= UNTRUSTED_GRACE_S:
            node, topic, why = untrusted[0]
            raise RunError(
                f"{node} stopped trusting {topic}: {why}; the controller holds safely and the "
                f"run is stopped (foreign publishers: {foreign_summary(w.foreign_publishers())})",
                EXIT_REFUSED,
            )

    def run(self) -> None:
        """Until the plant reports the duration, with a progress line."""
        progress = Progress(self.duration)
        try:
            while self.watcher.sim_time < self.duration - 1e-9:
                self.check_alive()
                self.check_publishers(progress)
                self.check_stall()
                self.watcher.spin(0.1)
                progress.update(self.watcher.sim_time)
        finally:
            progress.done()

    # -- phase 6
    def stop(self, plant_first: bool = False) -> int:
        """Wait until the last step has gone round the graph and into the bag, check that
        every per-tick message is there (lockstep with a duration), stop the nodes, then
        the recorder (in the container, the one process: it closes the bag as it stops).
        ``plant_first``: stop the plant first (a plant without a duration, which never
        holds): its process, or the container as a whole (the recorder closes the bag as it
        stops; the last ticks in flight may be left out).  0, the recorder's exit code."""
        w = self.watcher
        w.poll_publishers(every=0.0)  # the last look at the graph's publishers
        if plant_first and len(self.procs) == 1:
            self.wall = time.monotonic() - (self.t_run or self.t_start)
            if (code := self.procs[0].stop()) != 0:
                raise RunError(f"{self.procs[0].name}, the recorder's process, exited with {code}")
            return code
        if plant_first:
            self.procs[-1].stop()
        self.wait_quiet()
        self.wall = time.monotonic() - (self.t_run or self.t_start)
        if self.duration > 0:
            ticks = round(w.sim_time * self.rate) + 1
            if short := w.unrecorded(ticks, self.args.timing):
                raise RunError(
                    f"the recorder missed messages: {', '.join(short)}; "
                    f"see {self.procs[0].log_path}",
                    show_logs=True,
                )
        cpu = ", ".join(
            f"{p.executable} {c:.1f}" for p in self.procs if (c := p.cpu_seconds()) is not None
        )
        print(f"  CPU time per process since start-up (s), over {self.wall:.1f} s of run: {cpu}")
        for p in self.procs[1:]:
            code = p.stop()
            if code not in (0, None):
                print(f"  warning: {p.name} exited with {code} (see {p.log_path})")
        self.wait_quiet()
        code = self.procs[0].stop()
        if code != 0:
            raise RunError(f"{self.procs[0].name}, the recorder's process, exited with {code}")
        return code

    def wait_quiet(self) -> None:
        try:
            self.watcher.wait_quiet(self.procs[0])
        except RuntimeError as err:
            raise RunError(str(err)) from None

    def close(self) -> None:
        """Stop whatever still runs; after a failed start, remove the bag directory it
        created (the run name stays free; the logs stay in results/<run>/logs)."""
        for p in self.procs:
            p.stop()
        if self.spinners:
            self.spinners.stop()
        if self.watcher:
            self.watcher.node.destroy_node()
        if self.ctx:
            self.ctx.try_shutdown()
        if not self.started:
            for d in self.created:
                if (
                    d == self.bag
                    or self.bag.is_relative_to(d)
                    and not self.results.is_relative_to(d)
                ):
                    shutil.rmtree(d, ignore_errors=True)
        self._read_bag_counts()

    def _read_bag_counts(self) -> None:
        import yaml

        try:
            meta = yaml.safe_load((self.bag / "metadata.yaml").read_text())
            info = meta["rosbag2_bagfile_information"]
            self.bag_counts = {
                t["topic_metadata"]["name"]: t["message_count"]
                for t in info["topics_with_message_count"]
            }
        except (OSError, KeyError, TypeError, ValueError):
            self.bag_counts = {}

    def failure(self, err: RunError) -> int:
        """Print why the run failed (the cause of a disk error from the logs) and the end of
        the log of every node that exited (of every node with ``show_logs``); the exit code."""
        code, message = err.code, str(err)
        if code == EXIT_FAILED:
            for p in self.procs:
                if cause := disk_error(p.output()):
                    code = EXIT_DISK
                    message = f"the bag could not be written: {cause} (in {p.log_path})"
                    break
        print(f"run_scenario: {message}", file=sys.stderr)
        if code in (EXIT_FAILED, EXIT_STALLED):
            for p in self.procs:
                if p.proc is None or (p.proc.poll() is None and not err.show_logs):
                    continue
                tail = "\n    ".join(p.output().strip().splitlines()[-8:])
                done = p.proc.poll() is not None
                state = f"exited with {p.proc.returncode}" if done else f"log {p.log_path}"
                print(f"  {p.name} ({state}):\n    {tail}", file=sys.stderr)
        if self.bag.exists() and self.started:
            print(f"  bag (incomplete): {self.bag}", file=sys.stderr)
        return code

    # -- after the run
    def report(self) -> int:
        """The bag's message count (as ``bag_tools info`` counts it), the late ticks and
        timer gaps of a real-time run, the foreign publishers and the refusals; EXIT_REFUSED
        if a node refused input or a foreign publisher was seen (unless --tolerate-refusals),
        else EXIT_TIMER_GAP if the plant's timer had gaps (unless --tolerate-timer-gaps),
        else EXIT_OK."""
        w = self.watcher
        total = sum(self.bag_counts.values())
        data = sum(n for t, n in self.bag_counts.items() if t not in QUIET)
        print(
            f"  bag: {self.bag} ({total} messages: {data} on the graph's topics, "
            f"{total - data} on {', '.join(QUIET)})"
        )
        print(f"  logs: {self.logs}; scenario as run: {self.scenario}")
        if self.args.timing == "realtime" and "late_ticks" in w.plant:
            ticks = round(w.sim_time * self.rate)
            late = int(w.plant["late_ticks"])
            share = f" ({100 * late / ticks:.3f} %)" if ticks else ""
            p99 = w.plant.get("command_latency_us_p99")
            print(
                f"  late ticks: {late} of {ticks}{share} (the torque of the previous tick not "
                "there at the next)"
                + (f"; command latency p99 {float(p99):.0f} µs" if p99 else "")
            )
        if self.args.timing == "realtime" and w.timer_gaps:
            longest, at = max(w.timer_gaps)
            print(
                f"  timer gaps: {len(w.timer_gaps)} (the plant's timer did not run for longer "
                f"than its timer_gap_limit); longest {longest:.3f} s at t = {at:.3f} s"
            )
        code = EXIT_OK
        foreign = w.foreign_publishers()
        if foreign:
            print(f"  foreign publishers: {foreign_summary(foreign)}")
        if lines := refusal_summary(w.refusals):
            print("  refused input (node: topic: reason count):")
            for line in lines:
                print(f"    {line}")
        if (lines or foreign) and not self.args.tolerate_refusals:
            what = "nodes refused input" if lines else "foreign publishers on the graph's topics"
            print(f"run_scenario: {what} (exit 4; --tolerate-refusals to accept)", file=sys.stderr)
            code = EXIT_REFUSED
        elif self.args.timing == "realtime" and w.timer_gaps and not self.args.tolerate_timer_gaps:
            print(
                "run_scenario: the plant's timer had gaps: the graph did not run in real time "
                "(exit 6; --tolerate-timer-gaps to accept)",
                file=sys.stderr,
            )
            code = EXIT_TIMER_GAP
        return code

    def analyse(self) -> int:
        from ftc_analysis import analyze

        return analyze.main(
            [
                str(self.bag),
                "--out",
                str(self.results),
                "--mode",
                self.args.mode,
                "--scenario",
                str(self.scenario),
            ]
        )


#: The signal that interrupted the run (SIGINT or SIGTERM), if any.
_interrupted: list = []


def _interrupt(signum, frame):
    """Ctrl-C or SIGTERM: remembered (the nodes, in the same process group, may exit before
    the runner notices the signal: that is no failure of theirs), then KeyboardInterrupt."""
    _interrupted.append(signum)
    raise KeyboardInterrupt


def run(args) -> int:
    graph = GraphRun(args)
    try:
        graph.prepare()
    except RunError as err:
        graph.close()  # what it created, if anything
        print(f"run_scenario: {err}", file=sys.stderr)
        return err.code
    print(graph.header(), flush=True)
    code = EXIT_OK
    try:
        try:
            graph.start()
            graph.wait_connected()
            graph.inject()
            graph.go()
            graph.run()
            graph.stop()
        except RunError as err:
            code = EXIT_INTERRUPTED if _interrupted else graph.failure(err)
        except KeyboardInterrupt:
            code = EXIT_INTERRUPTED
        except RuntimeError:
            # A KeyboardInterrupt raised inside an rclpy (pybind11) call surfaces as
            # "Unable to convert call argument ...": after a signal it is the interrupt.
            if not _interrupted:
                raise
            code = EXIT_INTERRUPTED
    finally:
        if code == EXIT_INTERRUPTED:
            signal.signal(signal.SIGINT, signal.SIG_IGN)  # a second Ctrl-C: no traceback
        graph.close()
    if code == EXIT_INTERRUPTED:
        where = f"; bag (incomplete): {graph.bag}" if graph.started else ""
        print(f"\nrun_scenario: interrupted: every node stopped{where}", file=sys.stderr)
        return code
    if code != EXIT_OK:
        return code
    code = graph.report()
    if args.no_analysis:
        return code
    return graph.analyse() or code


def main(argv=None):
    signal.signal(signal.SIGTERM, _interrupt)
    signal.signal(signal.SIGINT, _interrupt)
    try:
        return run(parse_args(argv))
    except RuntimeError as err:  # a node or service that stopped answering
        if _interrupted:  # the interrupt, surfacing from inside an rclpy call
            signal.signal(signal.SIGINT, signal.SIG_IGN)
            print("\nrun_scenario: interrupted", file=sys.stderr)
            return EXIT_INTERRUPTED
        print(f"run_scenario: {err}", file=sys.stderr)
        return EXIT_FAILED
    except KeyboardInterrupt:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        print("\nrun_scenario: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
