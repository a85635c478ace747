#!/usr/bin/env python3
"""Real-time mode at 1 kHz: late ticks, tick jitter and recorder losses, from the run's bag.

What is measured: one run of the graph runner in real-time mode, as a user starts it::

    python -m ftc_bringup.run_scenario --timing realtime --duration 60 --no-analysis ...

The plant ticks on a 1 kHz wall timer and applies the newest command (docs/graph_contract.md).
Read back from the bag:

* late ticks: the plant's own count (``late_ticks`` on /diagnostics: ticks at which the
  torque answering the previous measurement had not arrived), as a share of its ticks;
* achieved rate: ticks per wall second at the recorder (a timer that falls behind skips the
  periods it missed, so the simulation then runs slower than the wall clock), and the
  skipped periods: wall periods between the first and last ``/joint_states`` at the
  recorder less the ticks in between.  A skipped period has no command at all, so the late
  or skipped share (late ticks + skipped periods over all periods) is the figure to hold
  against a deadline;
* tick jitter: the intervals between successive ``/joint_states`` as the recorder received
  them (log time), minus the 1 ms period: median, p99 and max of the absolute deviation.
  This includes the delivery to the recorder, so it bounds the plant's own timer jitter;
* recorder losses: per stamped topic, the ticks 0..K (K the newest tick in the bag) missing;
  for the controller's topics, up to its newest report, less the ticks it reports missed (it
  publishes nothing for those);
* command latency: the plant's own histogram (wall clock from publishing measurement k to
  receiving the torque stamped k), mean, p50, p99 (10 µs bins) and max;
* the controller's safe-hold entries and missed ticks, the per-node callback time per tick
  (from /diagnostics) and the CPU time of each process;
* what ran in the worst seconds (most late ticks) and around the longest gaps between two
  ``/joint_states`` (``bench/bursts.py``): the garbage collector's pauses in the node
  processes, the CPU time of the graph's processes and of every other process on the
  machine, the kernel's interrupts, steal and I/O wait, and a verdict per window
  (``--no-trace``: none of it).

With ``--load N``, N CPU-bound processes at normal priority (``python -c "while True:
pass"``) run beside the graph for the whole run: another user's work on the machine.  The
trace counts them among the other processes.

    python bench/graph_realtime.py                      # 60 s, the runner's defaults
    python bench/graph_realtime.py --load 2             # with both cores otherwise busy
    python bench/graph_realtime.py --duration 20 --layout processes --executor single
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bursts import ProcSampler, explain, read_gc_traces  # noqa: E402
from bursts import describe as describe_window
from graph_lockstep import (  # noqa: E402
    add_graph_arguments,
    callback_times,
    cpu_per_process,
    describe,
    finish,
    read_bag,
    run_graph,
    runner_settings,
)

from ftc_ros.runtime import GC_TRACE_ENV  # noqa: E402

from benchinfo import machine_info, median, percentile  # noqa: E402

#: Topics the controller publishes once per tick it answers.
CONTROLLER_TOPICS = ("/ftc_controller/torque", "/ftc_controller/reference")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--duration", type=float, default=60.0, help="simulated = wall s (default %(default)s)"
    )
    ap.add_argument(
        "--no-trace",
        dest="trace",
        action="store_false",
        help="no /proc sampling nor collector trace (what ran in the worst seconds)",
    )
    ap.add_argument("--worst", type=int, default=5, help="windows explained (default 5)")
    ap.add_argument(
        "--load",
        type=int,
        default=0,
        metavar="N",
        help="N busy-loop processes at normal priority beside the graph (default 0)",
    )
    add_graph_arguments(ap)
    args = ap.parse_args(argv)
    machine = machine_info()
    period_ns = 1_000_000
    with tempfile.TemporaryDirectory(prefix="bench_rt_") as tmp:
        sampler, gc_prefix = None, str(Path(tmp) / "gc")
        load = [
            subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(args.load)
        ]
        if args.trace:
            os.environ[GC_TRACE_ENV] = gc_prefix  # the runner's node processes inherit it
            sampler = ProcSampler(exclude={p.pid for p in load})
            sampler.start()
        try:
            bag, stdout, wall, cmd = run_graph(args, "realtime", args.keep or Path(tmp))
        finally:
            os.environ.pop(GC_TRACE_ENV, None)
            for p in load:
                p.kill()
                p.wait()
            if sampler is not None:
                sampler.stop()
        cpu_line = next((ln for ln in stdout.splitlines() if "CPU time per process" in ln), "")
        data = read_bag(bag, period_ns)
        gc_events = read_gc_traces(gc_prefix) if args.trace else []

    plant = data["diagnostics"].get("puma_sim: plant", {})
    ctl = data["diagnostics"].get("ftc_controller: controller", {})
    ticks = int(round(float(plant.get("time_s", "nan")) * 1000))
    late = int(plant.get("late_ticks", -1))
    log = data["js_log_ns"]
    jitter = [abs((b - a) - period_ns) / 1e3 for a, b in zip(log, log[1:], strict=False)]
    newest = {t: max(s) for t, s in data["stamps"].items() if s}
    missing = {t: newest[t] + 1 - len(s) for t, s in data["stamps"].items() if s}
    # The controller publishes nothing for a tick it missed (no estimates in time): those
    # stamps were never sent, so they are not recorder losses.  Its count is the one of its
    # newest report, so its topics are checked up to that report's tick.  Its missed ticks
    # also count the ticks a late measurement spans (gap_limit), which it does answer: the
    # missed ticks explain at most the stamps missing, never a negative loss.
    missed = int(ctl.get("missed_total", 0))
    k_report = int(round(float(ctl.get("time_s", "0")) * 1000))
    lost = {}
    for t, got in data["stamps"].items():
        if t in CONTROLLER_TOPICS:
            lost[t] = max(0, sum(1 for k in range(k_report + 1) if k not in got) - missed)
        elif got:
            lost[t] = missing[t]
    achieved = (len(log) - 1) / ((log[-1] - log[0]) * 1e-9)
    periods = round((log[-1] - log[0]) / period_ns)
    skipped = max(0, periods - (len(log) - 1))
    # Late ticks in each simulated second (the plant reports its count once a second):
    # steady state against bursts.
    series = data["plant_late"]
    per_second = [
        b[1] - a[1]
        for a, b in zip(series, series[1:], strict=False)
        if abs(b[0] - a[0] - 1.0) < 1e-6
    ]
    fig = {
        "ticks": ticks,
        "achieved_ticks_per_wall_s": achieved,
        "late_ticks": late,
        "late_share": late / ticks if ticks else None,
        "wall_periods": periods,
        "skipped_periods": skipped,
        "late_or_skipped_share": (late + skipped) / periods if periods else None,
        "late_ticks_per_second": per_second,
        "late_per_second_median": median(per_second) if per_second else None,
        "seconds_with_at_most_10_late": sum(1 for n in per_second if n <= 10),
        "jitter_us_median": median(jitter),
        "jitter_us_p99": percentile(jitter, 99),
        "jitter_us_max": max(jitter),
        "intervals": len(jitter),
        "stamps_missing_per_stamped_topic": missing,
        "recorder_losses_per_stamped_topic": lost,
        "command_latency_us": {
            k: float(plant.get(f"command_latency_us_{k}", "nan"))
            for k in ("mean", "p50", "p99", "max")
        },
        "controller_safe_entries": int(ctl.get("safe_entries", -1)),
        "controller_missed_total": int(ctl.get("missed_total", -1)),
        "cpu_s_per_process": cpu_per_process(cpu_line),
        "callback_time_per_node": callback_times(data["diagnostics"]),
        "run_wall_s": wall,
        "sim_s": args.duration,
        "mode": args.mode,
        "runner_settings": runner_settings(stdout),
        "load_processes": args.load,
    }
    print(
        describe(fig["runner_settings"])
        + (f"; {args.load} busy-loop processes beside it" if args.load else "")
    )
    print(
        f"real time 1 kHz, {args.duration:g} s: {ticks} ticks, {late} late "
        f"({100 * fig['late_share']:.3f} %); controller safe-hold entries "
        f"{fig['controller_safe_entries']}, missed ticks {fig['controller_missed_total']}"
    )
    if per_second:
        print(
            f"late ticks per simulated second: median {fig['late_per_second_median']:g}, "
            f"max {max(per_second)}; {fig['seconds_with_at_most_10_late']} of "
            f"{len(per_second)} seconds with at most 10 (1 %); per second: "
            + " ".join(map(str, per_second))
        )
    print(
        f"achieved rate (recorder receive times of /joint_states): {achieved:.1f} ticks/s; "
        f"{skipped} of {periods} wall periods skipped by the plant's timer (it could not keep "
        f"them); late or skipped: {100 * fig['late_or_skipped_share']:.3f} %"
    )
    print(
        f"tick jitter |interval - 1 ms| at the recorder (µs): "
        f"median {fig['jitter_us_median']:.1f}, "
        f"p99 {fig['jitter_us_p99']:.1f}, max {fig['jitter_us_max']:.1f} "
        f"({len(jitter)} intervals)"
    )
    lat = fig["command_latency_us"]
    print(
        f"command latency, measurement published -> its torque received at the plant (µs): "
        f"mean {lat['mean']:.0f}, p50 {lat['p50']:.0f}, p99 {lat['p99']:.0f}, "
        f"max {lat['max']:.0f}"
    )
    print(
        f"recorder losses per stamped topic (ticks missing from the bag; for the controller's, "
        f"up to its last report at tick {k_report}, less the {missed} ticks it missed and "
        f"never sent): {lost}"
    )
    if sampler is not None:
        fig["bursts"] = bursts(data, series, log, sampler, gc_events, args.worst)
    finish("graph_realtime", argv, cmd, fig, machine, args.out)
    return 0


def bursts(data, series, log, sampler, gc_events, worst: int) -> dict:
    """What ran in the ``worst`` seconds with the most late ticks and around the ``worst``
    longest gaps between two /joint_states (each gap widened to the sampler's period);
    printed, and returned for the results file."""
    seconds = [
        (f"second {b[0]:.0f}", a[2], b[2], b[1] - a[1])
        for a, b in zip(series, series[1:], strict=False)
        if abs(b[0] - a[0] - 1.0) < 1e-6 and b[1] > a[1]
    ]
    seconds = sorted(seconds, key=lambda w: -w[3])[:worst]
    gaps = sorted(range(len(log) - 1), key=lambda i: log[i] - log[i + 1])[:worst]
    half = int(sampler.period * 5e8)
    gap_windows = [
        (f"gap of {(log[i + 1] - log[i]) / 1e6:.2f} ms", log[i] - half, log[i + 1] + half, "-")
        for i in gaps
    ]
    by_gen = {}
    for _, pause, gen, _, _ in gc_events:
        n, tot, top = by_gen.get(gen, (0, 0, 0))
        by_gen[gen] = (n + 1, tot + pause, max(top, pause))
    gc_summary = {
        f"gen{g}": {"collections": n, "total_ms": tot / 1e6, "longest_ms": top / 1e6}
        for g, (n, tot, top) in sorted(by_gen.items())
    }
    print(
        "garbage collector in the node processes over the run: "
        + (
            "; ".join(
                f"{g}: {v['collections']} collections, {v['total_ms']:.2f} ms in all, longest "
                f"{v['longest_ms']:.2f} ms"
                for g, v in gc_summary.items()
            )
            or "no collection"
        )
    )
    rows = {
        "worst_seconds": explain(seconds, sampler, gc_events),
        "longest_gaps": explain(gap_windows, sampler, gc_events),
    }
    if not seconds:
        print("worst seconds: no second had a late tick")
    for name, title in (("worst_seconds", "worst seconds"), ("longest_gaps", "longest gaps")):
        if rows[name]:
            print(f"{title} (what ran; bench/bursts.py):")
        for r in rows[name]:
            print("  " + describe_window(r))
    return {"gc": gc_summary, **rows, "sample_period_s": sampler.period}


if __name__ == "__main__":
    sys.exit(main())
