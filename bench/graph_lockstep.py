#!/usr/bin/env python3
"""Lockstep rate of the full graph with its recorder, read back from the bag it wrote.

What is measured: one run of the graph runner, exactly as a user starts it::

    python -m ftc_bringup.run_scenario --mode ftc --duration 5 --no-analysis ...
        [--layout container|processes] [--executor events|single]

(the recorder and the four graph nodes, in one graph_container or one process each,
resolved through the ament index), then the bag it recorded is read with ``mcap``:

* lockstep ticks/s: ``/joint_states`` messages per second of recorder receive time
  (log_time), over the whole run and as the median of 1000-tick blocks (start-up and
  shutdown excluded by construction), and its ratio to the transport floor's 3-hop
  ceilings, SingleThreadedExecutor and EventsExecutor, measured by this run just before
  the graph (``bench/transport_floor.py``, three repeats interleaved: one repeat's ceiling
  varied 4,200-8,200 ticks/s from run to run; ``--no-floor``: the stored
  bench/results/transport_floor.json instead, if present);
* recorder losses: per stamped topic, the stamps 0..N missing from the bag; per
  unstamped topic, the count against ``/joint_states``;
* CPU time of each process (the runner's figure) and each node's callback time per tick
  (the nodes' own ``/diagnostics``);
* bag size per simulated second, the bag's compression setting, and what whole-file
  zstd (level 3) would make of it (an upper bound for MCAP chunk compression).

Why: the ring ceiling of transport_floor.py says what three bare hops allow; this says how
much of it the real graph (computation, the processes on the machine's cores, recording)
achieves.  The run's wall time also covers discovery and shutdown, so it is not used.

    python bench/graph_lockstep.py                   # 5 s simulated, ftc, the runner's defaults
    python bench/graph_lockstep.py --duration 20 --mode ctc_nn --layout processes
    python bench/graph_lockstep.py --compression zstd
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from benchinfo import RESULTS, machine_info, median, write_results  # noqa: E402

STAMPED = (
    "/joint_states",
    "/puma_sim/ground_truth",
    "/ftc_observers/velocity",
    "/ftc_controller/torque",
    "/ftc_controller/reference",
)
UNSTAMPED = ("/fault_injector/fault", "/ftc_observers/uncertainty", "/ftc_observers/fault")


def read_bag(bag: Path, tick_ns: int) -> dict:
    from rosbags.typesys import Stores, get_typestore

    from ftc_recording.bag import mcap_messages

    ts = get_typestore(Stores.ROS2_JAZZY)
    counts, stamps, js_log, diag = {}, {t: set() for t in STAMPED}, [], {}
    plant_late = []  # (simulated s, the plant's late-tick count so far, receive time ns)
    for f in sorted(bag.glob("*.mcap")):
        for schema, channel, msg in mcap_messages(f):
            topic = channel.topic
            counts[topic] = counts.get(topic, 0) + 1
            if topic in stamps:
                m = ts.deserialize_cdr(msg.data, schema.name)
                stamps[topic].add((m.header.stamp.sec * 10**9 + m.header.stamp.nanosec) // tick_ns)
            if topic == "/joint_states":
                js_log.append(msg.log_time)
            elif topic == "/diagnostics":  # the newest report of each status name
                for st in ts.deserialize_cdr(msg.data, schema.name).status:
                    diag[st.name] = {kv.key: kv.value for kv in st.values}
                    if st.name == "puma_sim: plant":
                        plant_late.append(
                            (
                                float(diag[st.name]["time_s"]),
                                int(diag[st.name]["late_ticks"]),
                                msg.log_time,
                            )
                        )
    js_log.sort()
    return {
        "counts": counts,
        "stamps": stamps,
        "js_log_ns": js_log,
        "diagnostics": diag,
        "plant_late": sorted(plant_late),
    }


#: Status names of the nodes' own reports on /diagnostics.
NODE_STATUS = {
    "plant": "puma_sim: plant",
    "observer": "ftc_observers: observer",
    "controller": "ftc_controller: controller",
    "injector": "fault_injector: fault",
}


def callback_times(diagnostics: dict) -> dict:
    """Per node: mean callback time per tick and longest callback (µs), from /diagnostics."""
    out = {}
    for node, name in NODE_STATUS.items():
        values = diagnostics.get(name, {})
        if "callback_us_per_tick" in values:
            out[node] = {
                "per_tick_us": float(values["callback_us_per_tick"]),
                "max_us": float(values["callback_us_max"]),
            }
    return out


def scratch_as_placeholder(command: str) -> str:
    """``command`` with the run's scratch directory (deleted after the run) written ``<tmp>``."""
    return re.sub(re.escape(tempfile.gettempdir()) + r"/bench_[^/\s]+", "<tmp>", command)


