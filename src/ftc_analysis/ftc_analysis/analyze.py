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

The scenario is the one recorded in the bag (the parameter file the run's nodes were given,
``--set`` overrides included), unless ``--scenario`` names another; the summary says which,
and ``<out>/scenario.yaml`` is a copy of it.  The summary and ``bag_metrics.json`` also
report the ticks missing per topic (the series are paired by stamps: a missing tick is left
out, never shifted onto its neighbour) and the messages that could not be decoded (skipped).
A bad ``--replay`` is refused before the bag is read.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

from ftc_analysis import figures, metrics, report
from ftc_analysis.bag_series import BagError, scenario_of_bag, series_from_bag
from ftc_common.exit_codes import EXIT_OK, EXIT_USAGE
from ftc_common.parameters import parse_value

#: Metrics of the observers, compared between the recorded run and a replay.
OBSERVER_METRICS = (
    "rms_velocity_error",
    "rms_uncertainty_error_pre",
    "rms_fault_error_post",
    "rms_fault_estimate_pre",
    "flagged_joints",
    "false_alarm_joints",
    "onset_error",
    "flag_delay",
)


def parse_args(argv=None):
    ap = argparse.ArgumentParser(prog="analyze_bag", description=__doc__.split("\n\n")[0])
    ap.add_argument("bag", type=Path, help="rosbag2 directory of a run of this graph")
    ap.add_argument("--out", type=Path, help="output folder (default results/<bag name>)")
    ap.add_argument(
        "--scenario",
        type=Path,
        default=None,
        help="scenario file to analyse the bag with (default: the one recorded in the bag, "
        "else the paper's)",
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
        out[name] = parse_value(value)
    return out


def replay_pipeline(scenario=None, overrides: dict | None = None, label: str | None = None):
    """The observer core of ``scenario`` with ``overrides``; ValueError naming a bad one
    (and the scenario as ``label``, if given, rather than its path)."""
    from ftc_analysis.headless import Scenario
    from ftc_observers import pipeline as obs

    try:
        sc = Scenario.load(scenario, {"ftc_observers": dict(overrides or {})})
        return obs.ObserverPipeline(obs.params_from_values(sc.observer))
    except (ValueError, TypeError) as err:
        text = str(err).replace(str(scenario), label) if label and scenario else str(err)
        raise ValueError(f"--replay: {text}") from None


def replay(series, scenario=None, overrides: dict | None = None):
    """The recorded run's measurements and torques through an observer with ``overrides``.

    Returns a copy of ``series`` whose estimates are the replayed observer's.  The observer
    needs every tick's measurement and the torque before it: a series with missing ticks is
    refused (ValueError).
    """
    pipe = replay_pipeline(scenario, overrides)
    y, tau, t = series.y, series.tau, series.t
    missing = series.info.get("grid_ticks", len(t)) - len(t) if series.info else 0
    if missing:
        raise ValueError(
            f"--replay needs every tick; the bag misses {missing} (see the gaps above)"
        )
    ests = [pipe.reset(tuple(y[0]), float(t[0]))]
    for k in range(1, len(t)):
        ests.append(pipe.update(tuple(y[k]), tuple(tau[k - 1]), float(t[k])))
    field = lambda name: np.array([getattr(e, name) for e in ests], dtype=float)  # noqa: E731
    t0, d = pipe.t0, pipe.diag
    info = {**(series.info or {}), "flag_time": [f + t0 for f in d.flag_time]}
    info["flag_time_source"] = "replay"
    info["actuator_flag_time"] = [f + t0 for f in d.actuator_flag_time] if pipe.robust else None
    info["actuator_onset"] = list(ests[-1].actuator_detection_time) if pipe.robust else None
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
        info=info,
    )


#: The series :func:`compare_headless` compares (the last two when the bag records them).
COMPARED = (
    "q", "qd", "y", "x2_hat", "delta_hat", "fault_hat", "tau", "fault", "torque_fault_hat",
    "actuator_status",
)  # fmt: skip


def compare_headless(series, scenario=None) -> dict:
    """Largest |difference| between the recorded run and the same scenario run headless.

    The headless run gets the recorded run's controller mode (``series.mode``), fault onset,
    duration and the trajectories sent to the controller, each at the tick it took effect
    (``series.info["trajectories"]``); every other parameter comes from ``scenario``.
    """
    from ftc_analysis import headless

    overrides = {"ftc_controller": {"mode": series.mode}}
    if np.isfinite(series.fault_onset):
        overrides["fault_injector"] = {"arm_on_start": True, "fault.onset": series.fault_onset}
    else:
        overrides["fault_injector"] = {"arm_on_start": False}
    sc = headless.Scenario.load(scenario, overrides)
    h = headless.run(
        sc,
        duration=float(series.t[-1] - series.t[0]),
        trajectories=series.info.get("trajectories"),
    )
    if not len(h.t) or h.t[0] != series.t[0]:
        raise ValueError("the bag's ticks are not the headless run's (another start?)")
    # Tick by tick, on the ticks both runs have (a tick missing from the bag is left out).
    index = {t: i for i, t in enumerate(h.t)}
    if any(t not in index for t in series.t[:-1]):
        raise ValueError("the bag's ticks are not the headless run's (another rate?)")
    pairs = [(i, index[t]) for i, t in enumerate(series.t) if t in index]
    ours = np.array([i for i, _ in pairs], dtype=int)
    theirs = np.array([j for _, j in pairs], dtype=int)
    names = COMPARED
    if not np.isfinite(series.torque_fault_hat).all():  # a bag without the actuator view
        names = COMPARED[:-2]
    return {
        name: float(np.abs(getattr(series, name)[ours] - getattr(h, name)[theirs]).max())
        for name in names
    } | {"ticks_compared": len(pairs)}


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
    n = report.joint_count(*rows.values())
    out = [
        f"| metric (joints {report.joints_label(n)}) | " + " | ".join(labels) + " |",
        "|---|" + "---|" * len(labels),
    ]
    for name in OBSERVER_METRICS:
        cells = [
            "not recorded"
            if name == "flag_delay" and not rows[lab].get("flag_time_recorded")
            else _fmt(rows[lab].get(name))
            for lab in labels
        ]
        out.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(out)


