"""Execution of a campaign: serial, on a local Dask cluster, or on an existing one.

Two stages, each a list of batches of runs submitted to Dask (``dask.distributed``), after
one for a set with ``identify``:

0. each **arm** of a model error preset (``model_error_arms``) identified on its own
   fault-free operation (``ftc_analysis.fit_diagnosis --model-error-seed``, one task per
   arm; :func:`identify_arms`): the robust method's design on that arm's runs, kept in
   ``designs/`` of the output directory and reused by a rerun;
1. the set's held-out fault-free **calibration** runs (per arm, sensor, model error
   preset and plant), from which the momentum methods' thresholds and ``momentum_tuned``'s
   gain are taken (:func:`ftc_campaign.methods.calibrate`);
2. the set's **runs**, each scored by every method.

Runs are submitted in a seeded random order, so the rows of a campaign stopped early are a
uniform random subsample of the set.  Rows are appended to ``calibration.csv`` and
``runs.csv`` in ``results/campaign/<set>/`` as batches arrive (one line per run,
flushed); a rerun reads what is there and submits only the runs that are missing, so a
killed campaign resumes where it stopped (a line cut by the kill is dropped).  What the
rows are a function of is recorded beside them (``inputs.json``, :func:`inputs`: the set,
the code that runs and scores a run, the packaged NN weights and the scenario file); a
rerun whose inputs differ is refused rather than mixing rows of two configurations
(``fresh`` starts over).  Each run's random stream (sensor noise, sampled values) comes
from its own ``SeedSequence`` child (:mod:`ftc_campaign.sets`), so rows do not depend on
the order, the batching or the worker that ran them.

A set may hold runs of several arms (its ``robot`` axis): each run is of its own arm, the
calibration runs are per arm, sensor and model error, and the per-joint columns of
``runs.csv`` span the set's largest arm (NaN beyond a run's n).  The ``robust`` method on
an arm other than the PUMA preset needs that arm's packaged NN weights; a set with such an
arm and no weights for it is refused before anything runs (:func:`check_methods`).
"""

from __future__ import annotations

import csv
import hashlib
import importlib.util
import json
import logging
import math
import os
import shutil
import sys
import time
from pathlib import Path

import numpy as np

from ftc_analysis import headless
from ftc_campaign import methods, sets
from ftc_observers import pipeline as obs

#: Columns that measure the machine, not the run (left out when rows are compared).
TIMING_COLUMNS = ("wall_loop_s", "wall_s")

#: The code a row is a function of: these packages whole, and of ftc_analysis,
#: ftc_campaign and arm_model the modules that run and score a run (not the report's).
INPUT_PACKAGES = (
    "puma560_model", "puma_sim", "fault_injector", "ftc_observers", "ftc_controller",
    "ftc_common",
)  # fmt: skip
INPUT_MODULES = (
    "ftc_analysis.headless", "ftc_analysis.closed_loop", "ftc_campaign.methods",
    "ftc_campaign.momentum", "ftc_campaign.metrics", "ftc_campaign.sets", "ftc_campaign.runner",
    "arm_model.model_error",
)  # fmt: skip
INPUTS_FILE = "inputs.json"


def _sha256(chunks) -> str:
    h = hashlib.sha256()
    for c in chunks:
        h.update(c)
    return h.hexdigest()