def finish(script: str, argv, cmd: list, fig: dict, machine: dict, out) -> None:
    """Print the per-node costs of a graph run and write its figures to the results file."""
    print_node_costs(fig)
    path = write_results(
        script,
        {
            "command": f"python bench/{script}.py " + " ".join(argv or sys.argv[1:]),
            "runner_command": scratch_as_placeholder(" ".join(cmd[1:])),
            "results": fig,
        },
        machine,
        out,
    )
    print(f"wrote {path}")


def print_node_costs(fig: dict) -> None:
    """The CPU time per process and the callback time per tick per node of a run."""
    print(f"CPU s per process over the run: {fig['cpu_s_per_process']}")
    print(
        "callback time per tick (µs, mean / longest): "
        + ", ".join(
            f"{n} {c['per_tick_us']:.0f} / {c['max_us']:.0f}"
            for n, c in fig["callback_time_per_node"].items()
        )
    )


def cpu_per_process(line: str) -> dict:
    """{process: CPU s} from the runner's 'CPU time per process' line."""
    tail = line.split(":", 1)[1] if ":" in line else ""
    items = (item.split() for item in tail.split(",") if item.strip())
    return {name: float(v) for name, v in items}


def run_graph(args, timing: str, base: Path) -> tuple:
    """Run the scenario with the runner; return (bag path, runner stdout, wall s)."""
    cmd = [
        sys.executable,
        "-m",
        "ftc_bringup.run_scenario",
        "--mode",
        args.mode,
        "--timing",
        timing,
        "--duration",
        repr(args.duration),
        "--no-analysis",
        "--bags",
        str(base / "bags"),
        "--results",
        str(base / "results"),
        "--name",
        "bench",
        "--domain-id",
        str(args.domain_id),
    ]
    if timing == "realtime":  # a gap of the plant's timer is a finding here, not a failure
        cmd.append("--tolerate-timer-gaps")
    if args.robot:
        cmd += ["--robot", args.robot]
    if args.layout:
        cmd += ["--layout", args.layout]
    if args.executor:
        cmd += ["--executor", args.executor]
    if args.rt_priority is not None:
        cmd += ["--rt-priority", str(args.rt_priority)]
    if args.cpu_latency is not None:
        cmd += ["--cpu-latency", args.cpu_latency]
    if args.idle_spin is not None:
        cmd += ["--idle-spin", args.idle_spin]
    sets = list(args.set) + (
        [f"recorder.compression={args.compression}"] if args.compression else []
    )
    if sets:
        cmd += ["--set", *sets]
    env = {**os.environ, "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    print("running: " + " ".join(cmd[1:]), flush=True)
    t0 = time.monotonic()
    run = subprocess.run(cmd, env=env, timeout=args.timeout, capture_output=True, text=True)
    wall = time.monotonic() - t0
    print("\n".join("  | " + ln for ln in run.stdout.strip().splitlines()[-4:]))
    if run.returncode != 0:
        print(run.stderr[-2000:], file=sys.stderr)
        raise SystemExit(1)
    return base / "bags" / "bench", run.stdout, wall, cmd


def runner_settings(stdout: str) -> dict:
    """Layout, executor, rt priority, CPU latency request and idle spin the runner used, from
    its first line ("... layout L, executor E, rt priority P, cpu latency C µs, idle spin S,
    ...")."""
    import re

    m = re.search(
        r"layout (\w+), executor (\w+), rt priority (\d+), cpu latency (\w+)"
        r"(?: µs)?, idle spin (\w+)",
        stdout,
    )
    return (
        {
            "layout": m.group(1),
            "executor": m.group(2),
            "rt_priority": int(m.group(3)),
            "cpu_latency_us": m.group(4),
            "idle_spin": m.group(5),
        }
        if m
        else {}
    )


def describe(settings: dict) -> str:
    return ", ".join(f"{k.replace('_', ' ')} {v}" for k, v in settings.items())


def add_graph_arguments(ap) -> None:
    ap.add_argument("--mode", choices=("ctc", "ctc_nn", "ftc"), default="ftc")
    ap.add_argument(
        "--domain-id",
        type=int,
        default=150 + os.getpid() % 80,
        help="ROS_DOMAIN_ID of the run (default 150 + pid %% 80)",
    )
    ap.add_argument("--timeout", type=float, default=900.0, help="kill the run after this many s")
    ap.add_argument(
        "--layout",
        choices=("processes", "container"),
        default=None,
        help="run_scenario --layout (default: the runner's)",
    )
    ap.add_argument(
        "--executor",
        choices=("single", "events"),
        default=None,
        help="run_scenario --executor (default: $FTC_EXECUTOR or the runner's)",
    )
    ap.add_argument(
        "--rt-priority",
        type=int,
        default=None,
        help="run_scenario --rt-priority (default: the runner's)",
    )
    ap.add_argument(
        "--cpu-latency",
        default=None,
        metavar="US|off",
        help="run_scenario --cpu-latency (default: the runner's)",
    )
    ap.add_argument(
        "--idle-spin",
        choices=("auto", "on", "off"),
        default=None,
        help="run_scenario --idle-spin (default: the runner's)",
    )
    ap.add_argument(
        "--compression",
        choices=("none", "zstd", "lz4"),
        default=None,
        help="recorder chunk compression (default: the scenario's, none)",
    )
    ap.add_argument(
        "--set",
        nargs="+",
        default=[],
        metavar="NODE.NAME=VALUE",
        help="run_scenario --set: node parameter overrides",
    )
    ap.add_argument(
        "--robot", default=None, help="run_scenario --robot: the arm's shipped scenario"
    )
    ap.add_argument("--keep", type=Path, help="keep the bag under this folder")
    ap.add_argument("--out", type=Path, help="JSON output (default bench/results/<script>.json)")


def measure_floor(out: Path, domain_id: int) -> dict | None:
    """The transport floor's results (per executor: RTT, ring ceilings), measured now by
    ``bench/transport_floor.py`` (its three repeats) on a domain of its own; None if it
    failed."""
    cmd = [
        sys.executable,
        str(Path(__file__).resolve().parent / "transport_floor.py"),
        "--domain-id",
        str((domain_id + 1) % 233),
        "--out",
        str(out),
    ]
    print("measuring the transport floor: " + " ".join(cmd[1:]), flush=True)
    run = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    if run.returncode != 0 or not out.exists():
        print(f"  transport floor failed (exit {run.returncode}): {run.stderr[-500:]}")
        return None
    return json.loads(out.read_text())["results"]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--duration", type=float, default=5.0, help="simulated s (default %(default)s)"
    )
    ap.add_argument(
        "--no-floor",
        dest="floor",
        action="store_false",
        help="take the 3-hop ceilings from bench/results/transport_floor.json instead of "
        "measuring them in this run",
    )
    add_graph_arguments(ap)
    args = ap.parse_args(argv)
    machine = machine_info()
    rate, tick_ns = 1000.0, 1_000_000
    with tempfile.TemporaryDirectory(prefix="bench_graph_") as tmp:
        ceilings, floor_source = None, None
        if args.floor:
            ceilings = measure_floor(Path(tmp) / "transport_floor.json", args.domain_id)
            floor_source = "measured in this run (bench/transport_floor.py)"
        bag, stdout, wall, cmd = run_graph(args, "lockstep", args.keep or Path(tmp))
        cpu_line = next((ln for ln in stdout.splitlines() if "CPU time per process" in ln), "")
        data = read_bag(bag, tick_ns)
        files = list(bag.glob("*.mcap"))
        size = sum(f.stat().st_size for f in files)
        meta = (bag / "metadata.yaml").read_text()
        compression = [ln.strip() for ln in meta.splitlines() if "compression" in ln and ":" in ln]
        import zstandard

        zsize = sum(len(zstandard.ZstdCompressor(level=3).compress(f.read_bytes())) for f in files)

    n_ticks = int(round(args.duration * rate))
    log = data["js_log_ns"]
    overall = (len(log) - 1) / ((log[-1] - log[0]) * 1e-9)
    blocks = [1000 / ((log[i + 1000] - log[i]) * 1e-9) for i in range(0, len(log) - 1000, 1000)]
    losses = {t: n_ticks + 1 - len(s) if s else None for t, s in data["stamps"].items()}
    span = {t: (min(s), max(s)) if s else None for t, s in data["stamps"].items()}
    unstamped = {t: data["counts"].get(t, 0) for t in UNSTAMPED}
    floor = floor_events = None
    tf = RESULTS / "transport_floor.json"
    if ceilings is None and tf.exists():
        ceilings = json.loads(tf.read_text())["results"]
        floor_source = "stored: bench/results/transport_floor.json"
    if ceilings:
        if "single" in ceilings:
            floor = ceilings["single"]["ring_ceiling_ticks_per_s"]["3"]
        if "events" in ceilings:
            floor_events = ceilings["events"]["ring_ceiling_ticks_per_s"]["3"]
    fig = {
        "lockstep_ticks_per_s_overall": overall,
        "lockstep_ticks_per_s_median_1000_tick_blocks": median(blocks),
        "blocks_ticks_per_s": blocks,
        "ratio_to_floor_3hop_single": (median(blocks) / floor) if floor else None,
        "floor_3hop_single_ticks_per_s": floor,
        "ratio_to_floor_3hop_events": (median(blocks) / floor_events) if floor_events else None,
        "floor_3hop_events_ticks_per_s": floor_events,
        "floor_source": floor_source,
        "stamped_topics_missing_stamps": losses,
        "stamp_span_ticks": span,
        "unstamped_topic_counts": unstamped,
        "joint_states_count": len(log),
        "all_counts": data["counts"],
        "bag_bytes": size,
        "bag_bytes_per_sim_s": size / args.duration,
        "bag_compression_settings": compression,
        "zstd3_whole_file_bytes": zsize,
        "zstd3_ratio": size / zsize,
        "run_wall_s": wall,
        "sim_s": args.duration,
        "mode": args.mode,
        "runner_settings": runner_settings(stdout),
        "cpu_s_per_process": cpu_per_process(cpu_line),
        "callback_time_per_node": callback_times(data["diagnostics"]),
    }
    print(
        f"lockstep ticks/s (recorder log time of /joint_states): overall {overall:.0f}, "
        f"median of 1000-tick blocks {median(blocks):.0f} (blocks: "
        + ", ".join(f"{b:.0f}" for b in blocks)
        + ")"
    )
    if floor or floor_events:
        print(f"  3-hop transport ceilings: {floor_source}")
    if floor:
        print(
            f"  ratio to the 3-hop transport ceiling (single, {floor:.0f}/s): "
            f"{median(blocks) / floor:.3f}"
        )
    if floor_events:
        print(
            f"  ratio to the 3-hop transport ceiling (events, {floor_events:.0f}/s): "
            f"{median(blocks) / floor_events:.3f}"
        )
    print(f"recorder: stamps missing per stamped topic (of {n_ticks + 1}): {losses}")
    print(f"  unstamped topic counts (vs {len(log)} /joint_states): {unstamped}")
    print(
        f"bag: {size / 1e6:.2f} MB for {args.duration:g} s simulated = "
        f"{size / args.duration / 1e6:.3f} MB per simulated s; settings {compression}; "
        f"whole-file zstd -3 would give {zsize / 1e6:.2f} MB (ratio {size / zsize:.1f})"
    )
    print(
        f"run wall time {wall:.1f} s (includes start-up, discovery, shutdown); "
        + describe(fig["runner_settings"])
    )
    finish("graph_lockstep", argv, cmd, fig, machine, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
