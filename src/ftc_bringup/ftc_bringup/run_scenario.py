"""run_scenario: the paper's scenario over ROS 2, recorded to MCAP, then analysed.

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
from ftc_common.parameters import load_node_parameters
from ftc_ros import instrumentation, runtime, services, topics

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


def scheduling_env(rt_priority: int, cpu_latency: str) -> dict:
    """The environment that gives the graph's processes ``rt_priority`` (0 = normal) and the
    CPU wake-up latency request ``cpu_latency`` (µs, or "off")."""
    return {
        runtime.RT_PRIORITY_ENV: str(rt_priority),
        runtime.CPU_LATENCY_ENV: "" if cpu_latency == "off" else cpu_latency,
    }


def parse_args(argv=None):
    ap = argparse.ArgumentParser(prog="run_scenario", description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--mode",
        choices=("ctc", "ctc_nn", "ftc"),
        default="ftc",
        help="controller mode (default %(default)s)",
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
        help="rclpy executor of every node (default: $FTC_EXECUTOR, else events: "
        "the fastest measured, BENCHMARKS.md)",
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
        "--timeout",
        type=float,
        default=30.0,
        help="s to wait for the graph to connect (default %(default)s)",
    )
    args = ap.parse_args(argv)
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
    """{(package, executable): {param: value}} from ``NODE.NAME=VALUE`` items (YAML values)."""
    import yaml

    out: dict = {}
    for item in items:
        key, sep, value = item.partition("=")
        node, dot, name = key.partition(".")
        if not sep or not dot or not name:
            raise ValueError(f"--set takes NODE.NAME=VALUE, got {item!r}")
        if node not in NODE_NAMES:
            raise ValueError(
                f"--set {item!r}: unknown node {node!r}; one of {', '.join(NODE_NAMES)}"
            )
        out.setdefault(NODE_NAMES[node], {})[name] = yaml.safe_load(value)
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
        self.node.create_subscription(
            DiagnosticArray, topics.DIAGNOSTICS, self.on_diag, topics.DATA_QOS
        )

    def on_diag(self, msg):
        for s in msg.status:
            values = {kv.key: kv.value for kv in s.values}
            if s.name.endswith(instrumentation.MATCHED_STATUS):
                self.matched.update({k: int(v) for k, v in values.items()})
            elif s.name == "puma_sim: plant" and "time_s" in values:
                self.sim_time = max(self.sim_time, float(values["time_s"]))
            elif s.name == "recorder":
                self.recorder_counts = {k: int(v) for k, v in values.items()}
                # Data topics only: the recorder records its own reports and the log.
                self.recorded.append(
                    sum(n for k, n in self.recorder_counts.items() if k not in QUIET)
                )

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


def node_processes(layout: str, scenario: Path, overrides: dict, env: dict, logs: Path) -> list:
    """The graph's processes, the one hosting the recorder first: one per node, or one
    graph_container hosting all five.

    In a container a ``-p`` override would reach every node declaring that name, so the
    per-node overrides go into a parameter file of their own (``logs/overrides.yaml``), read
    after the scenario's.
    """

    def proc(key, args):
        # The recorder stays at normal priority: it must not preempt the loop, and its
        # queues absorb a delay (topics.DATA_QOS).
        own = {**env, runtime.RT_PRIORITY_ENV: "0"} if key == NODES[0] else env
        return NodeProcess(*key, args, env=own, log_path=logs / f"{key[1]}.log")

    if layout == "processes":
        return [proc(key, ros_args(overrides.get(key), [scenario])) for key in NODES]
    import yaml

    from ftc_bringup.container import NODES as HOSTED

    logs.mkdir(parents=True, exist_ok=True)
    path = logs / "overrides.yaml"
    path.write_text(
        yaml.safe_dump(
            {
                name: {"ros__parameters": overrides[key]}
                for name, key in NODE_NAMES.items()
                if overrides.get(key)
            }
        )
    )
    return [
        proc(
            ("ftc_bringup", "graph_container"),
            ["--nodes", *HOSTED, *ros_args(None, [scenario, path])],
        )
    ]


def fail(procs, message: str, show_logs: bool = False) -> int:
    """Print why the run failed, and the end of the log of every node that exited (of every
    node with ``show_logs``); 1."""
    print(f"run_scenario: {message}", file=sys.stderr)
    for p in procs:
        if p.proc is None or (p.alive() and not show_logs):
            continue
        tail = "\n    ".join(p.output().strip().splitlines()[-8:])
        state = f"log {p.log_path}" if p.alive() else f"exited with {p.proc.returncode}"
        print(f"  {p.name} ({state}):\n    {tail}", file=sys.stderr)
    return 1


def run(args) -> int:
    scenario = args.scenario or share_path("ftc_analysis", "scenarios", "paper_scenario.yaml")
    if not Path(scenario).is_file():
        print(f"run_scenario: no scenario file {scenario}", file=sys.stderr)
        return 2
    try:
        plant_cfg = load_node_parameters(scenario, "puma_sim")
        for node_name in ("fault_injector", "ftc_observers", "ftc_controller", "recorder"):
            load_node_parameters(scenario, node_name)
        duration = args.duration or float(plant_cfg.get("duration") or 20.0)
        if not (duration > 0 and math.isfinite(duration)):
            raise ValueError(f"puma_sim duration must be > 0 for a run, got {duration!r}")
    except (ValueError, TypeError, OSError) as err:
        print(f"run_scenario: scenario {scenario}: {err}", file=sys.stderr)
        return 2
    name = args.name or f"{datetime.now():%Y%m%d_%H%M%S}_{args.mode}"
    bag, results = args.bags / name, args.results / name
    if bag.exists() and any(bag.iterdir()):
        print(
            f"run_scenario: bag directory {bag} exists and is not empty (choose another "
            "--name or --bags)",
            file=sys.stderr,
        )
        return 2
    try:
        domain, domain_lock = reserve_domain(args.domain_id)  # held until the process exits
    except ValueError as err:
        print(f"run_scenario: {err}", file=sys.stderr)
        return 2
    env = {
        "ROS_DOMAIN_ID": str(domain),
        "ROS_AUTOMATIC_DISCOVERY_RANGE": os.environ.get(
            "ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST"
        ),
    }
    env["FTC_EXECUTOR"] = args.executor
    env.update(scheduling_env(args.rt_priority, args.cpu_latency))
    os.environ.update(env)
    overrides = {
        ("ftc_recording", "recorder"): {"output": str(bag)},
        ("fault_injector", "injector"): {"arm_on_start": False},  # the service call arms it
        # The observer follows the plant's timing: a lockstep observer in a real-time graph
        # waits forever for the torque of a tick the controller skipped (it stops for good).
        ("ftc_observers", "observer"): {"timing": args.timing},
        ("ftc_controller", "controller"): {"mode": args.mode},
        # start_subscribers: the plant itself must have matched every /joint_states
        # subscriber the runner checks for before it publishes step 0.  wait_for_fault:
        # each step integrates the injector's fault for it (in real time, at the latest
        # at the next tick).
        ("puma_sim", "plant"): {
            "timing": args.timing,
            "duration": duration,
            "autostart": False,
            "wait_for_fault": True,
            "start_subscribers": EDGES[0][2],
        },
    }
    for key, values in args.overrides.items():  # --set, on top of the runner's own
        overrides.setdefault(key, {}).update(values)
    print(
        f"run {name}: mode {args.mode}, {args.timing}, {duration:g} s simulated, "
        f"layout {args.layout}, executor {args.executor}, rt priority {args.rt_priority}, "
        f"cpu latency {args.cpu_latency}{'' if args.cpu_latency == 'off' else ' µs'}, "
        f"idle spin {args.idle_spin}, ROS_DOMAIN_ID={domain}, scenario {scenario}"
    )
    procs = node_processes(args.layout, scenario, overrides, env, results / "logs")
    if args.foxglove is not None:  # the live view, at normal priority (docs/playback.md)
        procs.append(
            NodeProcess(
                "ftc_recording",
                "foxglove_bridge",
                ros_args({"port": args.foxglove}),
                env={**env, runtime.RT_PRIORITY_ENV: "0"},
                log_path=results / "logs" / "foxglove_bridge.log",
            )
        )
        print(f"  live view: Foxglove WebSocket ws://127.0.0.1:{args.foxglove}")
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain)
    watcher = Watcher(ctx)
    spinners = idle_spin.IdleSpinners() if args.idle_spin == "on" else None
    try:
        if spinners:
            spinners.start()
            print(
                f"  idle spin: {spinners.count} SCHED_IDLE busy loops "
                f"(cpuidle driver: {idle_spin.cpuidle_driver()})"
            )
        for p in procs:
            p.start()
        # 1. wait until every edge of the graph is matched (and nobody died)
        t_start = time.monotonic()
        deadline = t_start + args.timeout
        while missing := watcher.missing_edges():
            if not all(p.alive() for p in procs):
                return fail(procs, "a node exited during start-up")
            if time.monotonic() > deadline:
                return fail(
                    procs, f"graph not connected after {args.timeout:g} s: {'; '.join(missing)}"
                )
            watcher.spin(0.05)
        print(
            f"  graph connected: {len(procs)} process{'es' if len(procs) > 1 else ''}, "
            f"{time.monotonic() - t_start:.1f} s after their start"
        )
        # 2. the fault, by the injector's services, as a user would
        if args.fault_onset != "none":
            from fault_injector import cli

            inj = load_node_parameters(scenario, "fault_injector")
            onset = (
                args.fault_onset
                if args.fault_onset is not None
                else str(inj.get("fault.onset", 10.0))
            )
            argv = fault_argv(inj, onset)
            fault_args = cli.parse_args(argv)
            print(f"  inject_fault {' '.join(argv)}: ", end="")
            if cli.run(fault_args, watcher.node) != 0:
                return fail(procs, "the injector refused the scenario's fault")
        # 3. go
        answer = watcher.trigger("/puma_sim/start")
        if not answer.success:
            return fail(procs, f"plant did not start: {answer.message}")
        progress = Progress(duration)
        while watcher.sim_time < duration - 1e-9:
            if not all(p.alive() for p in procs):
                progress.done()
                return fail(procs, "a node exited during the run")
            watcher.spin(0.1)
            progress.update(watcher.sim_time)
        progress.done()
        # 4. the plant holds at the end: wait until the last step has gone round the graph
        # and into the bag, stop the nodes, then the recorder (in the container, the one
        # process: the recorder closes the bag as it stops).
        watcher.wait_quiet(procs[0])
        wall = time.monotonic() - progress.t0
        ticks = round(watcher.sim_time * float(plant_cfg.get("rate") or 1000.0)) + 1
        if short := watcher.unrecorded(ticks, args.timing):
            return fail(
                procs,
                f"the recorder missed messages: {', '.join(short)}; see {procs[0].log_path}",
                show_logs=True,
            )
        cpu = ", ".join(
            f"{p.executable} {c:.1f}" for p in procs if (c := p.cpu_seconds()) is not None
        )
        print(f"  CPU time per process since start-up (s), over {wall:.1f} s of run: {cpu}")
        for p in procs[1:]:
            code = p.stop()
            if code not in (0, None):
                print(f"  warning: {p.name} exited with {code} (see {p.log_path})")
        watcher.wait_quiet(procs[0])
        code = procs[0].stop()
        if code != 0:
            return fail(procs, f"{procs[0].name}, the recorder's process, exited with {code}")
    finally:
        for p in procs:
            p.stop()
        if spinners:
            spinners.stop()
        watcher.node.destroy_node()
        ctx.try_shutdown()
    print(f"  bag: {bag} ({watcher.recorded[-1]} messages)")
    print(f"  logs: {results / 'logs'}")
    if args.no_analysis:
        return 0
    from ftc_analysis import analyze

    return analyze.main(
        [str(bag), "--out", str(results), "--mode", args.mode, "--scenario", str(scenario)]
    )


def main(argv=None):
    try:
        return run(parse_args(argv))
    except RuntimeError as err:  # a node or service that stopped answering
        print(f"run_scenario: {err}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("\nrun_scenario: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
