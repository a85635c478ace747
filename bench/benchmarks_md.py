#!/usr/bin/env python3
"""Write BENCHMARKS.md from the figures in bench/results/*.json.

Every benchmark script of ``bench/`` writes its figures and the machine description to a
JSON file of ``bench/results/`` (``bench/run_all.sh`` runs them all; the soak's JSON is
copied there by hand).  This script turns those files into BENCHMARKS.md, each figure with
the command that reproduces it, so the document never says more than the files hold.

    python bench/benchmarks_md.py            # write BENCHMARKS.md
    python bench/benchmarks_md.py --check    # exit 1 if BENCHMARKS.md is not what it would write

It reads JSON only (no ROS, no numpy) and writes nothing else.
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "bench" / "results"
OUTPUT = ROOT / "BENCHMARKS.md"

#: How the soak's figures come into bench/results (scripts/soak.py writes <out>/soak.json).
SOAK_COMMAND = (
    "python scripts/soak.py --minutes 10"
    " && cp results/soak/soak.json bench/results/soak_10min.json"
)

#: Options of the graph benchmarks that say which configuration a run is, in this order.
GRAPH_OPTIONS = (
    "--layout",
    "--executor",
    "--rt-priority",
    "--cpu-latency",
    "--idle-spin",
    "--compression",
    "--robot",
    "--load",
    "--set",
)


# ---------------------------------------------------------------- reading and formatting


def load(name: str) -> dict | None:
    """The JSON of ``bench/results/<name>.json``, or None when there is none."""
    path = RESULTS / f"{name}.json"
    return json.loads(path.read_text()) if path.exists() else None


def graph_runs(script: str) -> dict[str, dict]:
    """Every ``bench/results/<script>*.json`` of one graph benchmark, by file stem."""
    return {p.stem: json.loads(p.read_text()) for p in sorted(RESULTS.glob(f"{script}*.json"))}


def command(data: dict, stem: str) -> str:
    """The command that wrote ``bench/results/<stem>.json``: as it was run, with ``--out``
    naming that file (the default output is ``bench/results/<script>.json``)."""
    words = shlex.split(data["command"])
    out = []
    skip = False
    for w in words:
        if skip:
            skip = False
            continue
        if w == "--out":
            skip = True
            continue
        out.append(w)
    if stem != data.get("script"):
        out += ["--out", f"bench/results/{stem}.json"]
    return " ".join(out)


def options(data: dict) -> str:
    """The configuration options of a graph run's command ('' for the runner's defaults)."""
    words = shlex.split(data["command"])
    picked = []
    i = 0
    while i < len(words):
        if words[i] in GRAPH_OPTIONS:
            j = i + 1
            while j < len(words) and not words[j].startswith("--"):
                j += 1
            picked.append(" ".join(words[i:j]))
            i = j
        else:
            i += 1
    return " ".join(picked)


def num(x, digits: int = 3) -> str:
    """A figure with ``digits`` significant digits, thousands separated, no exponent
    for the magnitudes of this file."""
    if x is None:
        return "–"
    if isinstance(x, int) or (isinstance(x, float) and x.is_integer() and abs(x) >= 1000):
        return f"{int(x):,}"
    ax = abs(x)
    if ax == 0:
        return "0"
    if ax >= 10 ** (digits - 1):
        return f"{x:,.0f}"
    if ax < 1e-3:
        return f"{x:.{digits - 1}e}"
    decimals = digits - 1 - int(f"{ax:e}".split("e")[1])
    return f"{x:.{max(decimals, 0)}f}"


#: Module names in the labels of older result files, and what they are called now.
RENAMED = {"ros_io.joint_vector": "ftc_ros.validation.joint_vector"}


def label(text: str) -> str:
    for old, new in RENAMED.items():
        text = text.replace(old, new)
    return text


def ticks_per_s(x: float) -> str:
    return f"{x:,.0f}"


def pct(share: float, decimals: int = 3) -> str:
    return f"{100 * share:.{decimals}f} %"


def table(header: list[str], rows: list[list[str]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return lines


def date(data: dict) -> str:
    return data["machine"]["date"].replace("T", " ")[:16] + " UTC"


# ---------------------------------------------------------------- sections


def header(all_runs: list[dict]) -> list[str]:
    machines = [r["machine"] for r in all_runs if "machine" in r]
    m = machines[0]
    dates = sorted(x["date"][:10] for x in machines)
    drivers = sorted({str(x.get("cpuidle_driver")) for x in machines})
    return [
        "# Benchmarks",
        "",
        "The current figures of the graph and its cores, each with the command that reproduces",
        "it.  This file is generated from `bench/results/*.json` by",
        "`python bench/benchmarks_md.py` (`--check` fails when it is stale; "
        "`test/repository/test_benchmarks_md.py`",
        "runs the check); edit the generator, not this file.  Benchmarks are separate scripts:",
        "nothing in the test suite asserts a timing.",
        "",
        "    . .venv/bin/activate && . install/setup.sh",
        "    bench/run_all.sh               # every benchmark but the soak, then this file",
        "    python bench/benchmarks_md.py  # this file from bench/results/*.json",
        "",
        f"Machine of the figures: {m['cpu_model']}, {m['nproc']} vCPUs (KVM guest), "
        f"{m['platform'].split('-with')[0]}, Python {m['python']}, numpy {m['numpy']}, "
        f"ros-jazzy-rclpy {m.get('ros-jazzy-rclpy')} with {m['rmw']}; cpuidle driver "
        f"{' or '.join(drivers)} (each run's is named where it matters); "
        f"{dates[0]}{'' if dates[0] == dates[-1] else ' to ' + dates[-1]}.  Each JSON file "
        "holds its machine description (load average at the start included).  The machine is",
        "shared and noisy: read medians, and ratios of figures of one run, not absolute values",
        "across runs or machines.",
        "",
    ]


def summary(rt: dict, lock: dict, stall: dict | None, soak: dict | None) -> list[str]:
    rows = []
    ce = lock.get("graph_lockstep_container_events")
    pe = lock.get("graph_lockstep_processes_events")
    if ce:
        r = ce["results"]
        rate = ticks_per_s(r["lockstep_ticks_per_s_median_1000_tick_blocks"])
        txt = f"**{rate}** ticks/s (default)"
        if pe:
            txt += (
                f"; {ticks_per_s(pe['results']['lockstep_ticks_per_s_median_1000_tick_blocks'])}"
                " with one process per node"
            )
        rows.append(
            [
                "lockstep graph at 1 kHz with the recorder: ≥ 1,000 ticks per wall second",
                txt,
                f"`{command(ce, 'graph_lockstep_container_events')}`",
            ]
        )
    d = rt.get("graph_realtime")
    if d:
        r = d["results"]
        rows.append(
            [
                "real time at 1 kHz: ≤ 1 % late ticks",
                f"**{pct(r['late_share'])}** ({num(r['late_ticks'])} of {num(r['ticks'])}, "
                f"cpuidle driver {d['machine'].get('cpuidle_driver')}); late or skipped "
                f"{pct(r['late_or_skipped_share'])}",
                f"`{command(d, 'graph_realtime')}`",
            ]
        )
    d = rt.get("graph_realtime_no_cpuidle")
    if d:
        r = d["results"]
        rows.append(
            [
                "the same on a kernel without a cpuidle driver (idle spinners)",
                f"**{pct(r['late_share'])}** ({num(r['late_ticks'])} of {num(r['ticks'])})",
                f"`{command(d, 'graph_realtime_no_cpuidle')}`",
            ]
        )
    if rt:
        lost = sum(
            sum(x["results"]["recorder_losses_per_stamped_topic"].values()) for x in rt.values()
        )
        rows.append(
            [
                "recorder losses in real time",
                f"{lost} messages over {len(rt)} runs of 60 s (every configuration of section 4)",
                "`python bench/graph_realtime.py --duration 60`",
            ]
        )
    if stall:
        cells = []
        for row in stall["results"]:
            n = row["missing_per_stamped_topic"]["/joint_states"]["count"]
            cells.append(f"{row['stall_s']:g} s: {n}")
        rows.append(
            [
                "recorder process stopped (SIGSTOP) mid-run: ticks missing",
                ", ".join(cells),
                f"`{command(stall, 'recorder_stall')}`",
            ]
        )
    if soak:
        g = soak["rss_growth_mb"]
        rows.append(
            [
                "memory flat over 10 min of real time",
                "RSS growth after the first minute: "
                + ", ".join(f"{k} {v:+.2f} MB" for k, v in g.items())
                + f"; {num(soak['joint_states_ticks'])} ticks, "
                f"{sum(soak['recorder_losses'].values())} lost",
                f"`{SOAK_COMMAND.split(' && ')[0]}`",
            ]
        )
    sizes = []
    for stem, label in (
        ("graph_lockstep_container_events", "none"),
        ("graph_lockstep_zstd", "zstd"),
        ("graph_lockstep_lz4", "lz4"),
    ):
        if stem in lock:
            mb = lock[stem]["results"]["bag_bytes_per_sim_s"] / 1e6
            sizes.append(f"{label} {mb:.2f} MB")
    if sizes:
        rows.append(
            [
                "bag size per simulated second, by `recorder.compression`",
                ", ".join(sizes),
                "`python bench/graph_lockstep.py --duration 10 --compression zstd`",
            ]
        )
    return ["## Summary", ""] + table(["target", "figure", "command"], rows) + [""]


def transport(d: dict) -> list[str]:
    res = d["results"]
    names = {"single": "SingleThreadedExecutor", "events": "EventsExecutor"}
    rows = []
    for key, r in res.items():
        rows.append(
            [
                names.get(key, key),
                num(r["rtt_median_us"], 4),
                num(r["rtt_p99_us"], 4),
                num(r["one_way_us"], 4),
                num(r["ring_ceiling_ticks_per_s"]["3"], 4),
                num(r["ring_ceiling_ticks_per_s"]["4"], 4),
                num(r["ping_cpu_per_round_trip_us"], 4),
                num(r["cpu_bound_ring_ticks_per_s"]["3"], 4),
                num(r["cpu_bound_ring_ticks_per_s"]["4"], 4),
            ]
        )
    s = d["settings"]
    per = "; ".join(
        f"{k} " + ", ".join(f"{x:.1f}" for x in r["rtt_p50_per_repeat_us"]) for k, r in res.items()
    )
    out = [
        f"## 1. Transport floor — `{command(d, 'transport_floor')}`",
        "",
        "Round trip of a sensor_msgs/JointState (3 names, 3 positions) between two rclpy",
        "processes: ping publishes, pong republishes from its callback, ping times publish →",
        "answer callback and sends the next ping from that callback.  Reliable, keep last,",
        "volatile QoS, own ROS_DOMAIN_ID, discovery on localhost, readiness polled.  "
        f"{s['rounds']:,} timed round trips after {s['warmup']} warm-up, {s['repeats']} "
        f"repeats per executor, interleaved ({date(d)}).",
        "",
        "* **one-way** ≈ RTT p50 / 2: one hop, callback to callback.",
        "* **ceiling k** = 1 / (k × one-way): the fastest a lockstep ring of k hops can tick if",
        "  the nodes computed nothing (the tick is plant → observer → controller → plant, k = 3;",
        "  the injector's parallel branch makes k = 4 the bound if its hops serialise).",
        "* **CPU/RT**: CPU time of the ping process per round trip (one receive, one publish,",
        "  DDS threads included); **CPU bound k** = 2 cores / (k × CPU/RT).",
        "",
    ]
    out += table(
        [
            "executor",
            "RTT p50 µs",
            "RTT p99 µs",
            "one-way µs",
            "ceiling k=3 /s",
            "ceiling k=4 /s",
            "CPU/RT µs",
            "CPU bound k=3 /s",
            "CPU bound k=4 /s",
        ],
        rows,
    )
    out += ["", f"Per-repeat RTT p50 (µs): {per}.", ""]
    if "single" in res and "events" in res:
        a, b = res["single"], res["events"]
        out += [
            "Ratio single / events, same run: RTT p50 "
            f"{a['rtt_median_us'] / b['rtt_median_us']:.2f}, p99 "
            f"{a['rtt_p99_us'] / b['rtt_p99_us']:.2f}, CPU per round trip "
            f"{a['ping_cpu_per_round_trip_us'] / b['ping_cpu_per_round_trip_us']:.2f}.  "
            "How the nodes drive the EventsExecutor, and why: docs/decisions.md.",
            "",
        ]
    return out


def cores(d: dict) -> list[str]:
    c = d["cores_us_per_tick"]
    rows = [
        [label(v["label"]), num(v["median_us"], 3), num(v["min_us"], 3), num(v["max_us"], 3)]
        for v in c.values()
    ]
    rows.append(
        [
            "**sum, one ftc tick (plant + default observer + controller + injector)**",
            f"**{num(d['sum_ftc_tick_us'], 3)}**",
            "",
            "",
        ]
    )
    s = d["settings"]
    out = [
        f"## 2. Core costs — `{command(d, 'core_costs')}`",
        "",
        "Cost per 1 ms tick of each numerical core on the paper scenario's own inputs (a",
        f"headless run is recorded first and replayed): a {s['ticks']:,}-tick window, "
        f"{s['repeats']} repeats from the same saved state, µs per tick = window time / ticks;",
        f"median, min and max over the repeats ({date(d)}).  Each core's tick is compiled by",
        "numba (bit-identical to the interpreted source, `test/model/test_jit.py`) and called",
        "here through its Python interface, as the nodes call it.",
        "",
    ]
    out += table(["core", "median µs/tick", "min", "max"], rows)
    hs = d.get("headless_scenario", {})
    if hs:
        out += [
            "",
            "The headless 20 s paper scenario with its default diagnosis",
            "(`ftc_analysis.headless.run_mode`: the loop compiled as one function,",
            "`ftc_analysis.closed_loop`), "
            f"{len(next(iter(hs.values()))['loop_s'])} runs per mode, interleaved; loop = the",
            "simulation loop, total = with building the result series:",
            "",
        ]
        out += table(
            [
                "mode",
                "ticks",
                "loop s (median)",
                "total s",
                "µs/tick",
                "× real time",
                "loop s per run",
            ],
            [
                [
                    f"`{mode}`",
                    num(v["ticks"]),
                    f"{v['loop_median_s']:.3f}",
                    f"{v['total_median_s']:.3f}",
                    f"{v['per_tick_us']:.1f}",
                    f"{v['real_time_factor']:.1f}",
                    ", ".join(f"{x:.3f}" for x in v["loop_s"]),
                ]
                for mode, v in hs.items()
            ],
        )
    st = d.get("plant_internal_step", {})
    if st:
        out += [
            "",
            "The plant's internal RK4 step (`internal_step`): cost per tick and the difference",
            "from the default 0.1 ms, over one tick from every recorded state and over the whole",
            "20 s closed-loop `ftc` run:",
            "",
        ]
        out += table(
            [
                "internal_step s",
                "substeps",
                "µs/tick",
                "1 tick max \\|dq\\| rad",
                "1 tick max \\|dq̇\\| rad/s",
                "20 s max \\|dq\\| rad",
                "20 s max \\|dτ\\| N·m",
            ],
            [
                [
                    k,
                    str(v["substeps"]),
                    f"{v['cost_us']:.1f}",
                    num(v["one_tick_max_err_q_rad"]),
                    num(v["one_tick_max_err_qd_rad_s"]),
                    num(v["closed_loop_20s_max_dq_rad"]),
                    num(v["closed_loop_20s_max_dtau_Nm"]),
                ]
                for k, v in st.items()
            ],
        )
    out.append("")
    return out


def callbacks(r: dict) -> str:
    cb = r["callback_time_per_node"]
    return " / ".join(
        f"{cb[n]['per_tick_us']:.0f}" for n in ("plant", "observer", "controller", "injector")
    )


def cpu(r: dict) -> str:
    return ", ".join(f"{k} {v:g}" for k, v in r["cpu_s_per_process"].items())


def lockstep(runs: dict[str, dict]) -> list[str]:
    rows = []
    for stem, d in runs.items():
        r = d["results"]
        st = r["runner_settings"]
        missing = sum(r["stamped_topics_missing_stamps"].values())
        rows.append(
            [
                f"`{command(d, stem)}`",
                st["layout"],
                st["executor"],
                f"**{ticks_per_s(r['lockstep_ticks_per_s_median_1000_tick_blocks'])}**",
                f"{r['bag_bytes_per_sim_s'] / 1e6:.3f}",
                str(missing),
                cpu(r),
                callbacks(r),
            ]
        )
    return (
        [
            "## 3. Lockstep graph with the recorder — `python bench/graph_lockstep.py`",
            "",
            "Runs `python -m ftc_bringup.run_scenario --mode ftc --timing lockstep --duration 10",
            "--no-analysis` with the given options and reads the bag back: ticks per wall second",
            "from the recorder's receive times of `/joint_states` (median of 1,000-tick "
            "blocks, so",
            "start-up and shutdown are outside), stamps missing on the stamped topics, the CPU",
            "time of each process (start-up included; the recorder's writer process not counted)",
            "and each node's callback time per tick (its own `/diagnostics`: every callback of a",
            "tick, decoding included).  The runner's defaults are the container layout (recorder",
            "and the five graph nodes in one `graph_container`) and the EventsExecutor.",
            "",
        ]
        + table(
            [
                "command",
                "layout",
                "executor",
                "ticks/s",
                "bag MB per sim. s",
                "stamps missing",
                "CPU s per process",
                "callback µs per tick: plant / observer / controller / injector",
            ],
            rows,
        )
        + [""]
    )


REALTIME_ROWS = (
    (
        "late ticks",
        lambda r: f"{num(r['late_ticks'])} of {num(r['ticks'])} (**{pct(r['late_share'])}**)",
    ),
    (
        "late ticks per simulated second: median / max",
        lambda r: f"{r['late_per_second_median']:g} / {max(r['late_ticks_per_second'])}",
    ),
    (
        "seconds with at most 10 late ticks (1 %)",
        lambda r: f"{r['seconds_with_at_most_10_late']} of {len(r['late_ticks_per_second'])}",
    ),
    (
        "periods the plant's timer skipped",
        lambda r: f"{num(r['skipped_periods'])} of {num(r['wall_periods'])}",
    ),
    ("late or skipped", lambda r: pct(r["late_or_skipped_share"])),
    (
        "tick jitter \\|interval − 1 ms\\| p50 / p99 / max (µs)",
        lambda r: (
            f"{r['jitter_us_median']:.1f} / {num(r['jitter_us_p99'], 4)} / "
            f"{num(r['jitter_us_max'], 4)}"
        ),
    ),
    (
        "command latency mean / p50 / p99 / max (µs)",
        lambda r: " / ".join(
            num(r["command_latency_us"][k], 4) for k in ("mean", "p50", "p99", "max")
        ),
    ),
    (
        "controller safe-hold entries / missed ticks",
        lambda r: f"{r['controller_safe_entries']} / {num(r['controller_missed_total'])}",
    ),
    (
        "recorder losses, every stamped topic",
        lambda r: str(sum(r["recorder_losses_per_stamped_topic"].values())),
    ),
    ("CPU s per process", cpu),
    ("callback µs per tick: plant / observer / controller / injector", callbacks),
)


def realtime(runs: dict[str, dict]) -> list[str]:
    heads, cols, cmds = [], [], []
    for stem, d in runs.items():
        label = options(d) or "runner defaults"
        driver = d["machine"].get("cpuidle_driver")
        heads.append(f"`{label}` (cpuidle {driver})")
        cols.append(d["results"])
        cmds.append(f"* `{label}` (cpuidle {driver}, {date(d)}): `{command(d, stem)}`")
    rows = [[name] + [f(r) for r in cols] for name, f in REALTIME_ROWS]
    return (
        [
            "## 4. Real time at 1 kHz — `python bench/graph_realtime.py --duration 60`",
            "",
            "Runs the runner with `--timing realtime --duration 60`: the plant publishes on a "
            "1 kHz",
            "wall timer and integrates each step as soon as its torque and fault are in",
            "(docs/graph_contract.md, \"One real-time tick\").  A tick is **late** when the "
            "torque",
            "answering the previous measurement had not arrived at it (the plant's own count); a",
            "**skipped period** is one the plant's timer did not fire for (wall periods "
            "between the",
            "first and the last `/joint_states` at the recorder, less the ticks in between); "
            "jitter",
            "is that of the tick intervals at the recorder; the command latency runs from "
            "publishing",
            "`/joint_states` t_k to receiving the torque stamped t_k (the plant's histogram, "
            "10 µs",
            "bins).  The runner's real-time defaults: the executor thread under SCHED_FIFO "
            "50, a CPU",
            "wake-up latency request of 0 µs, and idle spinners where the kernel has no cpuidle",
            "driver (`--idle-spin auto`; `python -m ftc_bringup.idle_spin` says what it chooses).",
            "Each column names the cpuidle driver its kernel ran: with `none` (another kernel "
            "build",
            "of the same guest, `platform` in the JSON) an idle CPU always halts, the latency",
            "request has nothing to act on, and `--idle-spin auto` starts the spinners.",
            "",
        ]
        + table(["figure"] + heads, rows)
        + ["", "Commands:", ""]
        + cmds
        + [""]
        + bursts_lines(runs)
    )


def bursts_lines(runs: dict[str, dict]) -> list[str]:
    """What ran in each run's worst seconds and longest gaps (``bench/bursts.py``)."""
    from bursts import describe as describe_window

    out = []
    for stem, d in runs.items():
        b = d["results"].get("bursts")
        if not b:
            continue
        label = options(d) or "runner defaults"
        gc = "; ".join(
            f"{g}: {v['collections']} collections, {v['total_ms']:.2f} ms, longest "
            f"{v['longest_ms']:.2f} ms"
            for g, v in b["gc"].items()
        )
        out += [
            f"What ran in the worst windows of `{label}` (`{command(d, stem)}`; the garbage "
            f"collector over the run: {gc or 'no collection'}; CPU ms from /proc, in 10 ms "
            "clock ticks; \"others\" are processes that are not the graph's):",
            "",
        ]
        for r in b["worst_seconds"] + b["longest_gaps"]:
            out.append("* " + describe_window(r, d["machine"].get("nproc") or 1))
        out.append("")
    return out


