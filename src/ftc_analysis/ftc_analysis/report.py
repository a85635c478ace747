"""The reproduction report (markdown) and results table from per-mode metrics.

Every number in the report is computed by :mod:`ftc_analysis.metrics` from the run it
describes; the command that produced it is written at the top.
"""

from __future__ import annotations

import json
import math
import platform
from pathlib import Path

MODES = ("ctc", "ctc_nn", "ftc")


def _f(x, fmt="{:.3g}"):
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "–"
    return fmt.format(x)


def _joints(v, fmt="{:.3g}"):
    """Per-joint values as ``a / b / ...`` (one per joint, any number of joints)."""
    return " / ".join(_f(x, fmt) for x in v)


def joint_count(*ms, default: int = 3) -> int:
    """The number of joints of the first metrics dict (of :func:`ftc_analysis.metrics.compute`)
    that has per-joint figures; ``default`` (the PUMA preset's 3) if none has."""
    for m in ms:
        v = (m or {}).get("rms_error_pre")
        if v:
            return len(v)
    return default


def joints_label(n: int) -> str:
    """The joints of an n-joint arm as the tables list them: ``1 / 2 / ... / n``."""
    return " / ".join(str(i) for i in range(1, n + 1))


def _cell(m: dict, key: str) -> str:
    """One mode's per-joint figures of ``key``; a flag delay whose flag times the run did
    not record says so."""
    if key == "flag_delay" and "flag_time_recorded" in m and not m["flag_time_recorded"]:
        return "not recorded"
    return _joints(m.get(key) or [None] * joint_count(m))


def isolation_text(m: dict) -> str:
    """The isolation verdict of one mode's metrics, naming the view (joint or actuator
    flags) that was judged and the true set (faulty joints or actuators)."""
    if "isolation_view" not in m:
        return "–"
    if m["isolation_correct"] is None:
        return f"flagged joints {m.get('flagged_joints')}: {m['isolation_note']}"
    truth = m["isolation_truth"]
    return (
        f"{m['isolation_view']} flags {m['isolation_flagged']}, faulty {truth['kind']} "
        f"{truth['set']}, false alarms {m['isolation_false_alarms']}: "
        f"{'correct' if m['isolation_correct'] else 'WRONG'}"
    )


def results_table(metrics: dict, wall: dict | None) -> str:
    """The per-mode, per-joint table (markdown); joints as 1 / 2 / ... / n.  ``wall`` =
    {mode: s} of the headless loop, None for no wall-time row."""
    n = joint_count(*metrics.values())
    rows = [
        f"| metric (joints {joints_label(n)}) | "
        + " | ".join(m for m in MODES if m in metrics)
        + " |",
        "|---|" + "---|" * len([m for m in MODES if m in metrics]),
    ]
    items = [
        ("tracking RMS error before the fault (rad)", "rms_error_pre"),
        ("tracking RMS error, fault active (rad)", "rms_error_post"),
        ("max abs error, whole run (rad)", "max_error"),
        ("max abs error from onset, transient incl. (rad)", "max_error_post"),
        ("velocity estimate RMS error (rad/s)", "rms_velocity_error"),
        ("NN uncertainty RMS error, before the fault (rad/s²)", "rms_uncertainty_error_pre"),
        ("RMS of the true uncertainty Δ, before the fault (rad/s²)", "rms_uncertainty_pre"),
        (
            "NN error / RMS Δ while learning (2nd half of the window)",
            "rel_uncertainty_error_learning",
        ),
        ("NN error / RMS Δ frozen, until the fault", "rel_uncertainty_error_frozen"),
        ("fault estimate RMS error, fault active (rad/s²)", "rms_fault_error_post"),
        ("fault estimate RMS, before the fault (rad/s²)", "rms_fault_estimate_pre"),
        # The diagnosis' two times, named apart: when it dates the fault, when it raised
        # the alarm (diag_persistence / diag_confirm_ticks ticks later).
        ("onset estimate after T_f (s)", "onset_error"),
        ("flag delay after T_f (s)", "flag_delay"),
    ]
    modes = [m for m in MODES if m in metrics]
    if any("actuator_flag_delay" in metrics[m] for m in modes):
        items += [
            ("actuator onset estimate after T_f (s)", "actuator_onset_error"),
            ("actuator flag delay after T_f (s)", "actuator_flag_delay"),
        ]
    for label, key in items:
        cells = [_cell(metrics[m], key) for m in modes]
        rows.append(f"| {label} | " + " | ".join(cells) + " |")
    rows.append("| isolation | " + " | ".join(isolation_text(metrics[m]) for m in modes) + " |")
    rows.append(
        "| saturated ticks per joint | "
        + " | ".join(
            "not counted"
            if metrics[m].get("saturation_counts") is None
            else str(metrics[m]["saturation_counts"])
            for m in modes
        )
        + " |"
    )
    if wall is not None:  # a headless run's; a recorded run has none
        rows.append(
            "| wall time of the 20 s loop (s) | "
            + " | ".join(_f(wall.get(m), "{:.2f}") for m in modes)
            + " |"
        )
    return "\n".join(rows)


