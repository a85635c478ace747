"""What a run says when it ends: why it failed (a disk error's cause read from the logs,
the end of each exited node's log), the summary of a completed run (the bag's count, late
ticks and timer gaps, foreign publishers, refusals) and its exit code, and the analysis of
the bag; and the line it starts with."""

from __future__ import annotations

import re
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from ftc_bringup.graph import QUIET
from ftc_bringup.watcher import foreign_summary, refusal_summary
from ftc_common.exit_codes import (
    EXIT_DISK,
    EXIT_FAILED,
    EXIT_OK,
    EXIT_REFUSED,
    EXIT_STALLED,
    EXIT_TIMER_GAP,
)

if TYPE_CHECKING:
    from ftc_bringup.phases import GraphRun, RunError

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


def header(graph: GraphRun) -> str:
    """The line a run starts with: what runs, how, on which domain, from which scenario."""
    a = graph.args
    return (
        f"run {graph.name}: mode {a.mode}, {a.timing}, plant {plant_name(graph.params)}, "
        f"{graph.duration:g} s simulated, "
        f"layout {a.layout}, executor {a.executor}, rt priority {a.rt_priority}, "
        f"cpu latency {a.cpu_latency}{'' if a.cpu_latency == 'off' else ' µs'}, "
        f"idle spin {a.idle_spin}, ROS_DOMAIN_ID={graph.domain}, "
        f"scenario {graph.scenario_in}"
        + (f", live view ws://127.0.0.1:{a.foxglove}" if a.foxglove is not None else "")
    )


def plant_name(params: dict) -> str:
    """The plant's physics, and its model error where it has one (``builtin, model error
    typical seed 3``)."""
    p = params.get("puma_sim", {}).get("ros__parameters", {})
    name = str(p.get("plant", "builtin"))
    if p.get("model_error", "ideal") != "ideal":
        name += f", model error {p['model_error']} seed {p.get('model_error_seed', 0)}"
    return name


def read_bag_counts(bag: Path) -> dict:
    """{topic: message count} of the bag's metadata.yaml, {} if it has none (yet)."""
    from ftc_recording.bag import read_metadata

    try:
        info = read_metadata(bag)
        return {
            t["topic_metadata"]["name"]: t["message_count"]
            for t in info["topics_with_message_count"]
        }
    except (OSError, KeyError, TypeError, ValueError):
        return {}


def explain_failure(graph: GraphRun, err: RunError) -> int:
    """Print why the run failed (the cause of a disk error from the logs) and the end of
    the log of every node that exited (of every node with ``show_logs``); the exit code."""
    code, message = err.code, str(err)
    if code == EXIT_FAILED:
        for p in graph.procs:
            if cause := disk_error(p.output()):
                code = EXIT_DISK
                message = f"the bag could not be written: {cause} (in {p.log_path})"
                break
    print(f"run_scenario: {message}", file=sys.stderr)
    if code in (EXIT_FAILED, EXIT_STALLED):
        for p in graph.procs:
            if p.proc is None or (p.proc.poll() is None and not err.show_logs):
                continue
            tail = "\n    ".join(p.output().strip().splitlines()[-8:])
            done = p.proc.poll() is not None
            state = f"exited with {p.proc.returncode}" if done else f"log {p.log_path}"
            print(f"  {p.name} ({state}):\n    {tail}", file=sys.stderr)
    if graph.bag.exists() and graph.started:
        print(f"  bag (incomplete): {graph.bag}", file=sys.stderr)
    return code


def summarise(graph: GraphRun) -> int:
    """The bag's message count (as ``bag_tools info`` counts it), the late ticks and
    timer gaps of a real-time run, the foreign publishers and the refusals; EXIT_REFUSED
    if a node refused input or a foreign publisher was seen (unless --tolerate-refusals),
    else EXIT_TIMER_GAP if the plant's timer had gaps (unless --tolerate-timer-gaps),
    else EXIT_OK."""
    w = graph.watcher
    total = sum(graph.bag_counts.values())
    data = sum(n for t, n in graph.bag_counts.items() if t not in QUIET)
    print(
        f"  bag: {graph.bag} ({total} messages: {data} on the graph's topics, "
        f"{total - data} on {', '.join(QUIET)})"
    )
    print(f"  logs: {graph.logs}; scenario as run: {graph.scenario}")
    if graph.args.timing == "realtime" and "late_ticks" in w.plant:
        ticks = round(w.sim_time * graph.rate)
        late = int(w.plant["late_ticks"])
        share = f" ({100 * late / ticks:.3f} %)" if ticks else ""
        p99 = w.plant.get("command_latency_us_p99")
        print(
            f"  late ticks: {late} of {ticks}{share} (the torque of the previous tick not "
            "there at the next)" + (f"; command latency p99 {float(p99):.0f} µs" if p99 else "")
        )
    if graph.args.timing == "realtime" and w.timer_gaps:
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
    if (lines or foreign) and not graph.args.tolerate_refusals:
        what = "nodes refused input" if lines else "foreign publishers on the graph's topics"
        print(
            f"run_scenario: {what} (exit {EXIT_REFUSED}; --tolerate-refusals to accept)",
            file=sys.stderr,
        )
        code = EXIT_REFUSED
    elif graph.args.timing == "realtime" and w.timer_gaps and not graph.args.tolerate_timer_gaps:
        print(
            "run_scenario: the plant's timer had gaps: the graph did not run in real time "
            f"(exit {EXIT_TIMER_GAP}; --tolerate-timer-gaps to accept)",
            file=sys.stderr,
        )
        code = EXIT_TIMER_GAP
    return code


def analyse_bag(graph: GraphRun) -> int:
    """The analysis of the run's bag into its results folder (ftc_analysis.analyze)."""
    from ftc_analysis import analyze

    return analyze.main(
        [
            str(graph.bag),
            "--out",
            str(graph.results),
            "--mode",
            graph.args.mode,
            "--scenario",
            str(graph.scenario),
        ]
    )
