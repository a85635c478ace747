"""Per-set results: ``summary.json``, ``report.md`` and its figures, from ``runs.csv``.

``summary.json`` (read by other tools)::

    {"set": ..., "runs": ..., "momentum_thresholds_nm": {...}, "momentum_tuned": {...},
      "methods": {
        "<method>": {"<sensor class>" | "all": {
            "runs", "faulty_runs", "fault_free_runs", "detection_rate", "missed_detections",
            "false_alarms", "fault_free_hours", "false_alarms_per_hour",
            "false_alarms_per_hour_upper95", "flag_delay_s": {"p50", "p95", "max", "n"},
            "onset_error_s": {...}, "isolation_accuracy", "fault_rmse",
            "fault_rmse_statistic", "per_class": {class: {runs, detection_rate,
            isolation_accuracy}}, "by_fault_size": [{peak_rad_s2, runs, detection_rate,
            isolation_accuracy}], "abrupt_faults_of_2_rad_s2_or_more": {...},
            "confusion": {true: {pred: count}}}}},
      "robots": {"<robot>": {"<method>": {"<sensor class>" | "all": {...}}}},
      "families": {"<reference family>": {"<method>": {"<sensor class>" | "all": {...}}}},
      "model_errors": {"<model error preset>": {"<method>": {...}}},
      "plants": {"<plant of the set's plants>": {"<method>": {...}}},
      "velocity_rmse_rad_s": {"loop", "paper_explicit_replay", "robust_loop"},
      "tracking_rms_rad": {...}, "saturated_runs", "diverged_runs"}

``methods`` pools every run of the set; ``robots`` (only for a set with an arm other than
the PUMA preset, so a set of the preset alone reads as before) has the same figures per
arm (the ``robot`` column of ``runs.csv``; rows without one are of the preset), and
``report.md`` a table per arm.  ``families`` likewise, for a set whose runs follow more
than one reference family (``ftc_controller.families``: ``cosine``, ``point_to_point``,
``pick_and_place``, ``spline``; the built-in cosine reference is ``cosine``), and
``model_errors`` for a set whose plants have more than one model error preset
(``arm_model.model_error``), ``plants`` for a set of more than one plant (its ``plants``:
the built-in and the MuJoCo plant, the ``plant`` column).

Units: s, hours, rad/s² (``fault_rmse``: RMS of the fault estimate against the true fault
acceleration from the onset on; for ``momentum`` and ``momentum_tuned`` the residual
mapped through M(y)⁻¹).
"""

from __future__ import annotations

import json
import math
from collections import defaultdict
from pathlib import Path

import numpy as np

from ftc_campaign import metrics
from ftc_campaign.methods import METHOD_NAMES
from ftc_campaign.sets import FAULT_CLASSES, PRESET_ROBOT, SENSOR_CLASSES

NAN = float("nan")


def _f(v) -> float:
    try:
        return float(v)
    except (TypeError, ValueError):
        return NAN


def _b(v) -> bool:
    return str(v) in ("1", "True", "true")


def _truth(r) -> tuple:
    return tuple(int(j) for j in str(r["joints"]).split()) if r["fault_class"] != "none" else ()


def joint_count(rows, default: int = 3) -> int:
    """The arm's number of joints in ``runs.csv`` rows: its per-joint peak columns
    (``<method>_peak_pre_j<i>``), else the highest joint a run's truth names, else
    ``default`` (the PUMA preset's 3)."""
    if not rows:
        return default
    cols = [k.rpartition("_peak_pre_j")[2] for k in rows[0] if "_peak_pre_j" in k]
    idx = [int(c) for c in cols if c.isdigit()]
    if idx:
        return max(idx)
    named = [j for r in rows for j in _truth(r)]
    return max(default, *named) if named else default


def robot_of(r) -> str:
    """The arm of a row (rows written before the column existed are of the preset)."""
    return r.get("robot") or PRESET_ROBOT


def robots_of(rows) -> list[str]:
    """The arms of ``rows``: the preset first, then by name."""
    got = {robot_of(r) for r in rows}
    return sorted(got, key=lambda rb: (rb != PRESET_ROBOT, rb))