def message_costs(d: dict) -> list[str]:
    rows = []
    for r in d["results"]:
        take = "raw" if r["raw_subscription"] else "deserialized"
        pub = "bytes" if r["raw_publish"] else "message"
        if r["cdr_codec"]:
            take, pub = "raw, decoded by `ftc_ros.cdr`", "bytes encoded by `ftc_ros.cdr`"
        subs = str(r["subscribers"]) + (
            ", 1 more in another process" if r["remote_subscriber"] else ""
        )
        rows.append(
            [take, pub, subs, f"{r['wall_us_per_message']:.1f}", f"{r['cpu_us_per_message']:.1f}"]
        )
    n = d["results"][0]["messages"]
    return (
        [
            f"## 6. Message costs — `{command(d, 'message_costs')}`",
            "",
            f"One node on an EventsExecutor publishes {n:,} JointState messages to its own",
            "subscription(s); wall and CPU time of the publishing process per message "
            "(publish and",
            f"take), by how the message is taken and published ({date(d)}):",
            "",
        ]
        + table(
            ["take", "publish", "subscribers", "wall µs per message", "CPU µs per message"], rows
        )
        + [""]
    )


#: The kernels of bench/model_costs.py, in its table's order, with their pinocchio call.
MODEL_KERNELS = (
    ("rnea", "`rnea`"),
    ("crba", "`crba`"),
    ("forward_dynamics", "`aba`"),
    ("gravity", "`computeGeneralizedGravity`"),
    ("coriolis", "`nonLinearEffects` − gravity"),
)


