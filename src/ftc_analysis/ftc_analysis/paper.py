"""The paper's scenario headless, in each mode, with its results table, figures and report.

    python -m ftc_analysis.paper [--out results/paper] [--scenario FILE | --robot NAME]
                                [--modes ctc ctc_nn ftc]
                                [--pretrain SECONDS [--pretrain-k K]] [--set NODE.NAME=VALUE ...]

Runs the scenario file's loop (:mod:`ftc_analysis.headless`) once per controller mode,
prints a progress line per mode and the results table, and writes ``report.md``,
``metrics.json`` and the PNG figures into ``--out``.

``--pretrain N`` adds the pre-trained variant: first the scenario's normal operation
(fault injector not armed, controller ``--pretrain-mode``) runs for N s with NN learning
on from ``learning_start`` to N s and the observer gain ``--pretrain-k``; its weights are
saved to ``<out>/nn_weights.npz`` (``ObserverPipeline.save_weights``); then every mode
runs again with ``ftc_observers.weights_file`` set to that file (frozen from the start, so
the diagnosis calibrates on [0.5 s, 2.5 s)).  The report puts both variants side by side;
its figures go to ``<out>/pretrained/``.  The graph runs the same file with the observer
parameter override ``weights_file:=<out>/nn_weights.npz``.

``--robot NAME`` runs the shipped scenario of the arm_model robot NAME
(``scenarios/NAME_scenario.yaml``, the paper's for puma560_3dof:
:func:`ftc_analysis.headless.scenario_for`).

``--set ftc_observers.nn_k=[3,3,3]`` overrides a scenario parameter (the value is read as
YAML; a node the scenario does not have is refused) in every run, to measure a
configuration with the same command.

Exit status 1 if a target is not met (targets are judged on the paper-as-printed in-run
learning variant; the report says which rows), 0 otherwise.
"""

from __future__ import annotations

import argparse
import shlex
import sys
import time
from pathlib import Path

from ftc_analysis import figures, headless, metrics, report
from ftc_common import parameters
from ftc_common.exit_codes import EXIT_FAILED, EXIT_OK, EXIT_USAGE


def parse_args(argv=None):
    ap = argparse.ArgumentParser(prog="paper_report", description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default="results/paper", help="output directory")
    ap.add_argument("--scenario", default=None, help="scenario YAML (default: the paper's)")
    ap.add_argument(
        "--robot",
        metavar="NAME",
        help="the shipped scenario of the arm_model robot NAME: scenarios/NAME_scenario.yaml "
        "(the paper's for puma560_3dof); not with --scenario",
    )
    ap.add_argument("--modes", nargs="+", default=list(report.MODES), choices=report.MODES)
    ap.add_argument(
        "--duration",
        type=float,
        default=None,
        help="simulated seconds (default: the scenario's puma_sim.duration)",
    )
    ap.add_argument("--no-figures", action="store_true", help="skip the PNGs")
    ap.add_argument(
        "--pretrain",
        type=float,
        default=0.0,
        metavar="SECONDS",
        help="also run the pre-trained variant: N s of fault-free learning first",
    )
    ap.add_argument(
        "--pretrain-k",
        type=float,
        default=3.0,
        metavar="K",
        help="NN observer gain k (1/s) of the pre-training run (default 3)",
    )
    ap.add_argument(
        "--pretrain-mode",
        default="ctc_nn",
        choices=report.MODES,
        help="controller mode of the pre-training run (default ctc_nn)",
    )
    ap.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="NODE.NAME=VALUE",
        help="override a scenario parameter in every run (value read as YAML)",
    )
    args = ap.parse_args(argv)
    if args.robot is not None:
        if args.scenario is not None:
            ap.error("give --robot or --scenario, not both")
        try:
            args.scenario = str(headless.scenario_for(args.robot))
        except ValueError as err:
            ap.error(str(err))
    return args


class Refused(ValueError):
    """A command line the report cannot run: said in one line, exit ``EXIT_USAGE``, before
    any run."""


def parse_sets(items) -> dict:
    """``["ftc_observers.nn_k=[3,3,3]"]`` -> {"ftc_observers": {"nn_k": [3, 3, 3]}}
    (``ftc_common.parameters.parse_sets`` against the scenario's nodes); a bad item is
    :class:`Refused`."""
    try:
        return parameters.parse_sets(items, headless.NODE_TABLES)
    except ValueError as err:
        raise Refused(str(err)) from None


def _merge(base: dict, extra: dict) -> dict:
    out = {k: dict(v) for k, v in base.items()}
    for node, vals in extra.items():
        out.setdefault(node, {}).update(vals)
    return out


def injected_fault(scenario, overrides: dict) -> dict:
    """The scenario's fault as :func:`ftc_analysis.metrics.of_series` takes it (what the
    isolation is judged against), {} if the injector is not armed."""
    inj = headless.Scenario.load(scenario, overrides).injector
    if not inj["arm_on_start"]:
        return {}
    return {
        "fault_shape": inj["fault.shape"],
        "fault_joints": list(inj["fault.joints"]),
        "fault_magnitude": list(inj["fault.magnitude"]),
    }


