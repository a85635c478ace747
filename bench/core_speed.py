#!/usr/bin/env python3
"""Speed of the cores on the PUMA preset: compiled plant tick, closed loop, per-tick calls.

What is measured (one process, no ROS; the paper scenario, robot ``puma560_3dof``):

* ``plant_tick_compiled``: one plant tick (10 RK4 substeps, saturation, divergence check)
  called inside a compiled loop over recorded states of the scenario (windows of 250
  ticks from t = 1 s, ten times ``--repeats`` of them) (what the
  compiled closed loop and a campaign pay per tick for the plant), µs per tick;
* ``mass_and_bias_compiled`` and ``solve_compiled``: M(q) and h(q, qd) in one call, and the
  3 x 3 solve, inside a compiled loop over the same states (the model calls of one RK4
  stage), ns per call;
* ``closed_loop``: the headless 20 s paper run (``headless.run``, the compiled loop of
  ``ftc_analysis.closed_loop``), wall time of the loop and ticks per second;
* the per-tick calls the ROS nodes make from Python, on the recorded inputs of the run
  (``bench/core_costs.py``'s replay): ``PumaPlant.step``, ``ObserverPipeline.update``
  (the scenario's observer, fault present, t = 12 s), ``FTCController.torque`` (ftc) and
  ``FaultInjector.acceleration`` (fault active), µs per call, and their sum.

Each figure is the least over ``--repeats`` windows of the per-call time (window time /
calls): on a shared machine the least is the cost without interruptions (core_costs.py
reports medians).

``--compare DIR`` measures another checkout of the project (a built colcon workspace, e.g.
a git worktree of an earlier commit) in the same sitting: ``--rounds`` rounds, each running
this script once in a fresh process on that checkout and once on this one, alternately;
per figure the best over the rounds of each (the least time: the machine's load varies
from round to round), and the ratio this / other.  The script
works on both interfaces of the cores: the 3-tuple one (``akb_model`` on tuples) and the
n-joint one (``arm_model.dynamics`` on arrays).

    python bench/core_speed.py
    python bench/core_speed.py --compare ../other-checkout --rounds 3
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from benchinfo import machine_info, write_results  # noqa: E402

#: Figures in print order: key, label, unit.
FIGURES = (
    ("plant_tick_compiled", "plant tick compiled (10 RK4 substeps)", "us"),
    ("mass_and_bias_compiled", "M(q) and h(q, qd) compiled, one call", "ns"),
    ("solve_compiled", "M^-1 b (3 x 3) compiled, one call", "ns"),
    ("closed_loop_tick", "closed loop compiled, per tick (20 s paper run)", "us"),
    ("closed_loop_ticks_per_s", "closed loop compiled, ticks per second", "1/s"),
    ("plant_step", "PumaPlant.step from Python", "us"),
    ("observer_update", "ObserverPipeline.update from Python", "us"),
    ("controller_torque", "FTCController.torque from Python", "us"),
    ("injector_acceleration", "FaultInjector.acceleration from Python", "us"),
    ("python_tick_sum", "sum of the four Python calls, one tick", "us"),
)


def _timed(fn, repeats: int, calls: int) -> float:
    """The least over ``repeats`` of fn()'s time / calls, in s."""
    per = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        per.append((time.perf_counter() - t0) / calls)
    return min(per)