def model_costs(d: dict) -> list[str]:
    rows = []
    for name, r in d["robots"].items():
        rows.append(
            [f"`{name}`", str(r["n"])]
            + [
                f"{r[k]['njit']['median_us']:.2f} / {r[k]['pinocchio']['median_us']:.2f}"
                for k, _ in MODEL_KERNELS
            ]
        )
    kernels = [f"{k} ({pin})" for k, pin in MODEL_KERNELS]
    return (
        [
            f"## 9. Rigid-body kernels of any arm — `{command(d, 'model_costs')}`",
            "",
            "µs per call, median of "
            f"{d['repeats']} windows of {d['calls']} calls: `arm_model`'s kernel inside a",
            f"compiled loop / pinocchio {d['pinocchio']}'s call from Python ({date(d)}):",
            "",
        ]
        + table(["robot", "joints", *kernels], rows)
        + [""]
    )


def mujoco_costs(d: dict) -> list[str]:
    rows = [
        [label, f"{r['median_us']:.0f}", f"{r['min_us']:.0f}", f"{r['max_us']:.0f}"]
        for label, r in d["results"].items()
    ]
    return (
        [
            f"## 10. The MuJoCo plant — `{command(d, 'mujoco_costs')}`",
            "",
            f"µs per 1 ms tick of the plant's step from Python (10 MuJoCo RK4 substeps of "
            f"0.1 ms), median, min and max of {d['repeats']} windows of {d['ticks']} ticks "
            f"(MuJoCo {d['machine'].get('mujoco', '')}, {date(d)}):",
            "",
        ]
        + table(["plant step", "median µs", "min µs", "max µs"], rows)
        + [""]
    )