def run_modes(args, overrides: dict, label: str):
    runs, by_mode, wall = {}, {}, {}
    fault = injected_fault(args.scenario, overrides)
    method = headless.Scenario.load(args.scenario, overrides).observer["method"]
    for mode in args.modes:
        t0 = time.perf_counter()
        s = headless.run_mode(mode, args.scenario, args.duration, overrides)
        total = time.perf_counter() - t0
        m = metrics.of_series(s, **fault)
        blank = [None] * s.q.shape[1]  # a blank per joint
        m["observer_method"] = method
        m["saturation_counts"] = s.info["saturation_counts"]
        m["diverged"] = s.info["diverged"]
        m["wall_time_loop_s"], m["wall_time_total_s"] = s.wall_time, total
        runs[mode], by_mode[mode], wall[mode] = s, m, s.wall_time
        print(
            f"{label}{mode:>6}: {s.t[-1] + (s.t[1] - s.t[0]):.1f} s simulated in "
            f"{s.wall_time:.2f} s (loop; {total:.2f} s with setup and evaluation); RMS error "
            f"fault active {report._joints(m['rms_error_post'])} rad; NN error / RMS Δ "
            f"learning {report._joints(m.get('rel_uncertainty_error_learning', blank), '{:.2f}')}"
            f", frozen {report._joints(m.get('rel_uncertainty_error_frozen', blank), '{:.2f}')}",
            flush=True,
        )
    return runs, by_mode, wall


def pretrain(args, overrides: dict, weights: Path):
    """The normal-operation training run; returns (series, metrics) and writes ``weights``."""
    sc = headless.Scenario.load(args.scenario, overrides)
    start = sc.observer["learning_start"]
    if not args.pretrain > start:
        raise Refused(f"--pretrain {args.pretrain:g} must exceed learning_start {start:g} s")
    ov = _merge(
        overrides,
        {
            "fault_injector": {"arm_on_start": False},
            "ftc_observers": {
                "learning_duration": args.pretrain - start,
                "weights_file": "",
                # One gain per joint, as many as the scenario's own list has.
                "nn_k": [args.pretrain_k] * len(sc.observer["nn_k"]),
            },
        },
    )
    weights.parent.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    s = headless.run_mode(
        args.pretrain_mode, args.scenario, args.pretrain, ov, save_weights=weights
    )
    m = metrics.of_series(s)
    m["wall_time_loop_s"] = s.wall_time
    print(
        f"pretrain: {args.pretrain:g} s of normal operation ({args.pretrain_mode}, k = "
        f"{args.pretrain_k:g} 1/s, learning {start:g}-{args.pretrain:g} s) in "
        f"{time.perf_counter() - t0:.1f} s; NN error / RMS Δ over the second half of the "
        f"learning {report._joints(m['rel_uncertainty_error_learning'], '{:.2f}')}; "
        f"weights -> {weights}",
        flush=True,
    )
    return s, m


def main(argv=None) -> int:
    """Every mode headless, the report and figures; EXIT_FAILED if a target is not met,
    EXIT_USAGE (one line) for a command line it cannot run."""
    try:
        return _report(argv)
    except Refused as err:
        print(f"paper_report: {err}", file=sys.stderr)
        return EXIT_USAGE


def _report(argv) -> int:
    args = parse_args(argv)
    command = " ".join(
        ["python -m ftc_analysis.paper", shlex.join(sys.argv[1:] if argv is None else argv)]
    ).strip()
    sets = parse_sets(args.set)
    sc = headless.Scenario.load(args.scenario, sets)
    if args.pretrain and sc.observer["method"] != "paper":
        raise Refused(
            "--pretrain trains the paper method's in-run NN (method robust loads a network "
            "trained once: bench/diagnosis_refit.py); add --set ftc_observers.method=paper"
        )
    scenario = str(sc.path)
    runs, by_mode, wall = run_modes(args, sets, "")
    rows = metrics.targets(by_mode)
    paths = [] if args.no_figures else figures.write_all(runs, args.out)
    pre = None
    if args.pretrain:
        weights = Path(args.out).resolve() / "nn_weights.npz"
        s_train, m_train = pretrain(args, sets, weights)
        runs_p, by_mode_p, wall_p = run_modes(
            args, _merge(sets, {"ftc_observers": {"weights_file": str(weights)}}), "pretrained "
        )
        paths_p = []
        if not args.no_figures:
            paths_p = figures.write_all(runs_p, Path(args.out) / "pretrained")
            paths_p.append(
                figures.uncertainty(
                    s_train,
                    Path(args.out) / "pretrained" / "fig2_pretraining.png",
                    note=", pre-training run",
                )
            )
        pre = {
            "seconds": args.pretrain,
            "k": args.pretrain_k,
            "mode": args.pretrain_mode,
            "weights": str(weights),
            "train": m_train,
            "metrics": by_mode_p,
            "targets": metrics.targets(by_mode_p),
            "wall": wall_p,
            "figures": paths_p,
        }
    path = report.write(args.out, by_mode, rows, wall, paths, command, scenario, pretrained=pre)
    print()
    print(report.results_table(by_mode, wall))
    print()
    print(report.targets_table(rows))
    if pre:
        print("\npre-trained variant:\n")
        print(report.results_table(pre["metrics"], pre["wall"]))
        print()
        print(report.targets_table(pre["targets"]))
    print()
    print(report.claims_table(by_mode, pre))
    n_fig = len(paths) + (len(pre["figures"]) if pre else 0)
    print(f"\nwrote {path}, {path.parent / 'metrics.json'} and {n_fig} figures")
    return EXIT_OK if all(r[4] for r in rows) else EXIT_FAILED


if __name__ == "__main__":
    sys.exit(main())