def compiled_figures(sc, rec, repeats: int) -> dict:
    """The plant tick and the model calls inside compiled loops over the recorded states."""
    import numpy as np
    from numba import njit

    from puma_sim import plant as pl

    q, qd = np.array(rec.q[:-1]), np.array(rec.qd[:-1])
    tau, fault = np.array(rec.tau[:-1]), np.array(rec.fault[:-1])
    # Short windows (0.25 s of the run from t = 1 s), many of them: the least is then one
    # without an interruption on a shared machine.
    k0, k1 = rec.index(1.0), rec.index(1.25)
    q, qd, tau, fault = q[k0:k1], qd[k0:k1], tau[k0:k1], fault[k0:k1]
    ticks = q.shape[0]
    p = pl.params_from_values(dict(sc.plant))
    h, sub, scale, vmax = p.internal_step, p.substeps, p.uncertainty_scale, float(p.max_speed)
    out = {}
    if hasattr(pl, "plant_work"):  # the n-joint interface (arm_model.dynamics, arrays)
        from arm_model import dynamics as dyn

        model = p.model()
        n = q.shape[1]
        lim = np.array(p.torque_limits, dtype=float)

        @njit
        def tick_loop(model, Q, QD, TAU, F, h, sub, scale, lim, vmax, work, mwork):
            n = Q.shape[1]
            q, qd = np.empty(n), np.empty(n)
            applied, sat = np.empty(n), np.empty(n, dtype=np.bool_)
            s = 0.0
            for k in range(Q.shape[0]):
                q[:] = Q[k]
                qd[:] = QD[k]
                pl.plant_tick(
                    model, q, qd, TAU[k], F[k], h, sub, scale, lim, vmax, applied, sat, work,
                    mwork,
                )  # fmt: skip
                s += q[0]
            return s

        @njit
        def model_loop(model, Q, QD, reps):
            n = Q.shape[1]
            m, hb = np.empty((n, n)), np.empty(n)
            s = 0.0
            for _ in range(reps):
                for k in range(Q.shape[0]):
                    dyn.mass_and_bias_into(m, hb, model, Q[k], QD[k])
                    s += m[0, 1] + hb[0]
            return s

        @njit
        def solve_loop(model, Q, B, reps):
            n = Q.shape[1]
            ms = np.empty((Q.shape[0], n, n))
            for k in range(Q.shape[0]):
                dyn.mass_matrix_into(ms[k], model, Q[k])
            x, work = np.empty(n), np.empty((n, n))
            s = 0.0
            for _ in range(reps):
                for k in range(Q.shape[0]):
                    dyn.solve_into(x, ms[k], B[k], work)
                    s += x[0]
            return s

        def tick():
            tick_loop(model, q, qd, tau, fault, h, sub, scale, lim, vmax, *pl.plant_work(n))

        def mb(reps):
            return model_loop(model, q, qd, reps)

        def sv(reps):
            return solve_loop(model, q, tau, reps)

    else:  # the 3-tuple interface (akb_model on tuples)
        from puma560_model import akb_model as akb

        lim = tuple(float(x) for x in p.torque_limits)

        @njit
        def tick_loop(Q, QD, TAU, F, h, sub, scale, lim, vmax):
            s = 0.0
            for k in range(Q.shape[0]):
                q1, _, _, _, _ = pl.plant_tick(
                    (Q[k, 0], Q[k, 1], Q[k, 2]),
                    (QD[k, 0], QD[k, 1], QD[k, 2]),
                    (TAU[k, 0], TAU[k, 1], TAU[k, 2]),
                    (F[k, 0], F[k, 1], F[k, 2]),
                    h, sub, scale, lim, vmax,
                )  # fmt: skip
                s += q1[0]
            return s

        @njit
        def model_loop(Q, QD, reps):
            s = 0.0
            for _ in range(reps):
                for k in range(Q.shape[0]):
                    m, hb = akb.mass_and_bias(
                        (Q[k, 0], Q[k, 1], Q[k, 2]), (QD[k, 0], QD[k, 1], QD[k, 2])
                    )
                    s += m[1] + hb[0]
            return s

        @njit
        def solve_loop(Q, B, reps):
            ms = [akb.inertia_terms((Q[k, 0], Q[k, 1], Q[k, 2])) for k in range(Q.shape[0])]
            s = 0.0
            for _ in range(reps):
                for k in range(Q.shape[0]):
                    x = akb.solve_inertia(ms[k], (B[k, 0], B[k, 1], B[k, 2]))
                    s += x[0]
            return s

        def tick():
            tick_loop(q, qd, tau, fault, h, sub, scale, lim, vmax)

        def mb(reps):
            return model_loop(q, qd, reps)

        def sv(reps):
            return solve_loop(q, tau, reps)

    tick()
    mb(1)
    sv(1)
    reps, windows = 4, 10 * repeats
    out["plant_tick_compiled"] = _timed(tick, windows, ticks) * 1e6
    out["mass_and_bias_compiled"] = _timed(lambda: mb(reps), windows, reps * ticks) * 1e9
    out["solve_compiled"] = _timed(lambda: sv(reps), windows, reps * ticks) * 1e9
    return out


def closed_loop_figures(repeats: int) -> dict:
    from ftc_analysis import headless

    sc = headless.Scenario.load()
    headless.run(sc, 0.5)  # compiled code loaded
    walls, ticks = [], 0
    for _ in range(repeats):
        s = headless.run(headless.Scenario.load(), 20.0)
        walls.append(s.wall_time)
        ticks = s.info["ticks"]
    w = min(walls)
    return {"closed_loop_tick": w / ticks * 1e6, "closed_loop_ticks_per_s": ticks / w}


def python_figures(sc, rec, ticks: int, repeats: int) -> dict:
    import core_costs as cc

    name = sc.observer.get("method", "robust")
    variant = {"robust": "robust", "paper": "paper_implicit"}.get(name, "robust")
    if variant == "paper_implicit" and sc.observer.get("scheme") == "explicit":
        variant = "paper_explicit"
    r = {
        "plant_step": cc.bench_plant(sc, rec, 1.0, ticks, repeats),
        "observer_update": cc.bench_observer(sc, rec, variant, 12.0, ticks, repeats),
        "controller_torque": cc.bench_controller(sc, rec, "ftc", 12.0, ticks, repeats),
        "injector_acceleration": cc.bench_injector(sc, rec, 12.0, ticks, repeats),
    }
    out = {k: v["min_us"] for k, v in r.items()}
    out["python_tick_sum"] = sum(out.values())
    return out


