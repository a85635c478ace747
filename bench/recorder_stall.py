#!/usr/bin/env python3
"""A recorder that stops for a while: how many ticks the bag loses, per stall length.

What is measured: ``run_scenario`` (lockstep, one process per node, the runner's other
defaults, no fault) for ``--duration`` simulated seconds; at its first progress line after
t = 0 the recorder process is stopped (SIGSTOP) for S seconds, then continued (SIGCONT).
(In the runner's default layout the recorder shares the graph's process, which a SIGSTOP
would stop as a whole.)  From the bag: the
ticks missing on each stamped topic (first and last missing tick), and the runner's exit
code (it fails when the bag misses a tick of a per-tick topic).

Why: the publishers keep the last ``topics.DATA_QOS.depth`` samples of each topic for a
subscriber that has not acknowledged them; a stall longer than that many ticks loses the
oldest.  ``test_reliability_graph`` checks the 0.5 s case on every test run.

Memory: one more run (``--rss-stalls``, 40 s simulated) stops the recorder that many times
for 1.2 s, 3 s apart, and reads its RSS (/proc) before the first stall, 3 s after each, and
three times more without a stall: the recorder's queues grow to their high-water mark and
stay there (bounded), or keep growing.

    python bench/recorder_stall.py                       # stalls of 0.5, 1.5, 2.5 and 4 s
    python bench/recorder_stall.py --stalls 1 --duration 5
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from graph_lockstep import STAMPED, read_bag, scratch_as_placeholder  # noqa: E402

from ftc_bringup.graph import PER_TICK  # noqa: E402
from ftc_bringup.processes import pids_with  # noqa: E402

from benchinfo import machine_info, write_results  # noqa: E402

TICK_NS = 1_000_000


def rss_mb(pid: int) -> float:
    status = Path(f"/proc/{pid}/status").read_text()
    return int(status.split("VmRSS:")[1].split()[0]) / 1024


def start(duration: float, base: Path):
    """The runner, once its first progress line after t = 0 is out: (process, its output
    so far, the recorder's PID, the bag)."""
    bag = base / "bags" / "stall"
    cmd = [
        sys.executable,
        "-m",
        "ftc_bringup.run_scenario",
        "--duration",
        repr(duration),
        "--name",
        "stall",
        "--bags",
        str(base / "bags"),
        "--results",
        str(base / "results"),
        "--no-analysis",
        "--fault-onset",
        "none",
        "--layout",
        "processes",
    ]
    env = {**os.environ, "PYTHONUNBUFFERED": "1", "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    env.pop("ROS_DOMAIN_ID", None)  # the runner picks a free one
    run = subprocess.Popen(
        cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
    )
    lines = []
    for line in run.stdout:  # progress: one line per 10 % of the run
        lines.append(line)
        if line.strip().startswith("t =") and not line.strip().startswith("t =   0.00"):
            break
    (recorder,) = pids_with("lib/ftc_recording/recorder", str(base / "results"))
    return run, lines, recorder, bag


def stall(pid: int, seconds: float) -> None:
    os.kill(pid, signal.SIGSTOP)
    try:
        time.sleep(seconds)  # the stall itself
    finally:
        os.kill(pid, signal.SIGCONT)


def one(stall_s: float, duration: float, base: Path) -> dict:
    run, lines, recorder, bag = start(duration, base)
    stall(recorder, stall_s)
    lines += run.stdout.readlines()
    code = run.wait(timeout=600)
    read = read_bag(bag, TICK_NS)
    stamps = read["stamps"]
    ticks = round(duration * 1e9 / TICK_NS) + 1
    missing = {}
    for topic in STAMPED:
        gone = sorted(set(range(ticks)) - stamps[topic])
        missing[topic] = {
            "count": len(gone),
            "first": gone[0] if gone else None,
            "last": gone[-1] if gone else None,
        }
    complaint = next((ln.strip() for ln in lines if ln.startswith("run_scenario:")), "")
    return {
        "stall_s": stall_s,
        "duration_s": duration,
        "runner_exit": code,
        "runner_says": scratch_as_placeholder(complaint),
        "missing_per_stamped_topic": missing,
        # Every per-tick topic, stamped or not (/clock, the Float64MultiArray ones): the
        # ticks its count is short of.
        "short_per_topic": {t: ticks - read["counts"].get(t, 0) for t in PER_TICK["lockstep"]},
    }


def rss_after_stalls(stalls: int, base: Path) -> dict:
    run, _, recorder, _ = start(40.0, base)
    series = [("before", rss_mb(recorder))]
    try:
        for i in range(stalls):
            stall(recorder, 1.2)
            time.sleep(3.0)  # spacing: let it catch up
            series.append((f"after stall {i + 1}", rss_mb(recorder)))
        for _ in range(3):
            time.sleep(2.0)
            series.append(("no stall", rss_mb(recorder)))
    finally:
        run.send_signal(signal.SIGINT)  # the runner stops its nodes
        try:
            run.wait(timeout=60)
        except subprocess.TimeoutExpired:
            run.kill()
            subprocess.run(["pkill", "-f", str(base)], check=False)
            run.wait()
    return {"stall_s": 1.2, "recorder_rss_mb": [(k, round(v, 1)) for k, v in series]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--stalls",
        type=float,
        nargs="+",
        default=[0.5, 1.5, 2.5, 4.0],
        help="stall lengths, s (default 0.5 1.5 2.5 4)",
    )
    ap.add_argument("--duration", type=float, default=8.0, help="simulated s per run")
    ap.add_argument(
        "--rss-stalls",
        type=int,
        default=3,
        help="stalls of the memory run (default 3; 0 = no memory run)",
    )
    ap.add_argument(
        "--out", type=Path, help="JSON output (default bench/results/recorder_stall.json)"
    )
    args = ap.parse_args(argv)
    machine = machine_info()
    rows = []
    for s in args.stalls:
        with tempfile.TemporaryDirectory(prefix="bench_stall_") as tmp:
            rows.append(one(s, args.duration, Path(tmp)))
        r = rows[-1]
        js = r["missing_per_stamped_topic"]["/joint_states"]
        worst = max(r["short_per_topic"].values())
        where = f" (ticks {js['first']}..{js['last']})" if js["count"] else ""
        print(
            f"recorder stopped {s:g} s: /joint_states {js['count']} ticks missing{where}, "
            f"worst per-tick topic {worst}; runner exit {r['runner_exit']}"
            + (f": {r['runner_says'][:160]}" if r["runner_says"] else ""),
            flush=True,
        )
    memory = None
    if args.rss_stalls:
        with tempfile.TemporaryDirectory(prefix="bench_stall_") as tmp:
            memory = rss_after_stalls(args.rss_stalls, Path(tmp))
        print(
            "recorder RSS (MB) around stalls of 1.2 s: "
            + ", ".join(f"{k} {v}" for k, v in memory["recorder_rss_mb"])
        )
    path = write_results(
        "recorder_stall",
        {
            "command": "python bench/recorder_stall.py " + " ".join(argv or sys.argv[1:]),
            "results": rows,
            "memory": memory,
        },
        machine,
        args.out,
    )
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
