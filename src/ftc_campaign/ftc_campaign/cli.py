"""``python -m ftc_campaign run SET [--scheduler ADDR] [--workers N] [--out DIR]``.

SET is a set shipped in sets/ (paper, smoke, standard) or a path to a YAML file of the
schema in :mod:`ftc_campaign.sets`.  Results go to ``results/campaign/<set>/``:
``runs.csv`` (one row per run), ``calibration.csv``, ``summary.json``, ``report.md`` and
``figures/``.  A rerun with the same output directory resumes.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from ftc_campaign import report, runner, sets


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
    c = sub.add_parser("check", help="validate a scenario set and print its size")
    c.add_argument("set")
    p = sub.add_parser("report", help="rewrite summary.json and report.md from runs.csv")
    p.add_argument("set")
    p.add_argument("--out", type=Path)
    a = ap.parse_args(argv)
    try:
        sset = sets.load(a.set)
    except sets.SetError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    if a.cmd == "check":
        faulty = sum(1 for s in sset.runs if s.faulty)
        print(
            f"{sset.name}: {len(sset.runs)} runs ({faulty} faulty, {len(sset.runs) - faulty} "
            f"fault-free) + {len(sset.calibration)} calibration runs"
        )
        return 0
    out = a.out or Path("results") / "campaign" / sset.name
    if a.cmd == "report":
        rows = runner.read_rows(out / "runs.csv")
        cal = runner.read_rows(out / "calibration.csv")
        from ftc_campaign import methods

        report.write(rows, out, sset.name, sset.description, methods.momentum_thresholds(cal))
        print(f"wrote {out / 'summary.json'} and {out / 'report.md'}")
        return 0
    t0 = time.perf_counter()
    _, rows, thr = runner.run_campaign(
        sset, out, a.scheduler, a.workers, a.serial, a.batch, a.limit, a.quiet
    )
    wall = time.perf_counter() - t0
    summary = report.write(rows, out, sset.name, sset.description, thr)
    print(f"{sset.name}: {len(rows)} runs in {out} ({wall:.1f} s wall this invocation)")
    for m, per in summary["methods"].items():
        s = per["all"]
        d = s["flag_delay_s"]
        print(
            f"  {m:9s} detection {s['detection_rate']:.3f}  false alarms/h "
            f"{s['false_alarms_per_hour']:.3g} over {s['fault_free_hours']:.3g} h  "
            f"flag delay p50 {d['p50']:.3g} s p95 {d['p95']:.3g} s  isolation "
            f"{s['isolation_accuracy']:.3f}"
        )
    print(f"wrote {out / 'summary.json'} and {out / 'report.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
