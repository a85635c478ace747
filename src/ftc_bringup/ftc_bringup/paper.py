"""The paper's scenario headless, in each mode, with its results table, figures and report.

    python -m ftc_bringup.paper [--out results/paper] [--scenario FILE] [--modes ctc ctc_nn ftc]

Runs the scenario file's loop (:mod:`ftc_bringup.headless`) once per controller mode,
prints a progress line per mode and the results table, and writes ``report.md``,
``metrics.json`` and the PNG figures into ``--out``.  Exit status 1 if a target is not
met (the report says which), 0 otherwise.
"""

from __future__ import annotations

import argparse
import shlex
import sys
import time

from ftc_bringup import figures, headless, metrics, report


def parse_args(argv=None):
    ap = argparse.ArgumentParser(prog="paper_report", description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default="results/paper", help="output directory")
    ap.add_argument("--scenario", default=None, help="scenario YAML (default: the paper's)")
    ap.add_argument("--modes", nargs="+", default=list(report.MODES), choices=report.MODES)
    ap.add_argument("--duration", type=float, default=None,
                    help="simulated seconds (default: the scenario's puma_sim.duration)")
    ap.add_argument("--no-figures", action="store_true", help="skip the PNGs")
    return ap.parse_args(argv)


def main(argv=None) -> int:
    args = parse_args(argv)
    command = " ".join(["python -m ftc_bringup.paper",
                        shlex.join(sys.argv[1:] if argv is None else argv)]).strip()
    runs, by_mode, wall = {}, {}, {}
    scenario = str(headless.Scenario.load(args.scenario).path)
    for mode in args.modes:
        t0 = time.perf_counter()
        s = headless.run_mode(mode, args.scenario, args.duration)
        total = time.perf_counter() - t0
        m = metrics.of_series(s)
        m["saturation_counts"] = s.info["saturation_counts"]
        m["diverged"] = s.info["diverged"]
        m["wall_time_loop_s"], m["wall_time_total_s"] = s.wall_time, total
        runs[mode], by_mode[mode], wall[mode] = s, m, s.wall_time
        print(f"{mode:>6}: {s.t[-1] + (s.t[1] - s.t[0]):.1f} s simulated in {s.wall_time:.2f} s "
              f"(loop; {total:.2f} s with setup and evaluation); RMS error fault active "
              f"{report._joints(m['rms_error_post'])} rad", flush=True)
    rows = metrics.targets(by_mode)
    paths = [] if args.no_figures else figures.write_all(runs, args.out)
    path = report.write(args.out, by_mode, rows, wall, paths, command, scenario)
    print()
    print(report.results_table(by_mode, wall))
    print()
    print(report.targets_table(rows))
    print(f"\nwrote {path}, {path.parent / 'metrics.json'} and {len(paths)} figures")
    return 0 if all(r[4] for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