def data_report(info: dict) -> list[str]:
    """Lines of the summary on what the bag lacks: gaps and unreadable messages per topic."""
    lines = []
    for topic, g in info.get("gaps", {}).items():
        parts = []
        if g["missing"]:
            first = ", ".join(f"{t:.3f}" for t in g["first_missing_s"])
            more = ", ..." if g["missing"] > len(g["first_missing_s"]) else ""
            parts.append(f"{g['missing']} ticks missing (at {first}{more} s)")
        if g["unpaired"]:
            parts.append(f"{g['unpaired']} messages belong to no tick")
        if g["duplicates"]:
            parts.append(f"{g['duplicates']} duplicate stamps")
        lines.append(f"  gaps: {topic}: " + "; ".join(parts))
    mismatches = info.get("parameter_mismatches", [])
    if mismatches:
        lines.append(
            "  WARNING: the run's nodes declared other values than this scenario's: "
            + ", ".join(f"{n}.{k} {d!r} (scenario {u!r})" for n, k, d, u in mismatches)
        )
    for topic, u in info.get("unreadable", {}).items():
        first = u["first"]
        lines.append(
            f"  unreadable: {topic}: {u['count']} messages skipped (first at log time "
            f"{first['log_time_ns'] * 1e-9:.6f} s: {first['reason']})"
        )
    return lines


def main(argv=None) -> int:
    args = parse_args(argv)
    out = args.out or Path("results") / args.bag.name
    with tempfile.TemporaryDirectory() as tmp:
        return _main(args, out, Path(tmp))


def _main(args, out: Path, tmp: Path) -> int:
    from ftc_analysis.bag_series import load_scenario

    try:
        overrides = parse_overrides(args.replay)
        text, source = scenario_of_bag(args.bag, args.scenario)
        scenario = tmp / "scenario.yaml"
        scenario.write_text(text)
        sc, _ = load_scenario(args.bag, scenario)
        sc.path = source
        if overrides:
            replay_pipeline(scenario, overrides, f"the scenario {source}")  # before reading
        s = series_from_bag(args.bag, None, args.mode, sc)
    except (BagError, ValueError, OSError) as err:
        print(f"analyze_bag: {err}", file=sys.stderr)
        return EXIT_USAGE
    m = metrics.of_series(s)
    m["saturation_counts"] = s.info["saturation_counts"]
    info = s.info
    missing = info["grid_ticks"] - info["ticks"]
    print(
        f"{args.bag}: {info['ticks']} ticks, {s.t[-1]:.3f} s simulated"
        + (f" ({missing} of {info['grid_ticks']} ticks incomplete, left out)" if missing else "")
    )
    print(f"  scenario: {source}; plant: {info['plant']}")
    for line in data_report(info):
        print(line)
    print(report.results_table({s.mode: m}, None))
    result = {
        "bag": str(args.bag),
        "scenario": source,
        "ticks": info["ticks"],
        "grid_ticks": info["grid_ticks"],
        "counts": info["counts"],
        "gaps": info["gaps"],
        "unreadable": info["unreadable"],
        "parameter_mismatches": [
            {"node": n, "name": k, "declared": d, "scenario": u}
            for n, k, d, u in info["parameter_mismatches"]
        ],
        "metrics": m,
    }
    if overrides:
        try:
            r = replay(s, scenario, overrides)
        except ValueError as err:
            print(f"analyze_bag: {err}", file=sys.stderr)
            return EXIT_USAGE
        rm = metrics.of_series(r)
        print(f"\nObservers on identical recorded data ({s.info['ticks']} ticks):")
        print(comparison_table({"recorded": m, r.mode: rm}))
        result["replay"] = {"overrides": overrides, "metrics": rm}
    if args.compare_headless:
        try:
            diff = compare_headless(s, scenario)
        except ValueError as err:
            print(f"analyze_bag: {err}", file=sys.stderr)
            return EXIT_USAGE
        print(
            f"\nGraph vs headless, same scenario, {diff['ticks_compared']} ticks: largest "
            "|difference| "
            + ", ".join(f"{k} {v:.3g}" for k, v in diff.items() if k != "ticks_compared")
        )
        result["headless_difference"] = diff
    out.mkdir(parents=True, exist_ok=True)
    (out / "scenario.yaml").write_text(text)
    (out / "bag_metrics.json").write_text(json.dumps(result, indent=2))
    paths = [] if args.no_figures else figures.write_all({s.mode: s}, out / "figures")
    print(
        f"\nwrote {out / 'bag_metrics.json'}"
        + (f" and {len(paths)} figures in {out / 'figures'}" if paths else "")
    )
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
