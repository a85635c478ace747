"""soak: the full graph for a long real-time run; recorder losses, memory, diagnosis drift.

    python scripts/soak.py                       # 10 min wall, real time, 1 kHz
    python scripts/soak.py --minutes 2 --rate 500 --out results/soak

Not part of the default test run (it takes --minutes).  Starts the graph as ``run_scenario``
does (same executables and layout, by default one graph_container hosting the recorder, same
scenario file, fault by the injector's services, its own free ROS domain), lets the plant
tick on the wall clock until the time is up, then stops it (plant first, recorder last) and
checks, printing each figure:

* recorder losses: every /joint_states tick the plant published is in the bag (stamps
  0..K without a gap, K >= the newest tick this script saw), every other stamped fixed-rate
  topic holds every tick from 0 to its newest, and every unstamped one as many messages as
  /joint_states less the ticks in flight when the plant stopped;
* memory: RSS of each process (and of the recorder's writer process) sampled every
  --sample s; growth between the first minute after --warmup and the last minute must stay
  under --max-growth-mb;
* diagnosis: the paper's fault (joints 2 and 3, from --onset) is flagged on exactly joints 2
  and 3 in the first and in the last --window s of the run, and the RMS error of the fault
  estimate against phi = [0, 6, 4 sin t] at the end is no worse than twice the start's
  (+ 0.2 rad/s^2).

Also reported, not checked: the plant's late ticks and command latency (its /diagnostics),
and the simulated time reached (a real-time timer that falls behind skips periods).

Exit 0 when every check passes, 1 otherwise; the figures also go to <out>/soak.json.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import struct
import sys
import time
from pathlib import Path

import yaml
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from sensor_msgs.msg import JointState

from ftc_bringup import run_scenario as rs
from ftc_bringup.graph import LAYOUTS
from ftc_bringup.phases import GraphRun, RunError
from ftc_bringup.processes import pids_with
from ftc_common.exit_codes import EXIT_FAILED, EXIT_OK, EXIT_USAGE
from ftc_ros import messages, runtime, topics

#: Fixed-rate topics: stamped (JointState, checked tick by tick) and unstamped (counted).
STAMPED = (
    topics.JOINT_STATES,
    topics.GROUND_TRUTH,
    topics.TORQUE,
    topics.REFERENCE,
    topics.VELOCITY_ESTIMATE,
)
UNSTAMPED = (topics.CLOCK, topics.FAULT, topics.UNCERTAINTY_ESTIMATE, topics.FAULT_ESTIMATE)
#: Ticks that may still be between nodes when the plant is stopped.
IN_FLIGHT = 2
#: Name of the recorder's writer process in the RSS figures.
WRITER = "bag_writer"


def parse_args(argv=None):
    ap = argparse.ArgumentParser(prog="soak", description=__doc__.split("\n\n")[0])
    ap.add_argument("--minutes", type=float, default=10.0, help="wall minutes (default 10)")
    ap.add_argument("--rate", type=float, default=1000.0, help="graph rate, Hz (default 1000)")
    ap.add_argument("--timing", choices=("realtime", "lockstep"), default="realtime")
    ap.add_argument("--onset", type=float, default=10.0, help="fault onset, s simulated")
    ap.add_argument("--sample", type=float, default=5.0, help="RSS sampling period, s")
    ap.add_argument("--warmup", type=float, default=60.0, help="s before the RSS baseline")
    ap.add_argument("--window", type=float, default=30.0, help="diagnosis windows, s simulated")
    ap.add_argument("--max-growth-mb", type=float, default=10.0)
    ap.add_argument(
        "--rt-priority",
        type=int,
        default=None,
        choices=range(100),
        metavar="0-99",
        help="as run_scenario --rt-priority (default: 50 in real time, else 0)",
    )
    ap.add_argument(
        "--cpu-latency",
        default=None,
        metavar="US|off",
        help="as run_scenario --cpu-latency (default: 0 in real time, else off)",
    )
    ap.add_argument(
        "--idle-spin",
        choices=("auto", "on", "off"),
        default="auto",
        help="as run_scenario --idle-spin (default %(default)s)",
    )
    ap.add_argument("--out", type=Path, default=Path("results/soak"))
    ap.add_argument(
        "--layout",
        choices=LAYOUTS,
        default="container",
        help="process layout, as run_scenario --layout (default %(default)s)",
    )
    ap.add_argument(
        "--executor",
        choices=runtime.EXECUTORS,
        default=os.environ.get("FTC_EXECUTOR", "events"),
        help="rclpy executor of every node (default: $FTC_EXECUTOR, else events)",
    )
    args = ap.parse_args(argv)
    for name in ("minutes", "rate", "sample", "window"):
        v = getattr(args, name)
        if not (v > 0 and math.isfinite(v)):
            ap.error(f"--{name} must be a finite number > 0, got {v!r}")
    return args


def rss_mb(pid: int) -> float:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return math.nan


class Counter:
    """This script's own view of the graph: the newest tick, observer and controller reports.

    ``/joint_states`` is taken raw and only its stamp decoded: a full subscription to every
    fixed-rate topic here would cost the graph the CPU it needs to hold its rate.
    """

    def __init__(self, node):
        self.max_ns = -1
        self.observer = []  # (t, flagged joints, fault estimates)
        self.controller = {}  # newest controller key/values
        self.plant = {}  # newest plant key/values (late ticks, command latency)
        node.create_subscription(
            JointState, topics.JOINT_STATES, self.on_joint_states, topics.DATA_QOS, raw=True
        )
        node.create_subscription(
            DiagnosticArray, topics.DIAGNOSTICS, self.on_diag, topics.DATA_QOS
        )

    def on_joint_states(self, data: bytes):
        self.max_ns = max(self.max_ns, cdr_stamp_ns(data))

    def on_diag(self, msg):
        joints = {s.name: s for s in msg.status if s.name.startswith("ftc_observers: joint_")}
        if len(joints) == 3:
            # level is a byte (b'\x02'), not an int: compare with the constant.
            flagged = [
                i
                for i in (1, 2, 3)
                if joints[f"ftc_observers: joint_{i} fault"].level == DiagnosticStatus.ERROR
            ]
            est = [
                float(
                    {kv.key: kv.value for kv in joints[f"ftc_observers: joint_{i} fault"].values}[
                        "fault_estimate"
                    ]
                )
                for i in (1, 2, 3)
            ]
            self.observer.append((messages.stamp_ns(msg.header.stamp) * 1e-9, flagged, est))
        for s in msg.status:
            if s.name == "ftc_controller: controller":
                self.controller = {kv.key: kv.value for kv in s.values}
            elif s.name == "puma_sim: plant":
                self.plant = {kv.key: kv.value for kv in s.values}


def cdr_stamp_ns(data: bytes) -> int:
    """Header stamp (ns) of a serialized JointState: its first field, after the CDR header."""
    sec, nsec = struct.unpack_from("<iI", data, 4)
    return sec * 1_000_000_000 + nsec


def bag_stamps(bag: Path, topic: str) -> list:
    """Header stamps (ns) of a JointState topic, read straight from the CDR bytes."""
    from mcap.reader import make_reader

    (mcap_file,) = bag.glob("*.mcap")
    out = []
    with open(mcap_file, "rb") as f:
        for _, _, m in make_reader(f).iter_messages(topics=[topic]):
            out.append(cdr_stamp_ns(m.data))
    return out


def diagnosis_window(samples, t0, t1):
    """(flagged joints at the window's end, RMS error of the fault estimate vs phi) on [t0, t1]."""
    win = [s for s in samples if t0 <= s[0] <= t1]
    if not win:
        return None, math.nan
    err = [(e[1] - 6.0) ** 2 + (e[2] - 4.0 * math.sin(t)) ** 2 + e[0] ** 2 for t, _, e in win]
    return win[-1][1], math.sqrt(sum(err) / (3 * len(err)))


def runner_args(args):
    """The runner's options for this soak (``run_scenario.parse_args``): the same defaults
    for what is not given, the rate on the plant and the observer."""
    argv = ["--timing", args.timing, "--layout", args.layout, "--executor", args.executor]
    argv += ["--idle-spin", args.idle_spin, "--fault-onset", repr(args.onset), "--name", "soak"]
    if args.rt_priority is not None:
        argv += ["--rt-priority", str(args.rt_priority)]
    if args.cpu_latency is not None:
        argv += ["--cpu-latency", args.cpu_latency]
    argv += ["--set", f"puma_sim.rate={args.rate!r}", f"ftc_observers.rate={args.rate!r}"]
    return rs.parse_args(argv)


def main(argv=None) -> int:
    args = parse_args(argv)
    out = args.out
    if out.exists() and any(out.iterdir()):
        print(f"soak: {out} exists and is not empty", file=sys.stderr)
        return EXIT_USAGE
    ra = runner_args(args)
    # The runner's phases (ftc_bringup.phases.GraphRun): the plant without a duration, stopped
    # when the time is up; the bag in <out>/bag, logs and the scenario as run in <out>.
    graph = GraphRun(ra, bag=out / "bag", results=out, duration=0.0)
    try:
        graph.prepare()
    except RunError as err:
        print(f"soak: {err}", file=sys.stderr)
        return err.code
    bag, procs = graph.bag, graph.procs
    print(
        f"soak: {args.minutes:g} min wall, {args.rate:g} Hz {args.timing}, "
        f"layout {ra.layout}, executor {ra.executor}, rt priority {ra.rt_priority}, "
        f"cpu latency {ra.cpu_latency}, idle spin {ra.idle_spin}, "
        f"ROS_DOMAIN_ID={graph.domain}, out {out}",
        flush=True,
    )
    rss = {p.executable: [] for p in procs}
    rss[WRITER] = []  # the recorder's writer process (ftc_recording.bag_pipe)
    died = []
    rec_code = None
    try:
        graph.start()
        counter = Counter(graph.watcher.node)
        graph.wait_connected(timeout=60.0)
        graph.inject()
        graph.go()
        t_start = time.monotonic()
        next_sample = t_start
        while (wall := time.monotonic() - t_start) < args.minutes * 60.0:
            if time.monotonic() >= next_sample:
                for p in procs:
                    rss[p.executable].append((wall, rss_mb(p.proc.pid)))
                for pid in pids_with("ftc_recording.bag_pipe", str(bag)):
                    rss[WRITER].append((wall, rss_mb(pid)))
                next_sample += args.sample
                if int(wall) % 60 < args.sample:
                    print(
                        f"  {wall:6.0f} s wall, t = {graph.watcher.sim_time:8.2f} s simulated, "
                        "RSS " + ", ".join(f"{k} {v[-1][1]:.0f}" for k, v in rss.items()) + " MB",
                        flush=True,
                    )
            died = [p.name for p in procs if not p.alive()]
            if died:
                print(f"soak: {died} died", file=sys.stderr)
                break
            graph.watcher.spin(0.05)
        sim_end = graph.watcher.sim_time
        try:
            rec_code = graph.stop(plant_first=True)
        except RunError as err:
            print(f"soak: {err}", file=sys.stderr)
            rec_code = EXIT_FAILED
    except RunError as err:
        return graph.failure(err)
    finally:
        graph.close()

    tick = round(1e9 / args.rate)
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    counts = {
        t["topic_metadata"]["name"]: t["message_count"] for t in meta["topics_with_message_count"]
    }
    stamps = bag_stamps(bag, topics.JOINT_STATES)
    expected = stamps[-1] // tick + 1 if stamps else 0
    gaps = expected - len(set(stamps))
    # Losses: a stamped topic must hold every tick from 0 to its newest; an unstamped one
    # (one message per tick) as many messages as /joint_states, less the ticks in flight
    # when the plant stopped.
    losses = {}
    for topic in STAMPED:
        got = {ns // tick for ns in bag_stamps(bag, topic)}
        losses[topic] = (max(got) + 1 - len(got)) if got else expected
    for topic in UNSTAMPED:
        losses[topic] = max(0, len(stamps) - IN_FLIGHT - counts.get(topic, 0))
    growth = {}
    for exe, samples in rss.items():
        base = [v for w, v in samples if args.warmup <= w < args.warmup + 60.0]
        last = [v for w, v in samples if w >= samples[-1][0] - 60.0]
        if base and last:
            growth[exe] = round(sorted(last)[len(last) // 2] - sorted(base)[len(base) // 2], 2)
    start_flags, start_rms = diagnosis_window(
        counter.observer, args.onset + 2.0, args.onset + 2.0 + args.window
    )
    end_flags, end_rms = diagnosis_window(counter.observer, sim_end - args.window, sim_end)
    result = {
        "wall_s": args.minutes * 60.0,
        "simulated_s": sim_end,
        "rate_hz": args.rate,
        "timing": args.timing,
        "recorder_exit": rec_code,
        "died": died,
        "bag_messages": meta["message_count"],
        "joint_states_ticks": len(stamps),
        "joint_states_gaps": gaps,
        "newest_tick_seen": counter.max_ns // tick,
        "in_bag": {t: counts.get(t, 0) for t in (*STAMPED, *UNSTAMPED)},
        "recorder_losses": losses,
        "rss_mb_first": {k: round(v[0][1], 1) for k, v in rss.items() if v},
        "rss_mb_last": {k: round(v[-1][1], 1) for k, v in rss.items() if v},
        "rss_growth_mb": growth,
        "controller": counter.controller,
        "plant": counter.plant,
        "late_ticks": (late := int(counter.plant.get("late_ticks", -1))),
        "late_share": late / max(1, round(sim_end * args.rate)),
        "diagnosis_start": {"flagged": start_flags, "rms_fault_error": start_rms},
        "diagnosis_end": {"flagged": end_flags, "rms_fault_error": end_rms},
    }
    # In the container the recorder stops with the plant (one SIGINT): the last ticks
    # published as it arrives may not have been taken yet.
    cut = IN_FLIGHT if args.layout == "container" else 0
    checks = {
        "no node died": not died and rec_code == 0,
        "recorder lost nothing": gaps == 0
        and not any(losses.values())
        and len(stamps)
        and stamps[-1] // tick >= counter.max_ns // tick - cut,
        "memory flat": bool(growth) and all(g < args.max_growth_mb for g in growth.values()),
        "diagnosis as at the start": start_flags == [2, 3]
        and end_flags == [2, 3]
        and end_rms <= 2.0 * start_rms + 0.2,
    }
    result["checks"] = checks
    (out / "soak.json").write_text(json.dumps(result, indent=2, default=str))
    print(json.dumps(result, indent=2, default=str))
    for name, ok in checks.items():
        print(f"  {'PASS' if ok else 'FAIL'}: {name}")
    return EXIT_OK if all(checks.values()) else EXIT_FAILED


if __name__ == "__main__":
    sys.exit(main())