def targets_table(rows) -> str:
    out = ["| target | joint | measured | limit | met |", "|---|---|---|---|---|"]
    for name, joint, value, limit, ok in rows:
        out.append(f"| {name} | {joint} | {value:.3g} | {limit:g} | {'yes' if ok else 'NO'} |")
    return "\n".join(out)


def _ratio(a, b):
    return a / b if b else math.nan


#: Fig. 2 is judged "good uncertainty approximation" when the NN's RMS error is at most
#: this fraction of the RMS of Δ on every joint (the curves then overlap to the eye).
FIG2_LIMIT = 0.3


def _num(v):
    return [x for x in v if x is not None and math.isfinite(x)]


def _verdict(ok, why_not):
    return "yes" if ok else f"**no**: {why_not}"


def _window(w):
    return f"[{w[0]:.1f}, {w[1]:.1f}) s" if w else "–"


def claims(m: dict, train: dict | None = None) -> list:
    """Rows (paper, claim, measured, verdict) for one variant's per-mode metrics ``m``.

    ``train``: the metrics of a pre-training run; then the run in ``m`` has frozen weights
    and Fig. 2 is judged on the frozen NN in normal operation (all this run's NN does),
    with the pre-training run's learning-phase figure beside it.  Without ``train``, Fig. 2
    is judged on the NN while it learns (what the paper's Fig. 2 shows: "first in normal
    operation"), with the frozen network's figure beside it; a run that does not learn (the
    robust method's network, loaded frozen) is judged on its frozen network, by the same
    :data:`FIG2_LIMIT`.
    """
    nn, ftc = m.get("ctc_nn", {}), m.get("ftc", {})
    ref = ftc or nn
    f2 = nn or ftc  # the run fig2_uncertainty.png shows
    n = joint_count(ref, f2)
    none3 = [None] * n  # a blank per joint
    rel_l = f2.get("rel_uncertainty_error_learning", none3)
    rel_f = f2.get("rel_uncertainty_error_frozen", none3)
    robust = ref.get("observer_method") == "robust"
    if train is None and not _num(rel_l):  # no learning in the run: weights loaded
        judged = rel_f
        meas2 = (
            "NN trained once, loaded and frozen from the start "
            f"({_window(f2.get('nn_window_frozen_s'))}): NN RMS error "
            f"{_joints(f2.get('rms_uncertainty_error_frozen', none3))} rad/s² against "
            f"Δ of RMS {_joints(f2.get('rms_uncertainty_frozen', none3))} (ratio "
            f"{_joints(rel_f, '{:.2f}')})"
        )
    elif train is None:
        judged = rel_l
        meas2 = (
            f"while learning (second half of the learning window, "
            f"{_window(f2.get('nn_window_learning_s'))}): NN RMS error "
            f"{_joints(f2.get('rms_uncertainty_error_learning', none3))} rad/s² against Δ of RMS "
            f"{_joints(f2.get('rms_uncertainty_learning', none3))} (ratio "
            f"{_joints(rel_l, '{:.2f}')}); frozen afterwards "
            f"({_window(f2.get('nn_window_frozen_s'))}): ratio {_joints(rel_f, '{:.2f}')}"
        )
    else:
        judged = rel_f
        meas2 = (
            "frozen pre-trained NN in normal operation "
            f"({_window(f2.get('nn_window_frozen_s'))}): NN RMS error "
            f"{_joints(f2.get('rms_uncertainty_error_frozen', none3))} rad/s² against "
            f"Δ of RMS {_joints(f2.get('rms_uncertainty_frozen', none3))} (ratio "
            f"{_joints(rel_f, '{:.2f}')}); the pre-training run while learning "
            f"({_window(train.get('nn_window_learning_s'))}): ratio "
            f"{_joints(train.get('rel_uncertainty_error_learning', none3), '{:.2f}')}"
        )
    ok2 = len(_num(judged)) == n and max(_num(judged)) <= FIG2_LIMIT
    ratio = [
        _ratio(ftc["rms_error_post"][j], nn["rms_error_post"][j]) if ftc and nn else math.nan
        for j in range(n)
    ]
    # "Detected" is the alarm: judged on the flag delay (the onset estimate beside it).
    flagged = bool(ref.get("flag_time_recorded"))
    delays = _num(ref.get("flag_delay" if flagged else "onset_error") or none3)
    vel = _num(ref.get("rms_velocity_error", [None]))
    return [
        (
            "Fig. 2",
            "\"the neural network observer obtain[s] good uncertainty approximation\"",
            meas2,
            _verdict(ok2, f"NN error above {FIG2_LIMIT:g} of Δ's RMS on some joint"),
        ),
        (
            "Fig. 3",
            "without fault compensation (τ0 + τu) the fault degrades tracking",
            f"`ctc_nn` RMS error {_joints(nn.get('rms_error_pre', none3))} rad before, "
            f"{_joints(nn.get('rms_error_post', none3))} rad with the fault (≈ φ/K_P on joint 2: "
            "6/100 = 0.06 rad)",
            _verdict(
                bool(nn) and n > 1 and nn["rms_error_post"][1] > 5 * nn["rms_error_pre"][1],
                "the fault barely shows without τf",
            ),
        ),
        (
            "Fig. 4",
            "the fault is \"correctly detected, isolated and identified\"; mismatch from "
            "filtering and NN error",
            (
                f"flag delay {_joints(ref.get('flag_delay') or none3, '{:.4f}')} s after T_f"
                if flagged
                else "flag time not recorded"
            )
            + f", onset estimate {_joints(ref.get('onset_error') or none3, '{:.4f}')} s after "
            f"T_f; isolation: {isolation_text(ref)}; fault estimate RMS error "
            f"{_joints(ref.get('rms_fault_error_post', none3))} rad/s²",
            _verdict(
                bool(ref.get("isolation_correct")) and bool(delays) and max(delays) < 0.1,
                "wrong isolation, false alarm or "
                + ("flag" if flagged else "onset estimate")
                + " later than 0.1 s after T_f",
            ),
        ),
        (
            "Fig. 5",
            "with fault compensation \"the tracking performance is improved\"",
            f"`ftc` RMS error with the fault {_joints(ftc.get('rms_error_post', none3))} rad = "
            f"{_joints(ratio, '{:.2%}')} of `ctc_nn`'s",
            _verdict(
                bool(_num(ratio[1:])) and max(_num(ratio[1:])) <= 0.1,
                "ftc not below 10 % of ctc_nn on joints 2-3",
            ),
        ),
        (
            "Sec. 4",
            "velocity from the super-twisting observer converges in finite time",
            f"velocity RMS error {_joints(ref.get('rms_velocity_error', none3))} rad/s (t ≥ 1 s"
            + ("; the robust method's extended-state observer)" if robust else ")"),
            _verdict(bool(vel) and max(vel) < 0.01, "velocity RMS error above 0.01 rad/s"),
        ),
    ]