def family_of(r) -> str:
    """The reference family a run followed: the ``family`` of its ``trajectory_spec`` (JSON),
    ``cosine`` for the controller's built-in reference (no spec)."""
    spec = r.get("trajectory_spec") or ""
    return json.loads(spec).get("family", "cosine") if spec else "cosine"


def model_error_of(r) -> str:
    """The plant's model error preset of a run (rows written before the column existed:
    ``ideal``)."""
    return r.get("model_error") or "ideal"


def plant_of(r) -> str:
    """The plant a run was on (a name of its set's ``plants``; rows written before the
    column existed: ``builtin``)."""
    return r.get("plant") or "builtin"


def condition_of(rows):
    """The plant and model error of a row as one label, for the groups the rows hold more
    than one of (``mujoco``, ``typical``, ``builtin, ideal``; "" if one of each): a
    function of a row."""
    plants = len({plant_of(r) for r in rows}) > 1
    errors = len({model_error_of(r) for r in rows}) > 1

    def label(r):
        parts = [plant_of(r)] * plants + [model_error_of(r)] * errors
        return ", ".join(parts)

    return label


#: Groupings of the rows with a summary key and a report table each, when the rows hold
#: more than one group: (key, the group of a row, label).
GROUPINGS = (
    ("families", family_of, "reference family"),
    ("model_errors", model_error_of, "model error"),
    ("plants", plant_of, "plant"),
)


def has_method(rows, m) -> bool:
    return bool(rows) and f"{m}_detected" in rows[0] and rows[0][f"{m}_detected"] != ""


#: Bins of the true fault's peak acceleration (rad/s²) for the detection-rate curve.
FAULT_SIZE_BINS = (0.0, 0.25, 0.5, 1.0, 2.0, 5.0, math.inf)


def fault_size(r, m) -> float:
    """Peak |true fault acceleration| (rad/s²) of run r as method m's loop applied it: a loss
    of effectiveness scales the commanded torque, so a method with its own closed loop
    (``robust``) has its own figure."""
    own = r.get(f"{m}_true_fault_peak_rad_s2")
    return _f(own if own not in (None, "") else r.get("true_fault_peak_rad_s2", "nan"))


def by_fault_size(faulty, m) -> list[dict]:
    """Detection rate, isolation accuracy and flag delay per bin of :func:`fault_size`."""
    out = []
    for lo, hi in zip(FAULT_SIZE_BINS[:-1], FAULT_SIZE_BINS[1:], strict=True):
        sel = [r for r in faulty if lo <= fault_size(r, m) < hi]
        out.append(
            {
                "peak_rad_s2": [lo, hi if math.isfinite(hi) else None],
                "runs": len(sel),
                "detection_rate": float(np.mean([_b(r[f"{m}_detected"]) for r in sel]))
                if sel
                else NAN,
                "isolation_accuracy": float(
                    np.mean([_b(r[f"{m}_isolation_correct"]) for r in sel])
                )
                if sel
                else NAN,
            }
        )
    return out


