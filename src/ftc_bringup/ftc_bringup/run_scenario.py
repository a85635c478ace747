"""run_scenario: the paper's scenario over ROS 2, recorded to MCAP, then analysed.

A run is seven phases (:class:`ftc_bringup.phases.GraphRun`, one method each, which
``scripts/soak.py`` reuses): **prepare** (the scenario file and the ``--set`` overrides
validated in full and written, typed, to ``results/<run>/scenario.yaml``, the one parameter
file every node is given; the run's own ROS domain), **start**, **wait for matching**,
**inject**, **run** (until the duration, watching for a graph that stops making progress),
**stop**, then **analyse**.

Starts the recorder and the graph's five nodes (fault injector, observer, controller, state
publisher, plant) -- by default all six in one ``graph_container`` process, with ``--layout
processes`` each in its own -- every executable resolved through the ament index as ``ros2
run`` does and given the scenario's parameter file; waits until the graph is connected
(polling the ROS graph); schedules the fault with the injector's services, as a user would
with ``inject_fault``;
starts the plant; shows progress; stops every process cleanly (the recorder last, once it
has written every message); and analyses the bag.  On a full ROS 2 install the same nodes
run the same way with ``ros2 run <pkg> <exe> --ros-args --params-file <scenario>``.

    python -m ftc_bringup.run_scenario --mode ftc            # the paper's Fig. 5 run
    python -m ftc_bringup.run_scenario --mode ctc_nn --timing realtime
    python -m ftc_bringup.run_scenario --layout processes --executor single

The runner's parts, a module each: this command line (the entry); the graph it starts and
checks (:mod:`~ftc_bringup.graph`); the run's ROS domain (:mod:`~ftc_bringup.domain`); the
scenario as run (:mod:`~ftc_bringup.scenario_files`); the runner's node and its stall rules
(:mod:`~ftc_bringup.watcher`); the phases (:mod:`~ftc_bringup.phases`); what a run says when
it ends (:mod:`~ftc_bringup.report`).  Exit codes: :mod:`ftc_common.exit_codes`.
"""

from __future__ import annotations

import argparse
import math
import os
import signal
import sys
from pathlib import Path

from ftc_bringup import idle_spin
from ftc_bringup.graph import LAYOUTS, NODE_NAMES
from ftc_bringup.phases import GraphRun, RunError, interrupt, interrupted
from ftc_common import parameters
from ftc_common.exit_codes import EXIT_FAILED, EXIT_INTERRUPTED, EXIT_OK
from ftc_ros import runtime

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
        args.overrides = parameters.parse_sets(args.set, NODE_NAMES)
    except ValueError as err:
        ap.error(str(err))
    if args.domain_id is not None and not 0 <= args.domain_id <= 232:
        ap.error("--domain-id must be in 0..232")
    return args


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
            code = EXIT_INTERRUPTED if interrupted else graph.failure(err)
        except KeyboardInterrupt:
            code = EXIT_INTERRUPTED
        except RuntimeError:
            # A KeyboardInterrupt raised inside an rclpy (pybind11) call surfaces as
            # "Unable to convert call argument ...": after a signal it is the interrupt.
            if not interrupted:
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
    signal.signal(signal.SIGTERM, interrupt)
    signal.signal(signal.SIGINT, interrupt)
    try:
        return run(parse_args(argv))
    except RuntimeError as err:  # a node or service that stopped answering
        if interrupted:  # the interrupt, surfacing from inside an rclpy call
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