def measure(ticks: int, repeats: int, loop_repeats: int) -> dict:
    """Every figure of :data:`FIGURES` on the checkout this process imports."""
    import core_costs as cc

    from ftc_analysis import headless

    sc = headless.Scenario.load()
    rec = cc.Recording(sc, 12.0 + ticks * 1e-3 + 0.01)
    out = compiled_figures(sc, rec, repeats)
    out.update(closed_loop_figures(loop_repeats))
    out.update(python_figures(sc, rec, ticks, repeats))
    return out


def best(key: str, values: list) -> float:
    """The best of the rounds' figures: the least time (the most ticks per second)."""
    return max(values) if key.endswith("_per_s") else min(values)


def worker_command(tree: Path, argv: list[str]) -> list[str]:
    """This script, run on the checkout ``tree`` (its .venv and install/setup.bash)."""
    script = " ".join(["python", f"'{Path(__file__).resolve()}'", *argv])
    setup = (
        f"cd '{tree}' && source .venv/bin/activate && source install/setup.bash && exec {script}"
    )
    return ["bash", "-c", setup]


def run_worker(tree: Path, argv: list[str]) -> dict:
    env = {k: v for k, v in os.environ.items() if k in ("HOME", "USER", "LANG", "TERM")}
    env["PATH"] = "/usr/local/bin:/usr/bin:/bin"
    res = subprocess.run(
        worker_command(tree, argv), env=env, capture_output=True, text=True, check=False
    )
    if res.returncode != 0:
        sys.stderr.write(res.stderr)
        raise SystemExit(f"the measurement on {tree} failed (exit {res.returncode})")
    return json.loads(res.stdout.strip().splitlines()[-1])


def show(results: dict[str, dict], names: list[str]) -> None:
    head = f"{'figure':<50} {'unit':>4} " + " ".join(f"{n:>10}" for n in names)
    if len(names) == 2:
        head += f" {'ratio':>7}"
    print(head)
    for key, label, unit in FIGURES:
        vals = [results[n].get(key, float("nan")) for n in names]
        line = f"{label:<50} {unit:>4} " + " ".join(f"{v:>10.3f}" for v in vals)
        if len(names) == 2:
            line += f" {vals[1] / vals[0]:>7.2f}"
        print(line)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--ticks", type=int, default=2000, help="calls per window (%(default)s)")
    ap.add_argument("--repeats", type=int, default=7, help="windows per figure (%(default)s)")
    ap.add_argument(
        "--loop-repeats", type=int, default=3, help="20 s closed-loop runs (%(default)s)"
    )
    ap.add_argument("--compare", type=Path, help="another built checkout to measure too")
    ap.add_argument("--rounds", type=int, default=3, help="with --compare: rounds (%(default)s)")
    ap.add_argument(
        "--label",
        default="other",
        help="with --compare: what the other checkout is (e.g. its commit), recorded instead "
        "of its path",
    )
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--out", type=Path, help="JSON output (default bench/results/core_speed.json)")
    args = ap.parse_args(argv)
    inner = ["--ticks", str(args.ticks), "--repeats", str(args.repeats)]
    inner += ["--loop-repeats", str(args.loop_repeats)]
    if args.worker:
        print(json.dumps(measure(args.ticks, args.repeats, args.loop_repeats)))
        return 0
    machine = machine_info()
    this = HERE.parent
    trees = {"this": this}
    if args.compare:
        trees = {args.label: args.compare.resolve(), "this": this}
    rounds = {name: [] for name in trees}
    for r in range(args.rounds if args.compare else 1):
        for name, tree in trees.items():
            t0 = time.perf_counter()
            if args.compare:
                rounds[name].append(run_worker(tree, ["--worker", *inner]))
            else:
                rounds[name].append(measure(args.ticks, args.repeats, args.loop_repeats))
            print(f"round {r + 1}: {name} measured in {time.perf_counter() - t0:.0f} s",
                  flush=True)  # fmt: skip
    results = {
        name: {key: best(key, [x[key] for x in runs]) for key, _, _ in FIGURES}
        for name, runs in rounds.items()
    }
    names = list(trees)
    show(results, names)
    figures = {"results": {}}
    for key, _, unit in FIGURES:
        for name in names:
            figures["results"][f"{key}_{unit}.{name}"] = results[name][key]
        if len(names) == 2:
            figures["results"][f"{key}_{unit}.ratio"] = (
                results["this"][key] / results[names[0]][key]
            )
    figures["rounds"] = rounds
    figures["settings"] = {
        "ticks": args.ticks,
        "repeats": args.repeats,
        "loop_repeats": args.loop_repeats,
        "rounds": args.rounds if args.compare else 1,
    }
    words = list(argv if argv is not None else sys.argv[1:])
    if args.compare:  # the other checkout's path is this machine's: record its label
        words = [f"<checkout of {args.label}>" if w == str(args.compare) else w for w in words]
        words = [w.replace(f"={args.compare}", f"=<checkout of {args.label}>") for w in words]
        figures["other"] = args.label
    figures["command"] = "python bench/core_speed.py " + " ".join(words)
    path = write_results("core_speed", figures, machine, args.out)
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