def inputs(sset) -> dict:
    """sha256 of what a campaign's rows depend on: ``set`` (its runs and calibration runs as
    parsed, not the YAML's layout), ``code`` (the .py files of :data:`INPUT_PACKAGES` and
    :data:`INPUT_MODULES`), ``nn_weights`` (the packaged network the robust method loads)
    and ``scenario`` (the scenario files the runs start from: the arms' files and weights
    after the preset's, for a set of other arms)."""
    files = []
    for pkg in INPUT_PACKAGES:
        root = Path(importlib.util.find_spec(pkg).submodule_search_locations[0])
        files += sorted(root.rglob("*.py"))
    files += [Path(importlib.util.find_spec(m).origin) for m in INPUT_MODULES]
    others = [r for r in getattr(sset, "robots", ()) if r != sets.PRESET_ROBOT]
    weights = [obs.PRETRAINED_WEIGHTS] + [
        w for w in (obs.pretrained_weights(r) for r in others) if w is not None
    ]
    # the robust method's designs for plants with model error (fit_diagnosis --model-error)
    from ftc_analysis.fit_diagnosis import design_path, load_design

    errors = {(r.robot, r.model_error) for r in sset.runs if r.model_error != "ideal"}
    for rb, me in sorted(errors):
        if (design := load_design(rb, me)) is not None:
            weights += [design_path(rb, me), Path(design["weights_file"])]
    # and the designs the set's plants name
    from ftc_analysis.fit_diagnosis import read_design

    for path in sorted({r.robust_design for r in sset.runs if r.robust_design}):
        weights += [Path(path), Path(read_design(path)["weights_file"])]
    scenarios = [headless.scenario_file()] + [headless.scenario_for(r) for r in others]
    return {
        "set": _sha256([repr(_set_key(sset)).encode()]),
        "code": _sha256(f.name.encode() + f.read_bytes() for f in files),
        "nn_weights": _sha256(w.read_bytes() for w in weights),
        "scenario": _sha256(f.read_bytes() for f in scenarios),
    }


def _set_key(sset) -> tuple:
    """What of a set its rows depend on: its runs, calibration runs and ``identify``."""
    key = (sset.runs, sset.calibration)
    return key if sset.identify is None else (*key, sset.identify)


def check_inputs(out_dir: Path, current: dict, fresh: bool = False) -> None:
    """Make ``out_dir`` hold rows of ``current`` inputs only: with ``fresh``, discard its
    rows; else refuse (ValueError) rows recorded with other inputs, or with none."""
    out_dir = Path(out_dir)
    csvs = [out_dir / "calibration.csv", out_dir / "runs.csv"]
    record = out_dir / INPUTS_FILE
    if fresh:
        for f in csvs + [record]:
            f.unlink(missing_ok=True)
    if any(read_rows(f) for f in csvs):
        try:
            before = json.loads(record.read_text())
        except (OSError, ValueError):
            before = None
        if before != current:
            changed = (
                "no record of them"
                if not isinstance(before, dict)
                else "changed: " + ", ".join(k for k in current if before.get(k) != current[k])
            )
            raise ValueError(
                f"{out_dir} holds rows made with other inputs ({changed}); rerun with "
                f"--fresh to discard them, or choose another --out"
            )
    record.write_text(json.dumps(current, indent=1) + "\n")


def check_names(out_dir: Path) -> None:
    """ValueError (one line) if ``out_dir`` holds rows of a method under a name it no longer
    has (:data:`ftc_campaign.methods.RENAMED`): neither resuming nor reporting reads them."""
    for path in (Path(out_dir) / "runs.csv", Path(out_dir) / "calibration.csv"):
        rows = read_rows(path)
        old = [m for m in methods.RENAMED if rows and f"{m}_detected" in rows[0]]
        if old:
            was = ", ".join(f"{m} (now {methods.RENAMED[m]})" for m in old)
            raise ValueError(
                f"{path} holds rows of the method {was} under its former name; rerun the "
                f"campaign with --fresh to discard them, or choose another --out"
            )


def run_batch(
    specs, thresholds, ctc_nn_ids=(), names=methods.METHOD_NAMES, width=None, tuned=None
):
    """Run and score a batch (a Dask task) with the methods ``names``: a list of rows
    (per-joint columns for ``width`` joints, default each run's n).  ``thresholds``: per
    arm, sensor, model error and plant (:func:`ftc_campaign.methods.threshold_key`) the
    ``momentum`` thresholds, ``tuned`` the ``momentum_tuned`` gain and thresholds."""
    out = []
    for s in specs:
        key = methods.threshold_key(s.robot, s.sensor, s.model_error, s.plant)
        thr = None if thresholds is None else thresholds.get(key)
        tun = None if tuned is None else tuned.get(key)
        out.append(
            methods.run_one(
                s, thr, ctc_nn=s.run_id in ctc_nn_ids, methods=names, width=width, tuned=tun
            )
        )
    return out


