"""analyze_bag: metrics and figures of a recorded run, and offline replay of its observers.

    python -m ftc_analysis.analyze bags/<run> [--out results/<run>]
    python -m ftc_analysis.analyze bags/<run> --replay scheme=explicit
    python -m ftc_analysis.analyze bags/<run> --replay alpha=20 lambda=10
    python -m ftc_analysis.analyze bags/<run> --compare-headless

The first form computes the same metrics and figures as the headless run
(:mod:`ftc_analysis.metrics`, :mod:`ftc_analysis.figures`) from the bag.  ``--replay``
feeds the recorded measurements and torques, tick by tick, through the observer core
(:class:`ftc_observers.pipeline.ObserverPipeline`) with the scenario's observer parameters
changed as given, and compares its estimates with the recorded ones on identical data.
(The replay is open loop: the recorded torques were computed from the recorded
estimates, so tracking figures are those of the recorded run.)  ``--compare-headless``
runs the same scenario without ROS (same mode, fault onset and duration) and prints the
largest difference between the two runs' trajectories: in lockstep it should be zero.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

import numpy as np
import yaml

from ftc_analysis import figures, metrics, report
from ftc_analysis.bag_series import BagError, series_from_bag

#: Metrics of the observers, compared between the recorded run and a replay.
OBSERVER_METRICS = (
    "rms_velocity_error",
    "rms_uncertainty_error_pre",
    "rms_fault_error_post",
    "rms_fault_estimate_pre",
    "flagged_joints",
    "false_alarm_joints",
    "detection_delay",
)


def parse_args(argv=None):
    ap = argparse.ArgumentParser(prog="analyze_bag", description=__doc__.split("\n\n")[0])
    ap.add_argument("bag", type=Path, help="rosbag2 directory of a run of this graph")
    ap.add_argument("--out", type=Path, help="output folder (default results/<bag name>)")
    ap.add_argument(
        "--scenario",
        type=Path,
        default=None,
        help="scenario file the run used (default: the paper's)",
    )
    ap.add_argument("--mode", default=None, help="label of the run (default: from the bag)")
    ap.add_argument(
        "--replay",
        nargs="+",
        metavar="NAME=VALUE",
        help="replay the observers with these ftc_observers parameters changed",
    )
    ap.add_argument(
        "--compare-headless",
        action="store_true",
        help="rerun the scenario headless and compare the trajectories",
    )
    ap.add_argument("--no-figures", action="store_true")
    return ap.parse_args(argv)


def parse_overrides(items) -> dict:
    out = {}
    for item in items or ():
        name, sep, value = item.partition("=")
        if not sep or not name:
            raise ValueError(f"--replay takes NAME=VALUE, got {item!r}")
        out[name] = yaml.safe_load(value)
    return out


def replay(series, scenario=None, overrides: dict | None = None):
    """The recorded run's measurements and torques through an observer with ``overrides``.

    Returns a copy of ``series`` whose estimates are the replayed observer's.
    """
    from ftc_analysis.headless import Scenario
    from ftc_observers import pipeline as obs

    sc = Scenario.load(scenario, {"ftc_observers": dict(overrides or {})})
    pipe = obs.ObserverPipeline(obs.params_from_values(sc.observer))
    y, tau, t = series.y, series.tau, series.t
    ests = [pipe.reset(tuple(y[0]), float(t[0]))]
    for k in range(1, len(t)):
        ests.append(pipe.update(tuple(y[k]), tuple(tau[k - 1]), float(t[k])))
    field = lambda name: np.array([getattr(e, name) for e in ests], dtype=float)  # noqa: E731
    return dataclasses.replace(
        series,
        mode=f"replay({', '.join(f'{k}={v}' for k, v in (overrides or {}).items())})",
        x1_hat=field("x1_hat"),
        x2_hat=field("x2_hat"),
        delta_hat=field("delta_hat"),
        fault_hat=field("fault_hat"),
        z_eq=field("z_eq"),
        status=np.array([e.status for e in ests], dtype=int),
        detection_time=np.array(ests[-1].detection_time, dtype=float),
        learning=np.array([e.learning for e in ests], dtype=bool),
    )


def compare_headless(series, scenario=None) -> dict:
    """Largest |difference| between the recorded run and the same scenario run headless.

    The headless run gets the recorded run's controller mode (``series.mode``), fault onset
    and duration; every other parameter comes from ``scenario``.
    """
    from ftc_analysis import headless

    overrides = {"ftc_controller": {"mode": series.mode}}
    if np.isfinite(series.fault_onset):
        overrides["fault_injector"] = {"arm_on_start": True, "fault.onset": series.fault_onset}
    else:
        overrides["fault_injector"] = {"arm_on_start": False}
    sc = headless.Scenario.load(scenario, overrides)
    n = len(series.t)
    h = headless.run(sc, duration=(n - 1) * (series.t[1] - series.t[0]))
    m = min(n - 1, len(h.t))
    if not np.array_equal(series.t[:m], h.t[:m]):
        raise ValueError("the bag's ticks are not the headless run's (another rate?)")
    return {
        name: float(np.abs(getattr(series, name)[:m] - getattr(h, name)[:m]).max())
        for name in ("q", "qd", "y", "x2_hat", "delta_hat", "fault_hat", "tau", "fault")
    } | {"ticks_compared": m}


def _fmt(v):
    if isinstance(v, list):
        return (
            " / ".join(
                "-" if x is None else (f"{x:.3g}" if isinstance(x, float) else str(x)) for x in v
            )
            if v and not isinstance(v[0], int)
            else str(v)
        )
    return str(v)


def comparison_table(rows: dict) -> str:
    """Markdown table of OBSERVER_METRICS, one column per run label."""
    labels = list(rows)
    out = [
        "| metric (joints 1 / 2 / 3) | " + " | ".join(labels) + " |",
        "|---|" + "---|" * len(labels),
    ]
    for name in OBSERVER_METRICS:
        out.append(f"| {name} | " + " | ".join(_fmt(rows[lab].get(name)) for lab in labels) + " |")
    return "\n".join(out)


def main(argv=None) -> int:
    args = parse_args(argv)
    out = args.out or Path("results") / args.bag.name
    try:
        overrides = parse_overrides(args.replay)
        from ftc_analysis.headless import Scenario

        sc = Scenario.load(args.scenario)
        s = series_from_bag(args.bag, sc.plant["uncertainty_scale"], args.mode)
    except (BagError, ValueError, FileNotFoundError) as err:
        print(f"analyze_bag: {err}", file=sys.stderr)
        return 2
    m = metrics.of_series(s)
    print(f"{args.bag}: {s.info['ticks']} ticks, {s.t[-1]:.3f} s simulated")
    print(report.results_table({s.mode: m}, {s.mode: float("nan")}))
    result = {
        "bag": str(args.bag),
        "ticks": s.info["ticks"],
        "counts": s.info["counts"],
        "metrics": m,
    }
    if overrides:
        try:
            r = replay(s, args.scenario, overrides)
        except ValueError as err:
            print(f"analyze_bag: {err}", file=sys.stderr)
            return 2
        rm = metrics.of_series(r)
        print(f"\nObservers on identical recorded data ({s.info['ticks']} ticks):")
        print(comparison_table({"recorded": m, r.mode: rm}))
        result["replay"] = {"overrides": overrides, "metrics": rm}
    if args.compare_headless:
        try:
            diff = compare_headless(s, args.scenario)
        except ValueError as err:
            print(f"analyze_bag: {err}", file=sys.stderr)
            return 2
        print(
            f"\nGraph vs headless, same scenario, {diff['ticks_compared']} ticks: largest "
            "|difference| "
            + ", ".join(f"{k} {v:.3g}" for k, v in diff.items() if k != "ticks_compared")
        )
        result["headless_difference"] = diff
    out.mkdir(parents=True, exist_ok=True)
    (out / "bag_metrics.json").write_text(json.dumps(result, indent=2))
    paths = [] if args.no_figures else figures.write_all({s.mode: s}, out / "figures")
    print(
        f"\nwrote {out / 'bag_metrics.json'}"
        + (f" and {len(paths)} figures in {out / 'figures'}" if paths else "")
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
