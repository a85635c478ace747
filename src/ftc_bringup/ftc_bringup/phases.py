"""The phases of a run of the graph (:class:`GraphRun`, one method each): prepare, start,
wait for matching, inject, go and run, stop, close; then the report and the analysis.

Every phase raises :class:`RunError` (a one-line message and the exit code,
:mod:`ftc_common.exit_codes`) when the run cannot go on.  ``run_scenario`` calls them in
order; ``scripts/soak.py`` reuses them for a plant without a duration.
"""

from __future__ import annotations

import math
import shutil
import signal
import time
from datetime import datetime
from pathlib import Path

import rclpy

from ftc_bringup import idle_spin
from ftc_bringup.domain import reserve_domain
from ftc_bringup.graph import node_processes
from ftc_bringup.processes import NodeProcess, ros_args, share_path
from ftc_bringup.report import analyse_bag, explain_failure, header, read_bag_counts, summarise
from ftc_bringup.scenario_files import design_for, fault_argv, resolve_scenario, runner_overrides
from ftc_bringup.watcher import Progress, Watcher, foreign_summary
from ftc_common.exit_codes import EXIT_DISK, EXIT_FAILED, EXIT_REFUSED, EXIT_STALLED, EXIT_USAGE
from ftc_ros import runtime, topics


class RunError(Exception):
    """A run that cannot go on: the one-line message and the runner's exit code."""

    def __init__(self, message: str, code: int = EXIT_FAILED, show_logs: bool = False):
        super().__init__(message)
        self.code, self.show_logs = code, show_logs


#: Wall time (s) from a node's word that it no longer trusts an input to the run's stop.
UNTRUSTED_GRACE_S = 1.0

#: The signal that interrupted the run (SIGINT or SIGTERM), if any.
interrupted: list = []


def interrupt(signum, frame):
    """Ctrl-C or SIGTERM: remembered (the nodes, in the same process group, may exit before
    the runner notices the signal: that is no failure of theirs), then KeyboardInterrupt."""
    interrupted.append(signum)
    raise KeyboardInterrupt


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
    def design_for(self, plant_cfg: dict) -> dict:
        """The observers' design for ``plant_cfg`` (:func:`scenario_files.design_for`)."""
        return design_for(self.args, self.scenario_in, plant_cfg)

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
            overrides = runner_overrides(a, self.bag, float(duration))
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
        """The line the run starts with (:func:`ftc_bringup.report.header`)."""
        return header(self)

    # -- phase 2
    def start(self) -> None:
        """The runner's own node on the run's domain, the idle spinners, every process."""
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, domain_id=self.domain)
        self.watcher = Watcher(self.ctx)
        if signal.getsignal(signal.SIGTERM) is interrupt:
            # rclpy.init installs a SIGINT handler of its own (to wake executors); main()'s
            # takes SIGINT back (the runner's node spins with timeouts).
            signal.signal(signal.SIGINT, interrupt)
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
        if why := self.watcher.stalled(self.args.stall_timeout, self.procs):
            raise RunError(why, EXIT_STALLED)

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
        self.bag_counts = read_bag_counts(self.bag)

    def failure(self, err: RunError) -> int:
        """Why the run failed, printed; the exit code (:func:`report.explain_failure`)."""
        return explain_failure(self, err)

    # -- after the run
    def report(self) -> int:
        """The summary of a completed run; its exit code (:func:`ftc_bringup.report.summarise`)."""
        return summarise(self)

    def analyse(self) -> int:
        """The analysis of the bag (:func:`ftc_bringup.report.analyse_bag`)."""
        return analyse_bag(self)
