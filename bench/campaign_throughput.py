#!/usr/bin/env python3
"""Throughput of a campaign: where a run's time goes, runs per minute, Dask overhead per run.

What is measured, in one invocation (no ROS):

* **µs per tick per core** of each stage of one campaign run (the paper scenario's 20 s,
  ``--duration`` to change), in one process: the headless closed loop compiled
  (``ftc_analysis.closed_loop``, what a campaign runs), the same loop over the cores' Python
  interface one call per core and tick (``headless.tick_loop``, what the nodes do), and the
  interpreted baseline: that loop with ``NUMBA_DISABLE_JIT=1`` (every core as plain Python,
  in a subprocess, over ``--interpreted-duration`` s); the ``paper_explicit`` method's
  open-loop replay of the observer (compiled), the momentum residual (numba) and a whole
  ``run_one`` (two closed loops: ``paper_implicit`` and ``robust``, the replay, the momentum
  residual and the scoring); ``--repeats`` times, median (min-max);
* **runs per minute** of ``ftc_campaign.methods.run_one`` (a full campaign run: loop, replay,
  momentum, scoring) serially in this process, on the first ``--runs`` runs of the
  ``smoke`` set;
* the same runs through a local Dask cluster of ``--workers`` worker processes
  (``ftc_campaign.runner``, batches of ``--batch``), and the **Dask overhead per run**:
  ``wall × workers / runs − mean in-worker time per run`` (s of core time per run that is
  not the run itself: scheduling, transfer, result writing).  Cluster start-up is timed apart.

    python bench/campaign_throughput.py
    python bench/campaign_throughput.py --duration 10 --runs 8 --workers 2
    python bench/campaign_throughput.py --plant mujoco   # the smoke runs on the MuJoCo plant

``--plant mujoco`` runs the smoke runs (serial and Dask) on the MuJoCo plant, every extra term
off (a set's ``plants`` entry ``{plant: mujoco}``): headless takes the per-tick loop there.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from ftc_analysis import headless  # noqa: E402
from ftc_campaign import methods, momentum, runner, sets  # noqa: E402

from benchinfo import machine_info, write_results  # noqa: E402

INTERPRETED = r"""
import json, sys
from ftc_analysis import headless
from ftc_campaign import methods, sets
spec = sets.load("paper").runs[0]
ov = methods.overrides_for(spec)
ov["puma_sim"]["duration"] = float(sys.argv[1])
s = headless.run(headless.Scenario.load(None, ov), compiled=False)
print(json.dumps(s.wall_time / len(s.t) * 1e6))
"""


def interpreted_cost(duration: float) -> float:
    """µs per tick of headless.tick_loop with NUMBA_DISABLE_JIT=1 (a subprocess)."""
    import json
    import os
    import subprocess

    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    out = subprocess.run(
        [sys.executable, "-c", INTERPRETED, str(duration)],
        env=env, capture_output=True, text=True, check=True,
    )  # fmt: skip
    return float(json.loads(out.stdout.strip().splitlines()[-1]))


def stage_costs(duration, repeats, interpreted_duration):
    spec = sets.load("paper").runs[0]
    ov = methods.overrides_for(spec)
    ov["puma_sim"]["duration"] = duration
    out = {
        "loop_compiled": [],
        "loop_per_tick_calls": [],
        "loop_interpreted": [],
        "paper_explicit_replay": [],
        "momentum": [],
        "run_one_total": [],
    }
    for _ in range(repeats):
        sc = headless.Scenario.load(None, ov)
        s = headless.run(sc)
        n = len(s.t)
        out["loop_compiled"].append(s.wall_time / n * 1e6)
        b = headless.run(headless.Scenario.load(None, ov), compiled=False)
        out["loop_per_tick_calls"].append(b.wall_time / n * 1e6)
        out["loop_interpreted"].append(interpreted_cost(interpreted_duration))
        t0 = time.perf_counter()
        methods.replay(sc, s, methods.METHODS["paper_explicit"]["overrides"])
        out["paper_explicit_replay"].append((time.perf_counter() - t0) / n * 1e6)
        t0 = time.perf_counter()
        momentum.residual(s.y, s.x2_hat, s.tau, 1e-3)
        out["momentum"].append((time.perf_counter() - t0) / n * 1e6)
        t0 = time.perf_counter()
        methods.run_one(sets.RunSpec(**{**spec.as_dict(), "duration": duration}), (5.0, 5.0, 5.0))
        out["run_one_total"].append((time.perf_counter() - t0) / n * 1e6)
    return {
        k: {"median": statistics.median(v), "min": min(v), "max": max(v), "unit": "us/tick"}
        for k, v in out.items()
    }, n


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--duration", type=float, default=20.0, help="s simulated per stage run")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument(
        "--interpreted-duration", type=float, default=1.0, help="s simulated, interpreted loop"
    )
    ap.add_argument("--runs", type=int, default=8, help="smoke runs for runs/min and Dask")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--batch", type=int, default=2)
    ap.add_argument("--out", type=Path, help="JSON output (default bench/results/...)")
    ap.add_argument(
        "--plant", choices=("builtin", "mujoco"), default="builtin", help="the smoke runs' plant"
    )
    a = ap.parse_args(argv)
    machine = machine_info()
    # numba caches loaded, nothing compiled inside the timings.
    methods.run_one(sets.RunSpec(**{**sets.load("paper").runs[0].as_dict(), "duration": 0.1}))
    costs, ticks = stage_costs(a.duration, a.repeats, a.interpreted_duration)
    print(f"per tick per core ({ticks} ticks, {a.repeats} repeats, median (min-max)):")
    for k, v in costs.items():
        print(f"  {k:20s} {v['median']:8.1f} us  ({v['min']:.1f}-{v['max']:.1f})")
    loop20 = costs["loop_compiled"]["median"] * 20000 / 1e6
    print(f"  the 20 s paper run's closed loop: {loop20:.2f} s (target 0.1 s)")

    smoke = sets.load("smoke")
    specs = smoke.runs[: a.runs]
    if a.plant != "builtin":
        specs = [
            dataclasses.replace(s, plant=a.plant, plant_overrides=(("plant", a.plant),))
            for s in specs
        ]
    thr = {k: (5.0, 5.0, 5.0) for k in smoke.sensors}
    t0 = time.perf_counter()
    rows = runner.run_batch(specs, thr)
    serial_wall = time.perf_counter() - t0
    serial_rate = len(specs) / serial_wall * 60.0
    in_run = float(np.mean([r["wall_s"] for r in rows]))
    print(
        f"serial, plant {a.plant}: {len(specs)} smoke runs of {smoke.duration:g} s in "
        f"{serial_wall:.1f} s = "
        f"{serial_rate:.1f} runs/min ({in_run:.2f} s per run)"
    )

    from dask.distributed import as_completed

    t0 = time.perf_counter()
    client, cluster = runner.make_client(None, a.workers)
    client.submit(
        methods.run_one, sets.RunSpec(**{**specs[0].as_dict(), "duration": 0.1})
    ).result()
    startup = time.perf_counter() - t0
    t0 = time.perf_counter()
    futs = [
        client.submit(runner.run_batch, b, thr, pure=False) for b in runner.batches(specs, a.batch)
    ]
    drows = [r for f in as_completed(futs) for r in f.result()]
    dask_wall = time.perf_counter() - t0
    client.close()
    cluster.close()
    d_in_run = float(np.mean([r["wall_s"] for r in drows]))
    overhead = dask_wall * a.workers / len(specs) - d_in_run
    dask_rate = len(specs) / dask_wall * 60.0
    print(
        f"dask, {a.workers} workers: {len(specs)} runs in {dask_wall:.1f} s = {dask_rate:.1f} "
        f"runs/min ({d_in_run:.2f} s per run in the worker); overhead {overhead:.3f} s of core "
        f"time per run; cluster start-up and first task {startup:.1f} s"
    )
    std_runs = len(sets.load("standard").runs)
    eta = std_runs / dask_rate * sets.load("standard").duration / smoke.duration
    print(f"standard ({std_runs} runs of 10 s) at this rate: about {eta:.0f} min")
    figures = {
        "command": "python bench/campaign_throughput.py " + " ".join(argv or sys.argv[1:]),
        "duration_s": a.duration,
        "interpreted_duration_s": a.interpreted_duration,
        "ticks": ticks,
        "per_tick_us": costs,
        "paper_run_loop_s": loop20,
        "plant": a.plant,
        "serial": {"runs": len(specs), "wall_s": serial_wall, "runs_per_min": serial_rate},
        "dask": {
            "workers": a.workers,
            "batch": a.batch,
            "runs": len(specs),
            "wall_s": dask_wall,
            "runs_per_min": dask_rate,
            "in_worker_s_per_run": d_in_run,
            "overhead_core_s_per_run": overhead,
            "startup_s": startup,
        },
        "standard_estimate_min": eta,
    }
    name = "campaign_throughput" + ("" if a.plant == "builtin" else f"_{a.plant}")
    path = write_results(name, figures, machine, a.out)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