def set_width(sset) -> int:
    """The most joints of the set's arms (the per-joint columns of its rows)."""
    from arm_model.robot import load_robot

    return max(load_robot(r).n for r in getattr(sset, "robots", (sets.PRESET_ROBOT,)))


def check_methods(sset, names) -> None:
    """ValueError if a method asked for cannot run on one of the set's arms (``robust``
    without the arm's packaged NN weights), naming how to make what is missing; or if a
    run's fault is one its arm's injector refuses (e.g. a torque bias that would
    accelerate the arm's lightest link beyond the plant's ``max_fault``), naming the run."""
    if "robust" in names or "momentum_tuned" in names:  # the latter reads the robust loop
        why = [w for w in (methods.robust_weights_missing(r) for r in sset.robots) if w]
        if why:
            raise ValueError(f"set {sset.name}: " + "; ".join(why))
    from fault_injector import injector

    base = {}
    for s in sset.runs:
        if not s.faulty:
            continue
        if s.robot not in base:
            base[s.robot] = methods.scenario(s).injector
        v = dict(base[s.robot])
        v.update(methods.overrides_for(s)["fault_injector"])
        try:
            injector.spec_from_values(v).validate(v["max_fault"], v["torque_limits"], v["robot"])
        except ValueError as err:
            raise ValueError(
                f"set {sset.name}: run {s.run_id} (robot {s.robot}, {s.fault_class} on "
                f"joints {list(s.joints)}, magnitude {s.magnitude:g}): {err}"
            ) from None


def _format(v):
    if isinstance(v, bool):
        return "1" if v else "0"
    if isinstance(v, float) or hasattr(v, "dtype"):
        v = float(v)
        return "nan" if math.isnan(v) else repr(v)
    return str(v)


def read_rows(path: Path) -> list[dict]:
    """The complete rows of a results CSV (a last line cut by a kill is dropped and the
    file truncated to the complete rows)."""
    if not path.is_file():
        return []
    text = path.read_text()
    if not text:
        return []
    lines = text.splitlines(keepends=True)
    if not lines[-1].endswith("\n"):
        lines = lines[:-1]
    header = next(csv.reader([lines[0]])) if lines else []
    good = [lines[0]] if lines else []
    for ln in lines[1:]:
        if len(next(csv.reader([ln]))) == len(header):
            good.append(ln)
        else:
            break
    if len(good) != len(text.splitlines()):
        path.write_text("".join(good))
    return list(csv.DictReader(good))


class RowWriter:
    """Appends rows to a CSV, header first, flushing after every batch."""

    def __init__(self, path: Path):
        self.path = path
        self.columns = None
        if path.is_file() and path.stat().st_size:
            with path.open() as f:
                self.columns = next(csv.reader([f.readline()]))
        self.f = path.open("a", newline="")

    def write(self, rows):
        for row in rows:
            if self.columns is None:
                self.columns = list(row)
                self.f.write(",".join(self.columns) + "\n")
            w = csv.writer(self.f, lineterminator="\n")
            w.writerow([_format(row.get(c, "")) for c in self.columns])
        self.f.flush()
        os.fsync(self.f.fileno())

    def close(self):
        self.f.close()


def arms_to_identify(sset) -> list[tuple]:
    """(robot, model error, seed) of every arm with model error the set's runs are on."""
    every = [*sset.calibration, *sset.runs]
    return sorted({(s.robot, s.model_error, s.model_error_seed) for s in every
                   if s.model_error != "ideal"})  # fmt: skip


def design_file(out_dir: Path, robot: str, model_error: str, seed: int) -> Path:
    """The design of one identified arm (``designs/``; its weights beside it)."""
    return Path(out_dir) / "designs" / f"nn_weights_{robot}_{model_error}_{seed}.yaml"