def stall_section(d: dict) -> list[str]:
    rows = []
    for r in d["results"]:
        js = r["missing_per_stamped_topic"]["/joint_states"]
        worst = max(r["short_per_topic"].values())
        span = f" (ticks {js['first']}–{js['last']})" if js["count"] else ""
        says = r["runner_says"].split(":")[1].strip() if r["runner_exit"] else ""
        runner = f"exit {r['runner_exit']}" + (f": \"{says}\"" if says else "")
        rows.append([f"{r['stall_s']:g} s", f"{js['count']}{span}", str(worst), runner])
    out = [
        f"### A stalled recorder — `{command(d, 'recorder_stall')}`",
        "",
        f"{d['results'][0]['duration_s']:g} s lockstep runs with one process per node",
        "(`--layout processes`: in the default layout the recorder shares the graph's process,",
        "which a SIGSTOP would stop as a whole); at the first progress line the recorder",
        "process is stopped with SIGSTOP for the given time, then continued, and the bag is",
        f"read back ({date(d)}).  The publishers keep the last 10,000 samples of each data",
        "topic for a subscriber that has not acknowledged them, and the recorder's",
        "subscriptions as many until it takes them; the runner fails a run whose bag misses",
        "a tick.  Worst per-tick topic: the most ticks any per-tick topic (`/clock` and the",
        "unstamped arrays too) is short of.",
        "",
    ] + table(
        [
            "recorder stopped for",
            "ticks missing (`/joint_states`)",
            "worst per-tick topic",
            "runner",
        ],
        rows,
    )
    mem = d.get("memory")
    if mem:
        out += [
            "",
            f"The recorder's RSS around {mem['stall_s']:g} s stalls (MB): "
            + ", ".join(f"{k} {v:g}" for k, v in mem["recorder_rss_mb"])
            + ".",
        ]
    return out + [""]