def method_summary(rows, m, n=None) -> dict:
    """Method m's figures over ``rows`` (confusion axes of an arm of ``n`` joints, default
    :func:`joint_count`)."""
    faulty = [r for r in rows if r["fault_class"] != "none"]
    ff = [r for r in rows if r["fault_class"] == "none"]
    det = [_b(r[f"{m}_detected"]) for r in faulty]
    fa = sum(int(_f(r[f"{m}_false_alarms"])) for r in rows)
    hours = sum(_f(r[f"{m}_monitored_fault_free_s"]) for r in rows) / 3600.0
    c_true, c_pred = metrics.confusion_axes(joint_count(rows) if n is None else n)
    conf = {t: dict.fromkeys(c_pred, 0) for t in c_true}
    for r in rows:
        lab = metrics.confusion_labels(_truth(r), r[f"{m}_flagged"])
        if lab:
            conf[lab[0]][lab[1]] += 1
    per_class = {}
    for c in FAULT_CLASSES:
        cr = [r for r in rows if r["fault_class"] == c]
        if not cr:
            continue
        d = [_b(r[f"{m}_detected"]) for r in cr]
        per_class[c] = {
            "runs": len(cr),
            "detection_rate": float(np.mean(d)) if c != "none" else NAN,
            "isolation_accuracy": float(np.mean([_b(r[f"{m}_isolation_correct"]) for r in cr])),
        }
    rmse = [_f(r[f"{m}_fault_rmse"]) for r in faulty]
    rmse = [x for x in rmse if math.isfinite(x)]
    return {
        "runs": len(rows),
        "faulty_runs": len(faulty),
        "fault_free_runs": len(ff),
        "detection_rate": float(np.mean(det)) if det else NAN,
        "missed_detections": int(len(det) - sum(det)),
        "false_alarms": int(fa),
        "fault_free_hours": hours,
        "false_alarms_per_hour": fa / hours if hours > 0 else NAN,
        "false_alarms_per_hour_upper95": metrics.poisson_upper(fa) / hours if hours > 0 else NAN,
        "flag_delay_s": metrics.quantiles([_f(r[f"{m}_flag_delay_s"]) for r in faulty]),
        "onset_error_s": metrics.quantiles([_f(r[f"{m}_onset_error_s"]) for r in faulty]),
        "isolation_accuracy": float(np.mean([_b(r[f"{m}_isolation_correct"]) for r in rows])),
        "fault_rmse": float(np.median(rmse)) if rmse else NAN,
        "fault_rmse_statistic": "median over faulty runs of the per-run RMS (rad/s^2)",
        "per_class": per_class,
        "by_fault_size": by_fault_size(faulty, m),
        "abrupt_faults_of_2_rad_s2_or_more": _big_abrupt(faulty, m),
        "confusion": conf,
    }


def _big_abrupt(faulty, m) -> dict:
    """Detection, isolation and flag delay over faults of peak >= 2 rad/s² (all profiles), and
    the flag delay of the abrupt ones among them."""
    big = [r for r in faulty if fault_size(r, m) >= 2.0]
    ab = [r for r in big if r.get("profile") == "abrupt"]
    return {
        "runs": len(big),
        "detection_rate": float(np.mean([_b(r[f"{m}_detected"]) for r in big])) if big else NAN,
        "isolation_accuracy": float(np.mean([_b(r[f"{m}_isolation_correct"]) for r in big]))
        if big
        else NAN,
        "abrupt_runs": len(ab),
        "abrupt_flag_delay_s": metrics.quantiles([_f(r[f"{m}_flag_delay_s"]) for r in ab]),
    }


def _per_method(rows, n=None) -> dict:
    """{method: {"all" | sensor class: :func:`method_summary`}} of the methods in rows."""
    ms = {}
    for m in METHOD_NAMES:
        if not has_method(rows, m):
            continue
        ms[m] = {"all": method_summary(rows, m, n)}
        for sc in SENSOR_CLASSES:
            sr = [r for r in rows if r["sensor_class"] == sc]
            if sr:
                ms[m][sc] = method_summary(sr, m, n)
    return ms