def identify_one(identify: dict, robot: str, model_error: str, seed: int, path: str) -> str:
    """Identify one arm (a Dask task): fit_diagnosis into ``path`` (.yaml, the weights
    beside it), its output in a .log beside it; the design's path."""
    import contextlib

    from ftc_analysis import fit_diagnosis

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    log = path.with_suffix(".log")
    argv = sets.identify_argv(identify, robot, model_error, seed, path.with_suffix(".npz"))
    with open(log, "w") as f, contextlib.redirect_stdout(f), contextlib.redirect_stderr(f):
        print("python -m ftc_analysis.fit_diagnosis " + " ".join(argv), flush=True)
        rc = fit_diagnosis.main(argv)
    if rc != 0 or not path.is_file():
        raise RuntimeError(f"identifying {robot} ({model_error} arm {seed}) failed; see {log}")
    return str(path)


def identify_arms(sset, out_dir: Path, client=None, quiet=False) -> dict:
    """{(robot, model error, seed): design path} of every arm of :func:`arms_to_identify`,
    identified where ``designs/`` does not hold it yet (one task per arm)."""
    keys = arms_to_identify(sset)
    out = {k: design_file(out_dir, *k) for k in keys}
    todo = [k for k in keys if not out[k].is_file()]
    prog = None if quiet or not todo else Progress("identify", len(todo))
    if client is None:
        for k in todo:
            identify_one(sset.identify, *k, str(out[k]))
            if prog:
                prog.update(1)
    else:
        from dask.distributed import as_completed

        futs = [client.submit(identify_one, sset.identify, *k, str(out[k])) for k in todo]
        for fut in as_completed(futs):
            fut.result()
            if prog:
                prog.update(1)
    if prog:
        prog.close()
    return {k: str(v) for k, v in out.items()}


def with_designs(specs, designs: dict) -> list:
    """The specs with the robust design of their arm, where ``designs`` has one."""
    import dataclasses

    out = []
    for s in specs:
        d = designs.get((s.robot, s.model_error, s.model_error_seed))
        out.append(dataclasses.replace(s, robust_design=d) if d else s)
    return out


class Progress:
    """One line on stderr: runs done, rate, time left."""

    def __init__(self, label, total, stream=sys.stderr):
        self.label, self.total, self.done, self.stream = label, total, 0, stream
        self.t0 = time.perf_counter()

    def update(self, n):
        self.done += n
        dt = time.perf_counter() - self.t0
        rate = self.done / dt if dt > 0 else 0.0
        left = (self.total - self.done) / rate if rate > 0 else math.inf
        eta = f"{int(left // 60)}:{int(left % 60):02d}" if math.isfinite(left) else "?"
        bar = "#" * int(30 * self.done / max(1, self.total))
        self.stream.write(
            f"\r  {self.label} [{bar:<30}] {self.done}/{self.total} runs, "
            f"{rate * 60:.0f} runs/min, {eta} left   "
        )
        self.stream.flush()

    def close(self):
        self.stream.write("\n")
        self.stream.flush()


def batches(items, size):
    return [items[i : i + size] for i in range(0, len(items), size)]


def _execute(
    client, specs, calibration, ctc_nn_ids, writer, label, batch_size, quiet, names, width=None
):
    """Run ``specs`` (serially if client is None), writing rows as batches finish;
    ``calibration``: what :func:`ftc_campaign.methods.calibrate` gave (None for the
    calibration runs themselves)."""
    prog = None if quiet else Progress(label, len(specs))
    rows = []
    if not specs:
        return rows
    thr, tun = (None, None) if calibration is None else (
        calibration["momentum"], calibration["momentum_tuned"]
    )  # fmt: skip
    if client is None:
        for b in batches(specs, batch_size):
            got = run_batch(b, thr, ctc_nn_ids, names, width, tun)
            writer.write(got)
            rows += got
            if prog:
                prog.update(len(got))
    else:
        from dask.distributed import as_completed

        if thr is not None:  # each one future (a scattered dict is a future per key)
            thr, tun = (client.scatter([x], broadcast=True)[0] for x in (thr, tun))
        futs = [
            client.submit(run_batch, b, thr, ctc_nn_ids, names, width, tun, pure=False)
            for b in batches(specs, batch_size)
        ]
        for fut in as_completed(futs):
            got = fut.result()
            writer.write(got)
            rows += got
            if prog:
                prog.update(len(got))
            fut.release()
    if prog:
        prog.close()
    return rows