def soak_section(d: dict) -> list[str]:
    rows = [
        [
            "wall time, simulated time",
            f"{d['wall_s']:g} s, {d['simulated_s']:g} s ({d['timing']}, {d['rate_hz']:g} Hz)",
        ],
        [
            "ticks in the bag, gaps, losses on the fixed-rate topics",
            f"{num(d['joint_states_ticks'])}, {d['joint_states_gaps']}, "
            f"{sum(d['recorder_losses'].values())}",
        ],
        ["messages in the bag", num(d["bag_messages"])],
        [
            "RSS first → last sample (MB)",
            ", ".join(
                f"{k} {d['rss_mb_first'][k]:g} → {d['rss_mb_last'][k]:g}"
                for k in d["rss_mb_first"]
            ),
        ],
        [
            "RSS growth after the first minute (MB)",
            ", ".join(f"{k} {v:+.2f}" for k, v in d["rss_growth_mb"].items()),
        ],
        [
            "joints flagged in the first / last window; fault estimate RMS error (rad/s²)",
            f"{d['diagnosis_start']['flagged']} / {d['diagnosis_end']['flagged']}; "
            f"{d['diagnosis_start']['rms_fault_error']:.3f} / "
            f"{d['diagnosis_end']['rms_fault_error']:.3f}",
        ],
        [
            "controller safe holds, missed ticks",
            f"{d['controller']['safe_entries']}, {d['controller']['missed_total']}",
        ],
        ["plant late ticks", f"{num(d['late_ticks'])} ({pct(d['late_share'], 2)})"],
        [
            "command latency p50 / p99 / max (µs)",
            " / ".join(
                num(float(d["plant"][f"command_latency_us_{k}"]), 4) for k in ("p50", "p99", "max")
            ),
        ],
        [
            "checks",
            ", ".join(f"{k}: {'passed' if v else 'FAILED'}" for k, v in d["checks"].items()),
        ],
    ]
    return (
        [
            "### Ten minutes in real time — `python scripts/soak.py --minutes 10`",
            "",
            "The whole graph in real time at 1 kHz with the runner's layout and defaults, the",
            "paper's fault at 10 s, the RSS of every process sampled, a counting subscriber "
            "of the",
            "soak's own in another process (so the late share is not that of section 4).  Its",
            f"`soak.json` is copied into the results: `{SOAK_COMMAND}`.",
            "",
        ]
        + table(["figure", "value"], rows)
        + [""]
    )