def summarize(rows, set_name="", thresholds=None) -> dict:
    """The summary of a campaign's rows; ``thresholds``: what its calibration gave the
    momentum methods (:func:`ftc_campaign.methods.calibrate`)."""
    thresholds = thresholds or {}
    out = {
        "set": set_name,
        "runs": len(rows),
        "momentum_thresholds_nm": thresholds.get("momentum", {}),
        "momentum_tuned": thresholds.get("momentum_tuned", {}),
    }
    out["methods"] = _per_method(rows)
    robots = robots_of(rows)
    if robots and robots != [PRESET_ROBOT]:
        from arm_model.robot import load_robot

        out["robots"] = {
            rb: _per_method([r for r in rows if robot_of(r) == rb], load_robot(rb).n)
            for rb in robots
        }
    for key, group_of, _ in GROUPINGS:
        groups = sorted({group_of(r) for r in rows})
        if len(groups) > 1:
            out[key] = {
                g: _per_method([r for r in rows if group_of(r) == g], joint_count(rows))
                for g in groups
            }
    vel = {"loop": [_f(r["velocity_rmse_loop"]) for r in rows]}
    if rows and "velocity_rmse_paper_explicit" in rows[0]:
        vel["paper_explicit_replay"] = [_f(r["velocity_rmse_paper_explicit"]) for r in rows]
    if rows and "velocity_rmse_robust" in rows[0]:
        vel["robust_loop"] = [_f(r["velocity_rmse_robust"]) for r in rows]
    out["velocity_rmse_rad_s"] = {k: metrics.quantiles(v) for k, v in vel.items()}
    ftc = [_f(r["tracking_rms_ftc_rad"]) for r in rows]
    ctc = [_f(r["tracking_rms_ctc_nn_rad"]) for r in rows]
    pairs = [(a, b) for a, b in zip(ftc, ctc, strict=True) if math.isfinite(b)]
    out["tracking_rms_rad"] = {
        "ftc": metrics.quantiles(ftc),
        "ftc_robust": metrics.quantiles(
            [_f(r.get("tracking_rms_robust_rad", "nan")) for r in rows]
        ),
        "ctc_nn_paired": metrics.quantiles([b for _, b in pairs]),
        "ftc_paired": metrics.quantiles([a for a, _ in pairs]),
        "paired_runs": len(pairs),
    }
    out["saturated_runs"] = sum(1 for r in rows if _f(r["saturated_ticks"]) > 0)
    out["diverged_runs"] = sum(1 for r in rows if _b(r["diverged"]))
    return out


def _magnitude_label(r):
    return _f(r["magnitude"])


def threshold_curve(rows, m, scales):
    """(false alarms per hour, detection rate) per threshold scale s (thresholds x s), from
    the persistent peaks: an alarm at scale s iff the peak ratio exceeds s."""
    hours = sum(_f(r[f"{m}_monitored_fault_free_s"]) for r in rows) / 3600.0
    fa, dr = [], []
    faulty = [r for r in rows if r["fault_class"] != "none"]
    joints = range(1, joint_count(rows) + 1)
    for s in scales:
        n_fa = sum(
            1 for r in rows for i in joints if _f(r[f"{m}_peak_pre_j{i}"]) > s
        )  # nan compares False
        fa.append(n_fa / hours if hours > 0 else NAN)
        det = [any(_f(r[f"{m}_peak_post_j{i}"]) > s for i in joints) for r in faulty]
        dr.append(float(np.mean(det)) if det else NAN)
    return np.array(fa), np.array(dr)


