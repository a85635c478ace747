"""The reproduction report (markdown) and results table from per-mode metrics.

Every number in the report is computed by :mod:`ftc_bringup.metrics` from the run it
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
    return " / ".join(_f(x, fmt) for x in v)


def results_table(metrics: dict, wall: dict) -> str:
    """The per-mode, per-joint table (markdown); joints as 1 / 2 / 3."""
    rows = ["| metric (joints 1 / 2 / 3) | " + " | ".join(m for m in MODES if m in metrics) + " |",
            "|---|" + "---|" * len([m for m in MODES if m in metrics])]
    items = [
        ("tracking RMS error before the fault (rad)", "rms_error_pre"),
        ("tracking RMS error, fault active (rad)", "rms_error_post"),
        ("max abs error, whole run (rad)", "max_error"),
        ("max abs error from onset, transient incl. (rad)", "max_error_post"),
        ("velocity estimate RMS error (rad/s)", "rms_velocity_error"),
        ("NN uncertainty RMS error, before the fault (rad/s²)", "rms_uncertainty_error_pre"),
        ("RMS of the true uncertainty Δ, before the fault (rad/s²)", "rms_uncertainty_pre"),
        ("fault estimate RMS error, fault active (rad/s²)", "rms_fault_error_post"),
        ("fault estimate RMS, before the fault (rad/s²)", "rms_fault_estimate_pre"),
        ("detection delay after T_f (s)", "detection_delay"),
    ]
    modes = [m for m in MODES if m in metrics]
    for label, key in items:
        cells = [_joints(metrics[m].get(key, [None] * 3)) for m in modes]
        rows.append(f"| {label} | " + " | ".join(cells) + " |")
    iso = [f"flagged {metrics[m].get('flagged_joints')}, faulty {metrics[m].get('faulty_joints')}, "
           f"false alarms {metrics[m].get('false_alarm_joints')}: "
           f"{'correct' if metrics[m].get('isolation_correct') else 'WRONG'}" for m in modes]
    rows.append("| isolation | " + " | ".join(iso) + " |")
    rows.append("| saturated ticks per joint | "
                + " | ".join(str(metrics[m].get("saturation_counts")) for m in modes) + " |")
    rows.append("| wall time of the 20 s loop (s) | "
                + " | ".join(_f(wall.get(m), "{:.2f}") for m in modes) + " |")
    return "\n".join(rows)


def targets_table(rows) -> str:
    out = ["| target | joint | measured | limit | met |", "|---|---|---|---|---|"]
    for name, joint, value, limit, ok in rows:
        out.append(f"| {name} | {joint} | {value:.3g} | {limit:g} | {'yes' if ok else 'NO'} |")
    return "\n".join(out)


def _ratio(a, b):
    return a / b if b else math.nan


def write(outdir, metrics: dict, target_rows: list, wall: dict, figures: list,
          command: str, scenario: str) -> Path:
    """Write ``report.md`` and ``metrics.json`` into ``outdir``; return the report's path."""
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    (out / "metrics.json").write_text(json.dumps(
        {"command": command, "scenario": scenario, "wall_time_s": wall, "modes": metrics,
         "targets": [dict(name=n, joint=j, value=v, limit=lim, met=ok)
                     for n, j, v, lim, ok in target_rows]}, indent=2))
    m = metrics
    nn, ftc = m.get("ctc_nn", {}), m.get("ftc", {})
    ref = ftc or nn
    nn_err = ref.get("rms_uncertainty_error_pre", [math.nan] * 3)
    nn_rms = ref.get("rms_uncertainty_pre", [math.nan] * 3)
    nn_rel = [_ratio(a, b) for a, b in zip(nn_err, nn_rms)]
    ratio = [_ratio(ftc["rms_error_post"][j], nn["rms_error_post"][j]) if ftc and nn else math.nan
             for j in range(3)]
    def verdict(ok, why_not):
        return "yes" if ok else f"**no**: {why_not}"

    def num(v):
        return [x for x in v if x is not None and math.isfinite(x)]

    v2 = verdict(bool(num(nn_rel)) and max(num(nn_rel)) <= 0.3,
                 "the NN leaves most of Δ (error/RMS above 0.3)")
    v3 = verdict(bool(nn) and nn["rms_error_post"][1] > 5 * nn["rms_error_pre"][1],
                 "the fault barely shows without τf")
    delays = num(ref.get("detection_delay", [None] * 3))
    v4 = verdict(bool(ref.get("isolation_correct")) and bool(delays) and max(delays) < 0.1,
                 "wrong isolation, false alarm or detection later than 0.1 s")
    v5 = verdict(bool(num(ratio[1:])) and max(num(ratio[1:])) <= 0.1,
                 "ftc not below 10 % of ctc_nn on joints 2-3")
    vv = verdict(bool(num(ref.get("rms_velocity_error", [None]))) and
                 max(num(ref.get("rms_velocity_error", [None]))) < 0.01,
                 "velocity RMS error above 0.01 rad/s")
    fig_names = ", ".join(f"`{Path(p).name}`" for p in figures)
    all_met = all(r[4] for r in target_rows)
    text = f"""# Reproduction report: Van & Kang, ICIC 2013 (NN + second-order sliding mode FTC)

Produced by `{command}` from the scenario `{scenario}` (the file the ROS graph is run
with), on {platform.python_implementation()} {platform.python_version()},
{platform.machine()}. Figures: {fig_names}. Raw numbers: `metrics.json`.

Scenario: PUMA 560 joints 1-3 (AKB model), eq. 27 uncertainty, 20 s at a 1 ms tick, NN
learning in normal operation, fault φ = [0, 6, 4 sin t] rad/s² on joints 2 and 3 from
T_f = 10 s. Errors "before the fault" are over [1 s, T_f), "fault active" over
[T_f + 1 s, 20 s]; joints are listed 1 / 2 / 3.

## Paper's claims and this system's figures

| paper | claim (qualitative) | measured here | reproduced |
|---|---|---|---|
| Fig. 2 | "the neural network observer obtain[s] good uncertainty approximation" | NN RMS error before the fault {_joints(nn_err)} rad/s² against an uncertainty of RMS {_joints(nn_rms)} rad/s² (ratio {_joints(nn_rel, "{:.2f}")}) | {v2} |
| Fig. 3 | without fault compensation (τ0 + τu) the fault degrades tracking | `ctc_nn` RMS error {_joints(nn.get("rms_error_pre", [None]*3))} rad before, {_joints(nn.get("rms_error_post", [None]*3))} rad with the fault (≈ φ/K_P on joint 2: 6/100 = 0.06 rad) | {v3} |
| Fig. 4 | the fault is "correctly detected, isolated and identified"; mismatch from filtering and NN error | detection {_joints(ref.get("detection_delay", [None]*3), "{:.4f}")} s after T_f; flagged joints {ref.get("flagged_joints")} (faulty {ref.get("faulty_joints")}, false alarms {ref.get("false_alarm_joints")}); fault estimate RMS error {_joints(ref.get("rms_fault_error_post", [None]*3))} rad/s² | {v4} |
| Fig. 5 | with fault compensation "the tracking performance is improved" | `ftc` RMS error with the fault {_joints(ftc.get("rms_error_post", [None]*3))} rad = {_joints(ratio, "{:.2%}")} of `ctc_nn`'s | {v5} |
| Sec. 4 | velocity from the super-twisting observer converges in finite time | velocity RMS error {_joints(ref.get("rms_velocity_error", [None]*3))} rad/s (t ≥ 1 s) | {vv} |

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
   are parameters of the `ftc_observers` section.
8. **Discrete time.** Torque and fault are held over each 1 ms tick (zero-order hold);
   the plant integrates with RK4 at 0.1 ms. The paper's simulation setup is not stated.
"""
    path = out / "report.md"
    path.write_text(text)
    return path