FILES = [
    "## Files",
    "",
    "* `bench/transport_floor.py` — section 1 (`--rounds`, `--warmup`, `--repeats`, "
    "`--executors`,",
    "  `--domain-id`, `--pong-spin`, `--out`).",
    "* `bench/core_costs.py` — section 2 (`--ticks`, `--repeats`, `--scenario-repeats`,",
    "  `--no-step-study`, `--no-ros`, `--out`).",
    "* `bench/graph_lockstep.py` — section 3 (`--duration`, `--mode`, `--layout`, `--executor`,",
    "  `--rt-priority`, `--cpu-latency`, `--idle-spin`, `--compression`, `--set`, `--keep`, "
    "`--out`).",
    "* `bench/graph_realtime.py` — section 4 (the same options; `--duration` default 60).",
    "* `bench/message_costs.py` — section 6 (`--messages`, `--out`).",
    "* `bench/campaign_throughput.py` — section 7 (`--duration`, `--repeats`,",
    "  `--interpreted-duration`, `--runs`, `--workers`, `--batch`, `--out`).",
    "* `bench/tick_breakdown.py` — section 8 (`--ticks`, `--timing`, `--executor`, `--mode`,",
    "  `--no-recorder`, `--no-baseline`, `--no-cores`, `--out`).",
    "* `bench/recorder_stall.py` — section 5 (`--stalls`, `--duration`, `--rss-stalls`, `--out`).",
    "* `bench/model_costs.py` — section 9 (`--calls`, `--repeats`, `--out`).",
    "* `bench/mujoco_costs.py` — section 10 (`--ticks`, `--repeats`, `--out`).",
    "* `bench/core_speed.py` — other results (`--ticks`, `--repeats`, `--loop-repeats`, "
    "`--compare`,",
    "  `--rounds`, `--label`, `--out`): the cores' speed on the PUMA preset against another "
    "checkout.",
    "* `scripts/soak.py` — section 5 (`--minutes`, `--rate`, `--timing`, `--out`, and the "
    "runner's",
    "  options).",
    "* `bench/benchinfo.py` — machine description, percentiles, JSON output.",
    "* `bench/run_all.sh` — every section but the soak in one go;",
    "  `bench/results/*.json` — their figures.",
    "* `bench/benchmarks_md.py` — this file from them.",
    "",
    "What was measured and not kept (writer thread, asynchronous publication, CPU pinning, ...)",
    "is in [docs/decisions.md](docs/decisions.md).",
    "",
]