def figures(rows, out_dir: Path) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir.mkdir(parents=True, exist_ok=True)
    names = []

    def save(fig, name, dpi=110):
        fig.tight_layout()
        fig.savefig(out_dir / name, dpi=dpi)
        plt.close(fig)
        names.append(name)

    meths = [m for m in METHOD_NAMES if has_method(rows, m)]
    classes = [c for c in FAULT_CLASSES if c not in ("none",) and any(
        r["fault_class"] == c for r in rows)]  # fmt: skip
    # 1. detection rate against magnitude: a column per fault class, a row per sensor class.
    sensors = [c for c in SENSOR_CLASSES if any(r["sensor_class"] == c for r in rows)]
    if classes and sensors:
        fig, axes = plt.subplots(
            len(sensors),
            len(classes),
            figsize=(3.0 * len(classes), 2.4 * len(sensors)),
            squeeze=False,
            sharey=True,
        )
        for ci, c in enumerate(classes):
            allc = [_magnitude_label(r) for r in rows if r["fault_class"] == c]
            mags = sorted(set(allc))
            edges = np.quantile(allc, np.linspace(0, 1, 6)) if len(mags) > 6 else None
            for si, sc in enumerate(sensors):
                ax = axes[si][ci]
                cr = [r for r in rows if r["fault_class"] == c and r["sensor_class"] == sc]
                for m in meths:
                    xs, ys = [], []
                    groups = (
                        [(g, g) for g in mags]
                        if edges is None
                        else list(zip(edges[:-1], edges[1:], strict=True))
                    )
                    for lo, hi in groups:
                        d = [_b(r[f"{m}_detected"]) for r in cr if lo <= _magnitude_label(r) <= hi]
                        if d:
                            xs.append(0.5 * (lo + hi))
                            ys.append(np.mean(d))
                    ax.plot(xs, ys, "o-", label=m)
                unit = {"torque_bias": "N·m", "loss_of_effectiveness": "fraction"}.get(c, "rad/s²")
                if si == 0:
                    ax.set_title(c, fontsize=9)
                if si == len(sensors) - 1:
                    ax.set_xlabel(f"magnitude ({unit})" if c != "paper" else "φ = [0, 6, 4 sin t]")
                if c == "paper":
                    ax.set_xticks([])
                if ci == 0:
                    ax.set_ylabel(f"{sc}\ndetection rate", fontsize=8)
                ax.set_ylim(-0.05, 1.05)
        axes[0][0].legend(fontsize=7)
        save(fig, "detection_vs_magnitude.png", dpi=100)
    # 1b. detection rate against the true fault's peak acceleration, all classes together;
    # with more than one plant or model error preset, a line per method and each (the
    # first, builtin and ideal, solid).
    faulty = [r for r in rows if r["fault_class"] != "none"]
    cond = condition_of(faulty)
    peak = np.array([fault_size(r, "paper_implicit") for r in faulty])
    ok = np.isfinite(peak) & (peak > 0)
    if ok.sum() >= 4:
        edges = np.geomspace(peak[ok].min(), peak[ok].max() * 1.0001, 9)
        errors = sorted(  # builtin and ideal first
            {cond(r) for r in faulty},
            key=lambda c: ([p not in ("builtin", "ideal") for p in c.split(", ")], c),
        )
        styles = ["o-", "s--", "^:", "d-."]
        fig, ax = plt.subplots(figsize=(5, 3.2))
        for mi, m in enumerate(meths):
            for ei, me in enumerate(errors):
                sub = [r for r in faulty if cond(r) == me]
                det = np.array([_b(r[f"{m}_detected"]) for r in sub])
                peak = np.array([fault_size(r, m) for r in sub])
                ok = np.isfinite(peak) & (peak > 0)
                xs, ys = [], []
                for lo, hi in zip(edges[:-1], edges[1:], strict=True):
                    sel = ok & (peak >= lo) & (peak < hi)
                    if sel.any():
                        xs.append(np.sqrt(lo * hi))
                        ys.append(det[sel].mean())
                label = m if len(errors) == 1 else f"{m}, {me}"
                ax.plot(xs, ys, styles[ei % len(styles)], color=f"C{mi}", label=label)
        ax.set_xscale("log")
        ax.set_xlabel("peak true fault acceleration (rad/s², every class)")
        ax.set_ylabel("detection rate")
        ax.set_ylim(-0.05, 1.05)
        ax.legend(fontsize=7 if len(errors) > 1 else 8)
        save(fig, "detection_vs_fault_size.png")
    # 2. flag-delay CDFs per method (none for a set without a detected fault).
    nf = sum(1 for r in rows if r["fault_class"] != "none")
    curves = {}
    for m in meths:
        d = np.sort([x for x in (_f(r[f"{m}_flag_delay_s"]) for r in rows) if math.isfinite(x)])
        if d.size and nf:
            curves[m] = d
    if curves:
        fig, ax = plt.subplots(figsize=(5, 3.2))
        for m, d in curves.items():
            ax.step(d, np.arange(1, d.size + 1) / nf, where="post", label=m)
        ax.set_xscale("log")
        ax.set_xlabel("flag delay after the onset (s)")
        ax.set_ylabel("fraction of faulty runs flagged")
        ax.legend(fontsize=8)
        save(fig, "delay_cdf.png")
    # 3. confusion matrices (a row per joint and none, a column more for "multiple"; the
    # panels grow with the number of joints beyond the PUMA preset's 3).
    c_true, c_pred = metrics.confusion_axes(joint_count(rows))
    grow = max(1.0, len(c_true) / 4)
    fig, axes = plt.subplots(
        1, len(meths), figsize=(3.3 * grow * len(meths), 3 * grow), squeeze=False
    )
    for ax, m in zip(axes[0], meths, strict=True):
        conf = method_summary(rows, m)["confusion"]
        a = np.array([[conf[t][p] for p in c_pred] for t in c_true])
        ax.imshow(a, cmap="Blues")
        for i in range(a.shape[0]):
            for j in range(a.shape[1]):
                ax.text(j, i, str(a[i, j]), ha="center", va="center", fontsize=7)
        ax.set_xticks(range(len(c_pred)), c_pred, fontsize=7)
        ax.set_yticks(range(len(c_true)), c_true, fontsize=7)
        ax.set_title(m, fontsize=9)
        ax.set_xlabel("flagged")
    axes[0][0].set_ylabel("faulty joint / actuator")
    save(fig, "confusion.png")
    # 4. false alarms against threshold (ROC-style).
    scales = np.geomspace(0.25, 8.0, 41)
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(9, 3.2))
    for m in meths:
        fa, dr = threshold_curve(rows, m, scales)
        a1.plot(scales, fa, label=m)
        a2.plot(fa, dr, ".-", label=m)
    a1.set_xscale("log")
    a1.set_xticks([0.25, 0.5, 1, 2, 4, 8], ["0.25", "0.5", "1", "2", "4", "8"])
    a1.minorticks_off()
    a1.set_yscale("symlog")
    a1.set_xlabel("threshold scale (1 = the method's own)")
    a1.set_ylabel("false alarms per hour")
    a2.set_xlabel("false alarms per hour")
    a2.set_ylabel("detection rate")
    a2.set_xscale("symlog")
    a1.legend(fontsize=8)
    save(fig, "false_alarms_vs_threshold.png")
    return names