def make_client(scheduler=None, workers=None):
    """A Dask client: on ``scheduler`` (address) or on a new local cluster of ``workers``
    single-threaded worker processes (default: one per core)."""
    from dask.distributed import Client, LocalCluster

    if scheduler:
        return Client(scheduler), None
    n = workers or os.cpu_count() or 1
    cluster = LocalCluster(
        n_workers=n,
        threads_per_worker=1,
        processes=True,
        dashboard_address=":0",
        silence_logs=logging.ERROR,
    )
    return Client(cluster), cluster


def run_campaign(
    sset,
    out_dir: Path,
    scheduler=None,
    workers=None,
    serial=False,
    batch_size=4,
    limit=None,
    quiet=False,
    names=methods.METHOD_NAMES,
    fresh=False,
):
    """Run (or resume) the campaign of ``sset`` into ``out_dir`` with the methods ``names``;
    return (cal rows, rows, momentum thresholds).  A directory holds the rows of one set of
    methods and one record of inputs (:func:`check_inputs`): resuming with other methods or
    other inputs, or rows of a method under a former name (:func:`check_names`), is refused
    (ValueError); ``fresh`` discards the rows there first."""
    names = tuple(names)
    unknown = [m for m in names if m not in methods.METHOD_NAMES]
    if unknown or not names:
        now = "".join(
            f" ({m} is now {methods.RENAMED[m]})" for m in unknown if m in methods.RENAMED
        )
        raise ValueError(
            f"methods must be among {', '.join(methods.METHOD_NAMES)}, got {', '.join(names)}"
            + now
        )
    check_methods(sset, names)
    width = set_width(sset)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    if not fresh:
        check_names(out_dir)
    check_inputs(out_dir, inputs(sset), fresh)
    client = cluster = None
    if not serial:
        client, cluster = make_client(scheduler, workers)
        if not quiet:
            info = client.scheduler_info()
            print(
                f"dask: {len(info.get('workers', {}))} workers at {info.get('address', '?')}",
                file=sys.stderr,
            )
    try:
        calibration, all_runs = sset.calibration, sset.runs
        robust = "robust" in names or "momentum_tuned" in names
        if sset.identify is not None and robust:
            if fresh:
                shutil.rmtree(out_dir / "designs", ignore_errors=True)
            designs = identify_arms(sset, out_dir, client, quiet)
            calibration = with_designs(calibration, designs)
            all_runs = with_designs(all_runs, designs)
        cal_path, run_path = out_dir / "calibration.csv", out_dir / "runs.csv"
        cal_rows = read_rows(cal_path)
        have = {r["run_id"] for r in cal_rows}
        todo = [s for s in calibration if s.run_id not in have]
        w = RowWriter(cal_path)
        try:
            cal_rows += _execute(client, todo, None, (), w, "calibration", 1, quiet, names, width)
        finally:
            w.close()
        thresholds = methods.calibrate(cal_rows)
        runs = all_runs if limit is None else all_runs[:limit]
        rows = read_rows(run_path)
        if rows:
            done = tuple(m for m in methods.METHOD_NAMES if f"{m}_detected" in rows[0])
            if set(done) != set(names):
                raise ValueError(
                    f"{run_path} holds rows of the methods {', '.join(done)}; resume with "
                    f"those, or choose another --out"
                )
        have = {r["run_id"] for r in rows}
        # Submitted in a seeded random order: a campaign stopped early has a uniform random
        # subsample of the set (rows do not depend on the order).
        order = np.random.default_rng(sset.seed).permutation(len(runs))
        todo = [runs[i] for i in order if runs[i].run_id not in have]
        every = sset.ctc_nn_every
        faulty = [s.run_id for s in sset.runs if s.faulty]
        ctc_ids = frozenset(faulty[::every]) if every else frozenset()
        w = RowWriter(run_path)
        try:
            rows += _execute(
                client, todo, thresholds, ctc_ids, w, "runs", batch_size, quiet, names, width
            )
        finally:
            w.close()
        return cal_rows, read_rows(run_path), thresholds["momentum"]
    finally:
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()