#: Result files that a section above renders (graph_lockstep*, graph_realtime* by prefix).
KNOWN = (
    "transport_floor",
    "core_costs",
    "message_costs",
    "recorder_stall",
    "soak_10min",
    "campaign_throughput",
    "campaign_throughput_mujoco",
    "tick_breakdown",
    "model_costs",
    "mujoco_costs",
)


CAMPAIGN_STAGES = {
    "loop_compiled": "closed loop, compiled (`ftc_analysis.closed_loop`, what a campaign runs)",
    "loop_per_tick_calls": "closed loop, one Python call per core and tick (as the nodes)",
    "loop_interpreted": "closed loop interpreted (`NUMBA_DISABLE_JIT=1`, every core Python)",
    "paper_explicit_replay": "`paper_explicit` method: observer replayed open loop (compiled)",
    "momentum": "`momentum` residual (numba)",
    "run_one_total": "a whole campaign run: `paper_implicit` and `robust` loops, replay, scoring",
}


def campaign(d: dict, mj: dict | None = None) -> list[str]:
    """Section 7: campaign throughput (bench/campaign_throughput.py; ``mj``: its
    ``--plant mujoco`` run)."""
    stem = "campaign_throughput"
    c = d["per_tick_us"]
    rows = [
        [CAMPAIGN_STAGES.get(k, k), f"{v['median']:.3g}", f"{v['min']:.3g}", f"{v['max']:.3g}"]
        for k, v in c.items()
    ]
    ser, dk = d["serial"], d["dask"]
    out = [
        f"## 7. Campaign throughput — `{command(d, stem)}`",
        "",
        f"µs per 1 ms tick per core of each stage of a campaign run on the paper scenario "
        f"({d['ticks']:,} ticks; the interpreted loop over {d['interpreted_duration_s']:g} s), "
        f"median, min and max over the repeats ({date(d)}):",
        "",
    ]
    out += table(["stage", "median µs/tick", "min", "max"], rows)
    out += [
        "",
        f"The 20 s paper run's compiled loop: {d['paper_run_loop_s']:.3f} s.  Serially "
        f"{ser['runs']} `smoke` runs in {ser['wall_s']:.1f} s = "
        f"{ser['runs_per_min']:.0f} runs/min; "
        f"on a local Dask cluster of {dk['workers']} workers {dk['runs_per_min']:.0f} runs/min, "
        f"Dask overhead {dk['overhead_core_s_per_run']:.3f} s of core time per run, start-up "
        f"{dk['startup_s']:.1f} s; the `standard` set at this rate: about "
        f"{d['standard_estimate_min']:.0f} min.",
        "",
    ]
    if mj:
        ms, md = mj["serial"], mj["dask"]
        out += [
            f"The same {ms['runs']} runs on the MuJoCo plant (`{command(mj, stem + '_mujoco')}`, "
            f"`bench/results/{stem}_mujoco.json`, {date(mj)}; the per-tick loop): serially "
            f"{ms['wall_s']:.1f} s = "
            f"{ms['runs_per_min']:.0f} runs/min; on {md['workers']} Dask workers "
            f"{md['runs_per_min']:.0f} runs/min ({md['in_worker_s_per_run']:.2f} s per run in "
            f"the worker, against {dk['in_worker_s_per_run']:.2f} s on the built-in plant).",
            "",
        ]
    return out


BREAKDOWN_COLUMNS = ("decode", "validate", "lockstep", "core", "encode", "publish", "diag", "node")