def claims_table(metrics: dict, pretrained: dict | None = None) -> str:
    """The paper's claims: one measured/verdict column pair per variant (markdown)."""
    a = claims(metrics)
    method = next(iter(metrics.values()), {}).get("observer_method", "paper")
    what = {"paper": "method paper: in-run learning, paper as printed"}.get(
        method, f"method {method}"
    )
    if not pretrained:
        rows = [
            f"| paper | claim (qualitative) | measured here ({what}) | reproduced |",
            "|---|---|---|---|",
        ]
        rows += [f"| {p} | {c} | {m} | {v} |" for p, c, m, v in a]
        return "\n".join(rows)
    b = claims(pretrained["metrics"], pretrained["train"])
    rows = [
        "| paper | claim (qualitative) | in-run learning (paper as printed) | reproduced "
        f"| pre-trained {pretrained['seconds']:g} s, frozen from the start | reproduced |",
        "|---|---|---|---|---|---|",
    ]
    rows += [
        f"| {p} | {c} | {m} | {v} | {m2} | {v2} |"
        for (p, c, m, v), (_, _, m2, v2) in zip(a, b, strict=False)
    ]
    return "\n".join(rows)


def write(
    outdir,
    metrics: dict,
    target_rows: list,
    wall: dict,
    figures: list,
    command: str,
    scenario: str,
    pretrained: dict | None = None,
) -> Path:
    """Write ``report.md`` and ``metrics.json`` into ``outdir``; return the report's path.

    ``pretrained`` (optional): the pre-trained variant, a dict with ``seconds``, ``k``,
    ``mode``, ``weights``, ``train`` (metrics of the pre-training run), ``metrics``
    (per mode), ``targets``, ``wall`` and ``figures``.
    """
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    doc = {
        "command": command,
        "scenario": scenario,
        "wall_time_s": wall,
        "modes": metrics,
        "targets": [
            dict(name=n, joint=j, value=v, limit=lim, met=ok) for n, j, v, lim, ok in target_rows
        ],
    }
    if pretrained:
        doc["pretrained"] = {
            "seconds": pretrained["seconds"],
            "k": pretrained["k"],
            "mode": pretrained["mode"],
            "weights_file": pretrained["weights"],
            "training_run": pretrained["train"],
            "wall_time_s": pretrained["wall"],
            "modes": pretrained["metrics"],
            "targets": [
                dict(name=n, joint=j, value=v, limit=lim, met=ok)
                for n, j, v, lim, ok in pretrained["targets"]
            ],
        }
    (out / "metrics.json").write_text(json.dumps(doc, indent=2))
    m = metrics
    fig_names = ", ".join(f"`{Path(p).name}`" for p in figures)
    all_met = all(r[4] for r in target_rows)
    f2 = m.get("ctc_nn") or m.get("ftc") or {}
    pre_text = (
        "The NN columns split what the old single figure \"before the fault, [1 s, T_f)\" "
        "mixed: the NN observer tracking Δ online while eq. 10-11 run (second half of the "
        f"learning window, {_window(f2.get('nn_window_learning_s'))}), which is what the paper's "
        "Fig. 2 shows, and the frozen network (eq. 13-14) afterwards until T_f "
        f"({_window(f2.get('nn_window_frozen_s'))}), on the return half of joint 1's 10 s "
        "period that the learning window has not seen. Fig. 2 counts as reproduced when the "
        f"judged ratio is at most {FIG2_LIMIT:g} on every joint. Both from the `ctc_nn` run "
        "(the one `fig2_uncertainty.png` shows).\n"
    )
    if pretrained:
        pm = pretrained["metrics"]
        p_all = all(r[4] for r in pretrained["targets"])
        pretrained_verdict = (
            "All targets met by the pre-trained variant too."
            if p_all
            else "The pre-trained variant does not meet every target (rows marked NO)."
        )
        pre_text += f"""
**Pre-trained variant.** The issue's workflow "trained weights can be saved to a file and
loaded, so a later run starts trained": {pretrained['seconds']:g} s of the scenario's normal
operation (no fault, `{pretrained['mode']}`, NN observer gain k = {pretrained['k']:g} 1/s, learning
from `learning_start` to the end) wrote `{Path(pretrained['weights']).name}`; every mode then ran
with `ftc_observers.weights_file` set to it, frozen from t = 0, so the diagnosis calibrates
on [0.5 s, 2.5 s) instead of [6.2 s, 8.2 s). The ROS graph runs the same variant with the
observer parameter override `weights_file:={pretrained['weights']}`. Figures of this
variant: `pretrained/` ({", ".join(f"`{Path(x).name}`" for x in pretrained['figures'])}).

**The targets below (and the exit status) are stated for the paper-as-printed in-run
learning variant.** The pre-trained variant's targets, for comparison:

{targets_table(pretrained['targets'])}

{pretrained_verdict}

Results per mode, pre-trained variant:

{results_table(pm, pretrained['wall'])}
"""
    text = f"""# Reproduction report: Van & Kang, ICIC 2013 (NN + second-order sliding mode FTC)

Produced by `{command}` from the scenario `{scenario}` (the file the ROS graph is run
with), on {platform.python_implementation()} {platform.python_version()},
{platform.machine()}. Figures: {fig_names}. Raw numbers: `metrics.json`.

Scenario: PUMA 560 joints 1-3 (AKB model), eq. 27 uncertainty, 20 s at a 1 ms tick, NN
learning in normal operation, fault φ = [0, 6, 4 sin t] rad/s² on joints 2 and 3 from
T_f = 10 s. Errors "before the fault" are over [1 s, T_f), "fault active" over
[T_f + 1 s, 20 s]; joints are listed {joints_label(joint_count(*m.values()))}.

## Paper's claims and this system's figures

{claims_table(m, pretrained)}

{pre_text}
## Targets

{targets_table(target_rows)}

{"All targets met." if all_met else "Not all targets are met: see the rows marked NO."}
Wall time of the 20 s scenario (the loop: plant, injector, observers, controller),
per mode: {", ".join(f"{k} {v:.2f} s" for k, v in wall.items())} (target < 5 s).

## Results per mode

{results_table(m, wall)}

The fault estimate φ̂ is the filtered equivalent output injection z̄_eq = ε + φ (eq. 20-23):
its error with the fault active contains the NN residual ε, which the "before the fault"
row shows on its own.

## Where this system departs from the paper, and why

1. **Velocity in the NN observer.** Eq. 8 and the cost of eq. 10-11 use the true velocity
   x2, which the paper's premise (position measurement only) does not provide. The NN
   observer uses the super-twisting estimate x̂2 in its place.
2. **Eq. 27 read with velocities.** The printed eq. 27 lost its dots; friction is a
   velocity term, so Δ' = [q̇1 + sin 3q1, 1.1 q̇2 + 0.8 sin 2q2, 0.8 q̇3 + 1.1 sin q3] N·m.
3. **Implicit super-twisting discretization.** At the graph's 1 ms step an explicit
   Euler super-twisting observer with the paper's filter constant a = 0.002 s
   reconstructs nothing usable (its ripple scales with step/a); the set-valued implicit
   discretization is chattering-free at 1 kHz and keeps a = 0.002 s.
4. **Gains and trajectory chosen here** (the paper gives none): K_P = 100 s⁻²,
   K_V = 20 s⁻¹ (critically damped, ω_n = 10 rad/s); q_d = q0 + A (1 − cos 2πft),
   A = [0.6, 0.4, 0.3] rad, f = [0.1, 0.2, 0.3] Hz, which starts at rest at q0 and
   repeats every 10 s, so the arm does after the fault what it did before.
5. **Torque limits** [97.6, 186.4, 89.4] N·m (PUMA 560, not in the paper) are applied by
   the controller and the plant; the saturated-ticks row reports them.
6. **τf from t = 0.** Eq. 26 is applied as printed, τf = −M z̄_eq in `ftc` mode from the
   start, not only after detection (the graph carries φ̂, not the detection flag, to the
   controller). Before the fault z̄_eq ≈ ε, so τf also removes what the NN leaves: `ftc`'s
   pre-fault error is far below `ctc_nn`'s, which makes the "twice its own pre-fault
   error" target stricter than a comparison with `ctc_nn`.
7. **NN learning phase and detection rule.** The NN learns over a fixed window in normal
   operation and is then frozen (eq. 13-14); detection uses thresholds calibrated on a
   fault-free window after learning (the paper reads detection off its Fig. 4). Both
   are parameters of the `ftc_observers` section. The NN's free choices (observer gain
   k, input scaling, initial weights; the paper gives none) and their measured effect
   are in `src/ftc_observers/README.md`.
8. **Discrete time.** Torque and fault are held over each 1 ms tick (zero-order hold);
   the plant integrates with RK4 at 0.1 ms. The paper's simulation setup is not stated.
"""
    path = out / "report.md"
    path.write_text(text)
    return path