def _fmt(x, spec=".3g"):
    return "–" if x is None or (isinstance(x, float) and not math.isfinite(x)) else format(x, spec)


def _summary_cells(s: dict) -> str:
    """The cells of one summary row from ``runs`` on (runs, faulty, detection rate, missed,
    false alarms per hour with bound and hours, flag delays, isolation, fault RMSE)."""
    d = s["flag_delay_s"]
    return (
        f"{s['runs']} | {s['faulty_runs']} | {_fmt(s['detection_rate'])} "
        f"| {s['missed_detections']} | {_fmt(s['false_alarms_per_hour'])} "
        f"({_fmt(s['false_alarms_per_hour_upper95'])}; {_fmt(s['fault_free_hours'])}) "
        f"| {_fmt(d['p50'])} / {_fmt(d['p95'])} / {_fmt(d['max'])} "
        f"| {_fmt(s['isolation_accuracy'])} | {_fmt(s['fault_rmse'])} |"
    )


def markdown(summary, figs, set_name, description="") -> str:
    lines = [f"# Fault-diagnosis campaign `{set_name}`", ""]
    if description:
        lines += [description.strip(), ""]
    lines += [
        f"{summary['runs']} runs.  Methods: `paper_explicit` (the paper's as printed: explicit "
        "super-twisting, a = 0.002 s, replayed open-loop on each run's y and τ), "
        "`paper_implicit` (the paper's method with the set-valued super-twisting step, in the "
        "loop), `robust` (the project's default, designed for the run's sensor, in a closed "
        "loop of its own; torque faults isolated in actuator space), `momentum` "
        "(generalized-momentum residual on y, x̂2, τ; thresholds from held-out fault-free "
        "runs of the same sensor), `momentum_tuned` (the same residual on the robust loop's "
        "y and x̂2, with the robust method's learnt uncertainty in its model, its gain and "
        "thresholds from the held-out runs).",
        "",
        "| method | sensor | runs | faulty | detection rate | missed | false alarms / h "
        "(95 % upper bound; h at risk) | flag delay p50 / p95 / max (s) | isolation accuracy "
        "| fault RMSE (rad/s², median) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for m, per in summary["methods"].items():
        for sc, s in per.items():
            lines.append(f"| {m} | {sc} | {_summary_cells(s)}")
    lines += ["", "Detection rate and isolation accuracy per fault class (all sensors):", ""]
    lines += ["| class | " + " | ".join(summary["methods"]) + " |"]
    lines += ["|---|" + "---|" * len(summary["methods"])]
    classes = defaultdict(dict)
    for m, per in summary["methods"].items():
        for c, s in per["all"]["per_class"].items():
            classes[c][m] = s
    for c, per in classes.items():
        cells = [
            f"{_fmt(s['detection_rate'])} / {_fmt(s['isolation_accuracy'])} ({s['runs']})"
            for s in per.values()
        ]
        lines.append(f"| {c} | " + " | ".join(cells) + " |")
    meths = list(summary["methods"])
    lines += [
        "",
        "Detection rate / isolation accuracy (runs) by the true fault's peak acceleration "
        "(rad/s², as each method's loop applied it; all sensors), and over faults of 2 rad/s² "
        "or more the flag delay of the abrupt ones (p50 / p95 s):",
        "",
        "| peak (rad/s²) | " + " | ".join(meths) + " |",
        "|---|" + "---|" * len(meths),
    ]
    for i, b in enumerate(next(iter(summary["methods"].values()))["all"]["by_fault_size"]):
        lo, hi = b["peak_rad_s2"]
        label = f"[{lo:g}, {hi:g})" if hi is not None else f"≥ {lo:g}"
        cells = []
        for m in meths:
            x = summary["methods"][m]["all"]["by_fault_size"][i]
            cells.append(
                f"{_fmt(x['detection_rate'])} / {_fmt(x['isolation_accuracy'])} ({x['runs']})"
            )
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    cells = []
    for m in meths:
        x = summary["methods"][m]["all"]["abrupt_faults_of_2_rad_s2_or_more"]
        d = x["abrupt_flag_delay_s"]
        cells.append(
            f"{_fmt(x['detection_rate'])} / {_fmt(x['isolation_accuracy'])} ({x['runs']}); "
            f"{_fmt(d['p50'])} / {_fmt(d['p95'])}"
        )
    lines.append("| ≥ 2, delay of abrupt | " + " | ".join(cells) + " |")
    lines += _group_tables(summary, "robots", "arm")
    for key, _, label in GROUPINGS:
        lines += _group_tables(summary, key, label)
    t = summary["tracking_rms_rad"]
    lines += [
        "",
        f"Tracking RMS (rad) from the onset, median: ftc {_fmt(t['ftc']['p50'])} (robust "
        f"observer: {_fmt(t['ftc_robust']['p50'])}); on the "
        f"{t['paired_runs']} runs also run with ctc_nn: ftc {_fmt(t['ftc_paired']['p50'])}, "
        f"ctc_nn {_fmt(t['ctc_nn_paired']['p50'])}.  Velocity estimate RMS error (rad/s), "
        "median: "
        + ", ".join(f"{k} {_fmt(v['p50'])}" for k, v in summary["velocity_rmse_rad_s"].items())
        + f".  Runs with saturated torque: {summary['saturated_runs']}; diverged: "
        f"{summary['diverged_runs']}.",
        "",
    ]
    for f in figs:
        lines += [f"![{f}](figures/{f})", ""]
    return "\n".join(lines)


def _group_tables(summary, key: str, label: str) -> list[str]:
    """Per group of ``summary[key]`` (``robots``: per arm; ``families``: per reference
    family): the table of the methods per sensor class, and detection / isolation per fault
    class."""
    groups = summary.get(key)
    if not groups:
        return []
    lines = [
        "",
        f"Per {label}: every method per sensor class (the same columns as the first table).",
        "",
        f"| {label} | method | sensor | runs | faulty | detection rate | missed "
        "| false alarms / h (95 % upper bound; h at risk) | flag delay p50 / p95 / max (s) "
        "| isolation accuracy | fault RMSE (rad/s², median) |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for g, ms in groups.items():
        for m, per in ms.items():
            for sc, s in per.items():
                lines.append(f"| {g} | {m} | {sc} | {_summary_cells(s)}")
    meths = list(summary["methods"])
    lines += [
        "",
        f"Per {label}: detection rate / isolation accuracy (runs) per fault class (all sensors):",
        "",
        f"| {label} | class | " + " | ".join(meths) + " |",
        "|---|---|" + "---|" * len(meths),
    ]
    for g, ms in groups.items():
        classes = [c for c in FAULT_CLASSES if any(c in ms[m]["all"]["per_class"] for m in ms)]
        for c in classes:
            cells = []
            for m in meths:
                x = ms.get(m, {}).get("all", {}).get("per_class", {}).get(c)
                cells.append(
                    "–"
                    if x is None
                    else f"{_fmt(x['detection_rate'])} / {_fmt(x['isolation_accuracy'])} "
                    f"({x['runs']})"
                )
            lines.append(f"| {g} | {c} | " + " | ".join(cells) + " |")
    lines += [
        "",
        f"Per {label}: detection rate / isolation accuracy (runs) over faults of 2 rad/s² or "
        "more (peak true fault acceleration, all sensors), and the flag delay of the abrupt "
        "ones (p50 / p95 s):",
        "",
        f"| {label} | " + " | ".join(meths) + " |",
        "|---|" + "---|" * len(meths),
    ]
    for g, ms in groups.items():
        cells = []
        for m in meths:
            big = ms.get(m, {}).get("all", {}).get("by_fault_size", [])
            d = (
                ms.get(m, {})
                .get("all", {})
                .get("abrupt_faults_of_2_rad_s2_or_more", {})
                .get("abrupt_flag_delay_s", {})
            )
            cells.append(
                _pooled([b for b in big if b["peak_rad_s2"][0] >= 2.0])
                + f"; {_fmt(d.get('p50'))} / {_fmt(d.get('p95'))}"
            )
        lines.append(f"| {g} | " + " | ".join(cells) + " |")
    lines += [
        "",
        f"Per {label}: detection rate / isolation accuracy (runs) by the true fault's peak "
        "acceleration (rad/s², all sensors):",
        "",
        f"| {label} | peak (rad/s²) | " + " | ".join(meths) + " |",
        "|---|---|" + "---|" * len(meths),
    ]
    for g, ms in groups.items():
        first = next(iter(ms.values()))["all"]["by_fault_size"]
        for i, b in enumerate(first):
            lo, hi = b["peak_rad_s2"]
            size = f"[{lo:g}, {hi:g})" if hi is not None else f"≥ {lo:g}"
            cells = []
            for m in meths:
                x = ms.get(m, {}).get("all", {}).get("by_fault_size", [])
                cells.append(_pooled([x[i]]) if i < len(x) else "–")
            lines.append(f"| {g} | {size} | " + " | ".join(cells) + " |")
    return lines


def _pooled(bins) -> str:
    """Detection rate / isolation accuracy (runs) over the fault-size ``bins`` together."""
    bins = [b for b in bins if b["runs"]]
    n = sum(b["runs"] for b in bins)
    if n == 0:
        return "–"
    det = sum(b["detection_rate"] * b["runs"] for b in bins) / n
    iso = sum(b["isolation_accuracy"] * b["runs"] for b in bins) / n
    return f"{_fmt(det)} / {_fmt(iso)} ({n})"


def _finite(x):
    """NaN and inf as null (strict JSON)."""
    if isinstance(x, dict):
        return {k: _finite(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_finite(v) for v in x]
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def write(rows, out_dir: Path, set_name, description="", thresholds=None) -> dict:
    out_dir = Path(out_dir)
    summary = summarize(rows, set_name, thresholds)
    (out_dir / "summary.json").write_text(json.dumps(_finite(summary), indent=1) + "\n")
    figs = figures(rows, out_dir / "figures") if rows else []
    (out_dir / "report.md").write_text(markdown(summary, figs, set_name, description))
    return summary