def tick_breakdown(d: dict) -> list[str]:
    """Section 8: every callback of a lockstep tick, by node and component."""
    stem = "tick_breakdown"
    prof, base = d["profiled"], d.get("baseline")
    b = prof["breakdown"]
    rows = []
    for name, node in b["nodes"].items():
        comp = node["components"]
        total = node.get("total", {})
        rows.append(
            [name]
            + [num(comp[c]["mean"]) if c in comp else "" for c in BREAKDOWN_COLUMNS]
            + [f"**{num(total.get('mean'))}**", num(total.get("p50")), num(total.get("p99"))]
        )
    g = b["graph"]
    comp = g.get("components", {})
    rows.append(
        ["**graph**"]
        + [num(comp[c]["mean"]) if c in comp else "" for c in BREAKDOWN_COLUMNS]
        + [f"**{num(g['callbacks']['mean'])}**", num(g["callbacks"]["p50"]),
           num(g["callbacks"]["p99"])]
    )  # fmt: skip
    s = d["settings"]
    out = [
        f"## 8. Callback cost per tick, by node and component — `{command(d, stem)}`",
        "",
        f"The graph's nodes in one process on one executor ({s['executor']}), {s['timing']}, "
        f"{s['ticks']:,} ticks of the `{s['mode']}` scenario (fault from {s['onset']:g} s), "
        f"the recorder {'on' if s['recorder'] else 'off'}; the functions the nodes call are "
        f"wrapped by timing shims (their own cost calibrated and taken off), µs per tick, "
        f"mean per component, total mean, p50 and p99 ({date(d)}).",
        "",
    ]
    out += table(
        ["node", *BREAKDOWN_COLUMNS, "total µs/tick", "p50", "p99"],
        rows,
    )
    out.append("")
    wall = g["wall_per_tick"]
    out.append(
        f"Wall time per tick (shims on): mean {num(wall['mean'])}, p50 {num(wall['p50'])} µs; "
        f"outside every callback (executor, middleware): mean "
        f"{num(g['outside_callbacks']['mean'])} µs."
    )
    if base:
        own = base["node_callback_us_per_tick"]
        w = base["wall_us_per_tick_after_warmup"]
        out.append(
            f"Without the shims: wall per tick mean {num(w['mean'])}, p50 {num(w['p50'])} µs; "
            "the nodes' own `callback_us_per_tick` (/diagnostics): "
            + ", ".join(f"{k} {num(v)}" for k, v in own.items())
            + f" µs, sum {num(sum(own.values()))} µs."
        )
    cores_d = d.get("cores_alone")
    if cores_d:
        us = cores_d["us"]
        out.append(
            "One tick of the numerical cores alone: "
            + ", ".join(f"{k} {num(v)}" for k, v in us.items() if k != "sum")
            + f"; sum {num(us['sum'])} µs."
        )
    out.append("")
    return out


def scalars(obj, prefix: str = "") -> list[tuple[str, object]]:
    """The numbers and strings of a JSON value, flattened to dotted names."""
    if isinstance(obj, dict):
        out = []
        for k, v in obj.items():
            out += scalars(v, f"{prefix}{k}.")
        return out
    if isinstance(obj, (int, float, str, bool)) or obj is None:
        return [(prefix.rstrip("."), obj)]
    return []  # lists: too long for a table row


def others() -> list[str]:
    """Result files no section renders: their command and figures as they are, so that a new
    benchmark is in this file as soon as its JSON is in bench/results."""
    out = []
    for path in sorted(RESULTS.glob("*.json")):
        stem = path.stem
        if stem in KNOWN or stem.startswith(("graph_lockstep", "graph_realtime")):
            continue
        d = json.loads(path.read_text())
        cmd = command(d, stem) if "command" in d else "(no command recorded)"
        when = f" ({date(d)})" if "machine" in d else ""
        rows = [
            [f"`{k}`", f"{v:.4g}" if isinstance(v, float) else str(v)]
            for k, v in scalars(d.get("results", d))
            if k
        ]
        out += [f"### `bench/results/{stem}.json`{when}", "", f"`{cmd}`", ""]
        out += table(["figure", "value"], rows[:40]) + [""]
    return ["## Other results", ""] + out if out else []


def render() -> str:
    transport_d = load("transport_floor")
    cores_d = load("core_costs")
    lock = graph_runs("graph_lockstep")
    rt = graph_runs("graph_realtime")
    msg = load("message_costs")
    stall = load("recorder_stall")
    soak = load("soak_10min")
    everything = [x for x in [transport_d, cores_d, msg, stall] if x]
    everything += list(lock.values()) + list(rt.values())
    lines = header(everything) + summary(rt, lock, stall, soak)
    if transport_d:
        lines += transport(transport_d)
    if cores_d:
        lines += cores(cores_d)
    if lock:
        lines += lockstep(lock)
    if rt:
        lines += realtime(rt)
    if soak or stall:
        lines += ["## 5. Memory and a stalled recorder", ""]
    if soak:
        lines += soak_section(soak)
    if stall:
        lines += stall_section(stall)
    if msg:
        lines += message_costs(msg)
    camp = load("campaign_throughput")
    if camp and "per_tick_us" in camp and "loop_compiled" in camp["per_tick_us"]:
        lines += campaign(camp, load("campaign_throughput_mujoco"))
    breakdown = load("tick_breakdown")
    if breakdown and "profiled" in breakdown:
        lines += tick_breakdown(breakdown)
    if models := load("model_costs"):
        lines += model_costs(models)
    if mj := load("mujoco_costs"):
        lines += mujoco_costs(mj)
    lines += others()
    lines += FILES
    return "\n".join(lines).rstrip("\n") + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--check", action="store_true", help="exit 1 if BENCHMARKS.md is stale")
    ap.add_argument("--output", type=Path, default=OUTPUT, help="default: BENCHMARKS.md")
    args = ap.parse_args(argv)
    text = render()
    if args.check:
        current = args.output.read_text() if args.output.exists() else ""
        if current != text:
            print(
                f"{args.output.name} is stale: run python bench/benchmarks_md.py", file=sys.stderr
            )
            return 1
        print(f"{args.output.name} is up to date")
        return 0
    args.output.write_text(text)
    print(f"wrote {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
