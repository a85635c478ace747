"""``python -m ftc_campaign run SET [--scheduler ADDR] [--workers N] [--out DIR] [--fresh]``.

SET is a set shipped in sets/ (paper, smoke, standard, arms, ...) or a path to a YAML file of the
schema in :mod:`ftc_campaign.sets`.  Results go to ``results/campaign/<set>/``:
``runs.csv`` (one row per run), ``calibration.csv``, ``summary.json``, ``report.md`` and
``figures/``.  A rerun with the same output directory resumes, if the rows there were made
with the same inputs (``inputs.json``: the set, the code, the NN weights, the scenario);
``--fresh`` discards them and starts over.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from ftc_campaign import methods, report, runner, sets
from ftc_common.exit_codes import EXIT_OK, EXIT_USAGE


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m ftc_campaign", description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run", help="run (or resume) a scenario set and write its report")
    r.add_argument("set", help="set name (sets/<name>.yaml) or YAML path")
    r.add_argument("--scheduler", help="address of an existing Dask scheduler (tcp://host:port)")
    r.add_argument("--workers", type=int, help="local cluster: worker processes (default: cores)")
    r.add_argument("--serial", action="store_true", help="no Dask: run in this process")
    r.add_argument("--out", type=Path, help="output directory (default results/campaign/<set>)")
    r.add_argument("--batch", type=int, default=4, help="runs per Dask task (default 4)")
    r.add_argument("--limit", type=int, help="only the first N runs of the set")
    r.add_argument("--quiet", action="store_true", help="no progress bar")
    r.add_argument(
        "--fresh", action="store_true", help="discard the rows in the output directory first"
    )
    r.add_argument(
        "--methods",
        default=",".join(runner.methods.METHOD_NAMES),
        help="comma-separated methods to run (default: %(default)s)",
    )
    c = sub.add_parser("check", help="validate a scenario set and print its size")
    c.add_argument("set")
    p = sub.add_parser("report", help="rewrite summary.json and report.md from runs.csv")
    p.add_argument("set")
    p.add_argument("--out", type=Path)
    e = sub.add_parser(
        "series", help="rerun one run of a set and save its time series (.npz) for rescoring"
    )
    e.add_argument("set")
    e.add_argument("run_id", help="the run_id column of runs.csv")
    e.add_argument("--out", type=Path, help="output .npz (default <run_id>.npz)")
    a = ap.parse_args(argv)
    try:
        sset = sets.load(a.set)
    except sets.SetError as err:
        print(f"error: {err}", file=sys.stderr)
        return EXIT_USAGE
    if a.cmd == "check":
        faulty = sum(1 for s in sset.runs if s.faulty)
        print(
            f"{sset.name}: {len(sset.runs)} runs ({faulty} faulty, {len(sset.runs) - faulty} "
            f"fault-free) + {len(sset.calibration)} calibration runs"
        )
        return EXIT_OK
    if a.cmd == "series":
        return _series(sset, a.run_id, a.out)
    out = a.out or Path("results") / "campaign" / sset.name
    if a.cmd == "report":
        try:
            runner.check_names(out)
        except ValueError as err:
            print(f"error: {err}", file=sys.stderr)
            return 2
        rows = runner.read_rows(out / "runs.csv")
        cal = runner.read_rows(out / "calibration.csv")
        report.write(rows, out, sset.name, sset.description, methods.calibrate(cal))
        print(f"wrote {out / 'summary.json'} and {out / 'report.md'}")
        return EXIT_OK
    t0 = time.perf_counter()
    try:
        cal, rows, _ = runner.run_campaign(
            sset, out, a.scheduler, a.workers, a.serial, a.batch, a.limit, a.quiet,
            tuple(m for m in a.methods.split(",") if m), a.fresh,
        )  # fmt: skip
    except ValueError as err:
        print(f"error: {err}", file=sys.stderr)
        return EXIT_USAGE
    wall = time.perf_counter() - t0
    summary = report.write(rows, out, sset.name, sset.description, methods.calibrate(cal))
    print(f"{sset.name}: {len(rows)} runs in {out} ({wall:.1f} s wall this invocation)")
    blocks = [("", summary["methods"])] + [
        (f"{r}: ", per) for r, per in summary.get("robots", {}).items()
    ]
    w = 28 if len(blocks) > 1 else 15
    for label, ms in blocks:
        for m, per in ms.items():
            s = per["all"]
            d = s["flag_delay_s"]
            print(
                f"  {label + m:{w}s} detection {s['detection_rate']:.3f}  false alarms/h "
                f"{s['false_alarms_per_hour']:.3g} over {s['fault_free_hours']:.3g} h  "
                f"flag delay p50 {d['p50']:.3g} s p95 {d['p95']:.3g} s  isolation "
                f"{s['isolation_accuracy']:.3f}"
            )
    print(f"wrote {out / 'summary.json'} and {out / 'report.md'}")
    return EXIT_OK


def _series(sset, run_id, out) -> int:
    """Rerun ``run_id`` (closed loop, the ``paper_explicit`` replay, the momentum residual)
    and save the series a scorer needs: t, q, qd, y, x2_hat, fault_hat, fault (true), tau,
    status, the replay's fault_hat_paper_explicit / x2_hat_paper_explicit, the momentum
    residual r (N·m), and the thresholds, armed time and flag times of the loop's diagnosis
    (``*_default``, ``armed_time``) and of the replay's (``*_paper_explicit``)."""
    import numpy as np

    from ftc_analysis import headless
    from ftc_campaign import momentum

    spec = {s.run_id: s for s in sset.runs + sset.calibration}.get(run_id)
    if spec is None:
        print(f"error: no run {run_id!r} in {sset.name}", file=sys.stderr)
        return EXIT_USAGE
    sc = methods.scenario(spec, methods.overrides_for(spec))
    s = headless.run(sc)
    fh, x2, flag_p, _, thr_p, armed_p = methods.replay(
        sc, s, methods.METHODS["paper_explicit"]["overrides"]
    )
    r = momentum.residual(
        s.y, s.x2_hat, s.tau, 1.0 / sc.plant["rate"], model=methods.model_of(spec)
    )
    out = out or Path(f"{run_id}.npz")
    np.savez(
        out,
        t=s.t, q=s.q, qd=s.qd, y=s.y, x2_hat=s.x2_hat, fault_hat=s.fault_hat, fault=s.fault,
        tau=s.tau, status=s.status, fault_hat_paper_explicit=fh, x2_hat_paper_explicit=x2,
        momentum_r=r, thresholds_default=np.array(s.info["thresholds"]),
        armed_time=s.info["armed_time"], flag_time_default=np.array(s.info["flag_time"]),
        thresholds_paper_explicit=np.array(thr_p), flag_time_paper_explicit=np.array(flag_p),
        armed_time_paper_explicit=armed_p,
        persistence=sc.observer["diag_persistence"], onset=spec.onset,
    )  # fmt: skip
    print(f"wrote {out}")
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
