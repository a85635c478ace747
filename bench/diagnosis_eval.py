"""Diagnosis under real sensors and faults: the paper's method beside the robust default.

    python bench/diagnosis_eval.py [--cases sensors,blind,actuator,large,sweep,oracle,fault_free]
                                   [--fault-free-hours 1] [--fault-free-sensor quant]
                                   [--fault-free-references 0.8,0.3] [--fault-free-signed]
                                   [--sweep-runs 96] [--weights PATH] [--json PATH]

Headless runs of the project's cores (the loop of ``ftc_analysis.headless.run``, the paper
scenario file, ``ftc`` mode unless stated), with the observer's ``method`` set to ``paper``
or ``robust``.  Each case prints one line per configuration:

* ``flag``: when the diagnosis raised each joint's flag, after the fault onset T_f (s);
  ``onset``: the diagnosis' onset estimate minus T_f (s): two different things;
* ``j1``: joint 1 (never faulty here) flagged or not; ``act``: the actuator-space flags
  (robust only);
* ``phi err``: RMS of φ̂ − φ from T_f + 1 s (rad/s²), against the true fault (not the
  lumped disturbance);
* ``trk pre / post``: RMS tracking error q_d − q over [1 s, T_f) and from T_f + 1 s (rad).

Cases:

``sensors``   noise-free, quantization 2.5e-5 rad, Gaussian noise 1e-5 rad, the
              ``puma560_encoder`` preset; paper fault at 10 s; plus ``ctc_nn`` for reference.
``blind``     the paper fault at 1 s, 2 s and 4 s (inside the NN's learning phase), robust
              with its default pre-trained NN and with in-run learning (``nn_pretrained``
              false: learning 0.2-6.2 s, stopped on the flag).
``actuator``  loss of effectiveness 30 % on actuator 2, torque bias 10 N·m on actuator 2.
``large``     constant faults of 12.5, 14, 20, 30 rad/s² on joint 2 (α = 12 for the STO).
``sweep``     constant faults of random size (0.25-4 rad/s², log-uniform) on one random
              joint at a random onset in [3, 9] s, random trajectory, quantization
              2.5e-5 rad: detection rate per size band, isolation, flag delays.
``inrun``     fault-free 30 s runs on 8 random references: largest |φ̂| after 6.2 s with
              in-run learning (``nn_pretrained`` false) and with the pretrained NN.
``order``     ESO order 1 against 2 (noise 1e-5 rad), noise-free bandwidth cap 200 / 500.
``oracle``    the paper table's tracking errors (``ftc_analysis.metrics``, as ``make report``
              prints them: RMS before and with the fault, largest) of the baselines
              ``ctc`` and ``ctc_nn``, noise-free, with the paper's method, the robust one,
              and an exact observer (``headless.run(oracle=True)``: the true velocity and
              Δ, evaluation only).
``design``    the noise design per sensor (no run): ESO bandwidths, σ_d, σ̄ of the low-passed
              residual, both tests' thresholds; the campaign's sensors included.
``fault_free`` fault-free runs of 200 s with random trajectories (amplitudes 0.2-0.8 rad,
              frequencies 0.05-0.3 Hz, or ``--fault-free-references``) and NN seeds
              under quantization (or
              ``--fault-free-sensor``): false alarms of either view, the largest |d̂| as a
              fraction of its threshold, and the largest |d̂| (rad/s²) and |M d̂| (N·m): with
              the sensor ``none``, the model residual the bounds b and B must cover.

The evaluation reads the plant's true state and fault to score; the observer sees only
the measured positions and the torque.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time

import numpy as np
from diagnosis_refit import random_traj  # the refit's references (bench/ is on sys.path)
from numba import njit

from ftc_analysis import headless as hl
from ftc_analysis import metrics

#: Largest reference amplitude (rad) and frequency (Hz) of the random references.
REFS = (0.8, 0.3)
#: Observer parameters of every run (``--weights``: the NN weights file to evaluate).
OBSERVER: dict = {}
QUANT = 2.5e-5  # rad
NOISE = 1e-5  # rad


def sensor(kind: str) -> tuple[dict, dict]:
    """(puma_sim overrides, ftc_observers overrides) of a sensor setting."""
    if kind == "none":
        return {}, {}
    if kind == "quant":
        return {"quantization": QUANT}, {"sensor_resolution": [QUANT] * 3}
    if kind == "noise":
        return {"noise_std": NOISE}, {"sensor_noise_std": NOISE}
    if kind == "puma560":
        return {"sensor_preset": "puma560_encoder"}, {"sensor_preset": "puma560_encoder"}
    raise ValueError(kind)


def run(mode="ftc", method="robust", sens="none", inj=None, ctrl=None, obs=None, dur=20.0):
    """One headless run (``ftc_analysis.headless.run``, the compiled loop); returns a dict
    of its series, the robust method's actuator view included."""
    ps_ov, obs_ov = sensor(sens)
    own = OBSERVER if (obs or {}).get("nn_pretrained", True) else {}  # not for in-run learning
    obs_ov = {**obs_ov, **own, "method": method, **(obs or {})}
    ov = {
        "ftc_observers": obs_ov,
        "puma_sim": ps_ov,
        "fault_injector": inj or {},
        "ftc_controller": dict(ctrl or {}, mode=mode),
    }
    s = hl.run(hl.Scenario.load(None, ov), duration=dur)
    return {
        "t": s.t,
        "q": s.q,
        "fault_hat": s.fault_hat,
        "z_eq": s.z_eq,  # the residual the robust tests judge, d̂ (rad/s²)
        "fault": s.fault,
        "q_ref": s.q_ref,
        "status": s.status,
        "actuator_status": s.actuator_status,
        "torque_fault_hat": s.torque_fault_hat,
        "thresholds": np.array(s.info["thresholds"]),  # rad/s², fixed once armed (robust)
        "slow_thresholds": np.array(s.info["slow_thresholds"]),
        "slow_time_constant": s.info["slow_time_constant"],
        "onset_est": s.detection_time,
        "T_f": s.fault_onset,
        "diverged": s.info["diverged"],
    }


def first(t, flags):
    """Per column: time of the first nonzero flag (s) or nan."""
    return np.array([t[np.argmax(c > 0)] if c.any() else math.nan for c in flags.T])


def score(r) -> dict:
    t, tf = r["t"], r["T_f"]
    e = r["q_ref"] - r["q"]
    pre = (t >= 1.0) & (t < tf)
    post = t >= tf + 1.0
    err = r["fault_hat"] - r["fault"]
    rms = metrics.rms  # per joint over the rows of a mask, nan if none
    flag = first(t, r["status"]) - tf
    aflag = first(t, r["actuator_status"]) - tf
    return {
        "flag": flag,
        "onset": r["onset_est"] - tf,
        "act_flag": aflag,
        "alarm_before_Tf": bool((r["status"][t < tf] > 0).any()),
        "phi_err": rms(err, post),
        "trk_pre": rms(e, pre),
        "trk_post": rms(e, post),
        "max_trk": float(np.abs(e[t >= 1.0]).max()),
        "diverged": r["diverged"],
    }


def fmt(v, p=3):
    return " / ".join("–" if not np.isfinite(x) else f"{x:.{p}g}" for x in v)


def line(tag, s):
    print(
        f"  {tag:<34} flag T_f+ {fmt(s['flag'])} s | onset T_f+ {fmt(s['onset'])} s | "
        f"act T_f+ {fmt(s['act_flag'])} s | early alarm {'yes' if s['alarm_before_Tf'] else 'no'}"
        f" | phi err {fmt(s['phi_err'])} rad/s² | trk pre {fmt(s['trk_pre'])} post "
        f"{fmt(s['trk_post'])} rad | max {s['max_trk']:.3g} rad"
        + (" | DIVERGED" if s["diverged"] else "")
    )
    sys.stdout.flush()


def case_sensors(out):
    print("sensors: paper fault at T_f = 10 s, ftc (and ctc_nn)")
    for sens in ("none", "quant", "noise", "puma560"):
        for method in ("paper", "robust"):
            s = score(run("ftc", method, sens))
            out.append(("sensors", sens, method, "ftc", s))
            line(f"{sens}, {method}, ftc", s)
        s = score(run("ctc_nn", "robust", sens))
        out.append(("sensors", sens, "robust", "ctc_nn", s))
        line(f"{sens}, robust, ctc_nn", s)


def case_blind(out):
    print("blind start: paper fault during start-up / NN learning (learning 0.2-6.2 s)")
    variants = (
        ("paper", "paper", {}),
        ("robust", "robust", {}),
        ("robust in-run", "robust", {"nn_pretrained": False}),
    )
    for onset in (1.0, 2.0, 4.0):
        for name, method, obs in variants:
            s = score(run("ftc", method, "quant", inj={"fault.onset": onset}, obs=obs))
            out.append(("blind", onset, name, "ftc", s))
            line(f"onset {onset} s, {name}, quant", s)


def case_actuator(out):
    print("actuator faults on actuator 2 at 10 s (quantization 2.5e-5 rad)")
    faults = {
        "LoE 30 % act. 2": {
            "fault.shape": "loss_of_effectiveness",
            "fault.joints": [2],
            "fault.magnitude": [0.0, 0.3, 0.0],
        },
        "bias 10 N·m act. 2": {
            "fault.shape": "torque_bias",
            "fault.joints": [2],
            "fault.magnitude": [0.0, 10.0, 0.0],
        },
    }
    for name, inj in faults.items():
        for method in ("paper", "robust"):
            s = score(run("ftc", method, "quant", inj=inj))
            out.append(("actuator", name, method, "ftc", s))
            line(f"{name}, {method}", s)


def case_large(out):
    print("large constant faults on joint 2 at 10 s (quantization 2.5e-5 rad)")
    for mag in (12.5, 14.0, 20.0, 30.0):
        inj = {"fault.shape": "constant", "fault.joints": [2], "fault.magnitude": [0.0, mag, 0.0]}
        for method in ("paper", "robust"):
            s = score(run("ftc", method, "quant", inj=inj))
            out.append(("large", mag, method, "ftc", s))
            line(f"{mag} rad/s² j2, {method}", s)


def case_sweep(out, runs: int, method: str = "robust", seed: int = 1):
    print(f"sweep: {runs} runs, constant fault on one joint, quantization, {method}")
    rng = np.random.default_rng(seed)
    rows = []
    for _ in range(runs):
        mag = float(np.exp(rng.uniform(np.log(0.25), np.log(4.0)))) * rng.choice((-1, 1))
        j = int(rng.integers(1, 4))
        onset = float(rng.uniform(3.0, 9.0))
        m = [0.0, 0.0, 0.0]
        m[j - 1] = mag
        inj = {
            "fault.shape": "constant",
            "fault.joints": [j],
            "fault.magnitude": m,
            "fault.onset": onset,
        }
        obs = {"nn_seed": int(rng.integers(0, 1000))}
        ctrl = random_traj(rng, *REFS)
        r = run("ftc", method, "quant", inj=inj, ctrl=ctrl, obs=obs, dur=onset + 1.0)
        s = score(r)
        flagged = np.isfinite(s["flag"])
        rows.append(
            {
                "mag": abs(mag),
                "joint": j,
                "detected": bool(flagged[j - 1]),
                "isolated": bool(flagged[j - 1] and flagged.sum() == 1),
                "early": s["alarm_before_Tf"],
                "delay": float(s["flag"][j - 1]),
            }
        )
    bands = [(0.25, 0.5), (0.5, 1.0), (1.0, 2.0), (2.0, 4.01)]
    for lo, hi in bands:
        b = [r for r in rows if lo <= r["mag"] < hi]
        if not b:
            continue
        det = sum(r["detected"] for r in b)
        iso = sum(r["isolated"] for r in b)
        d = np.array([r["delay"] for r in b if r["detected"]])
        med = f"{np.median(d) * 1e3:.0f}" if d.size else "–"
        p95 = f"{np.percentile(d, 95) * 1e3:.0f}" if d.size else "–"
        early = sum(r["early"] for r in b)
        print(
            f"  |φ| {lo:g}-{hi:g} rad/s²: {len(b)} runs, "
            f"detected {det} ({100 * det / len(b):.0f} %),"
            f" isolated {iso}, alarms before onset {early}, flag delay median {med} ms,"
            f" p95 {p95} ms"
        )
    out.append(("sweep", method, rows))
    sys.stdout.flush()


@njit(cache=True)
def low_pass(x, c):
    """d̄_k = d̄_{k-1} + c (x_k − d̄_{k-1}) from d̄_0 = x_0, per column: the diagnoser's
    low-passed residual (``diag_slow_time_constant``), recomputed from the series."""
    out = np.empty_like(x)
    for j in range(x.shape[1]):
        acc = x[0, j]
        for k in range(x.shape[0]):
            acc += c * (x[k, j] - acc)
            out[k, j] = acc
    return out


def case_fault_free(
    out,
    hours: float,
    duration: float = 200.0,
    seed: int = 2,
    sens="quant",
    refs=(0.8, 0.3),
    signed=False,
):
    runs = max(1, int(round(hours * 3600.0 / duration)))
    print(
        f"fault-free: {runs} runs of {duration:g} s ({runs * duration / 3600:.2f} h), sensor "
        f"{sens}, references up to {refs[0]:g} rad and {refs[1]:g} Hz"
        + (", amplitudes of either sign" if signed else "")
    )
    rng = np.random.default_rng(seed)
    alarms, worst, slow_worst = 0, np.zeros(3), np.zeros(3)
    peak, tpeak = np.zeros(3), np.zeros(3)
    for i in range(runs):
        obs = {"nn_seed": int(rng.integers(0, 1000))}
        inj = {"arm_on_start": False}
        ctrl = random_traj(rng, *refs, signed)
        r = run("ftc", "robust", sens, inj=inj, ctrl=ctrl, obs=obs, dur=duration)
        m = r["t"] >= 0.5
        d = np.abs(r["z_eq"][m])
        worst = np.maximum(worst, (d / r["thresholds"]).max(0))
        if r["slow_time_constant"] > 0.0:
            d_bar = np.abs(low_pass(r["z_eq"][m], 1.0 - math.exp(-1e-3 / r["slow_time_constant"])))
            slow_worst = np.maximum(slow_worst, (d_bar / r["slow_thresholds"]).max(0))
        peak = np.maximum(peak, d.max(0))
        tpeak = np.maximum(tpeak, np.abs(r["torque_fault_hat"][m]).max(0))
        a = int((r["status"][-1] > 0).sum() + (r["actuator_status"][-1] > 0).sum())
        alarms += a
        if a:
            print(
                f"    false alarm: joints {r['status'][-1]}, actuators "
                f"{r['actuator_status'][-1]}, ratio {fmt(worst)}"
            )
        if (i + 1) % 10 == 0:
            print(
                f"    {(i + 1) * duration / 3600:.2f} h: {alarms} false alarms, largest ratio "
                f"{fmt(worst)}"
            )
            sys.stdout.flush()
    print(
        f"  {runs * duration / 3600:.2f} h simulated: {alarms} false alarms (joint and actuator "
        f"flags); largest |d̂| / threshold per joint {fmt(worst)}, low-passed d̄ / its "
        f"threshold {fmt(slow_worst)}; largest |d̂| {fmt(peak)} rad/s², largest |M d̂| "
        f"{fmt(tpeak)} N·m"
    )
    out.append(("fault_free", runs * duration, alarms, worst, slow_worst, peak, tpeak))
    sys.stdout.flush()


def case_inrun(out, runs: int = 8, seed: int = 7):
    """Fault-free 30 s runs: largest |φ̂| after 6.2 s, in-run learning against pretrained."""
    print(f"in-run learning (0.2-6.2 s) against the pretrained NN: {runs} random references")
    rng = np.random.default_rng(seed)
    for name, obs in (("in-run", {"nn_pretrained": False}), ("pretrained", {})):
        worst, alarms = np.zeros(3), 0
        for _ in range(runs):
            o = dict(obs, nn_seed=int(rng.integers(0, 1000)))
            ctrl = random_traj(rng, *REFS)
            r = run("ftc", "robust", "quant", {"arm_on_start": False}, ctrl, o, 30.0)
            worst = np.maximum(worst, np.abs(r["fault_hat"][r["t"] >= 6.2]).max(0))
            alarms += int(r["status"][-1].any())
        print(
            f"  {name:<10} largest |φ̂| after 6.2 s {fmt(worst)} rad/s², runs with an alarm "
            f"{alarms} / {runs}"
        )
        out.append(("inrun", name, worst, alarms))


#: The noise designs printed by the ``design`` case: the sensors above and the campaign's
#: ``standard`` ones (rad per count, noise std rad), ftc_observers overrides.
DESIGNS = {
    "quantization 2.5e-5 rad": {"sensor_resolution": [QUANT] * 3},
    "noise 1e-5 rad": {"sensor_noise_std": NOISE},
    "puma560_encoder": {"sensor_preset": "puma560_encoder"},
    "enc18, 2.4e-5 rad": {"sensor_resolution": [2.4e-5] * 3},
    "enc16, 9.6e-5 rad": {"sensor_resolution": [9.6e-5] * 3},
    "noise 1e-4 rad": {"sensor_noise_std": 1e-4},
}


def case_design(out):
    """The robust method's design per sensor: ESO bandwidth, noise std of d̂ and of d̄ (the
    low-passed residual), and the two tests' thresholds (no run)."""
    from ftc_observers.pipeline import ObserverPipeline, params_from_values

    print("noise design of the robust method (per joint)")
    base = hl.Scenario.load(None).observer
    for name, ov in DESIGNS.items():
        pipe = ObserverPipeline(params_from_values(dict(base, method="robust", **ov)))
        d = pipe.rdiag
        ratio = np.array(d.slow_sigma) / np.array(d.sigma)
        print(
            f"  {name:<26} ω0 {fmt(pipe.eso_bandwidths)} rad/s | σ_d {fmt(d.sigma)} | σ̄ "
            f"{fmt(d.slow_sigma, 2)} rad/s² (σ̄/σ_d {fmt(ratio, 2)}) | thresholds "
            f"{fmt(d.thresholds)}, low-passed {fmt(d.slow_thresholds)} rad/s²"
        )
        out.append(("design", name, pipe.eso_bandwidths, d.sigma, d.slow_sigma))


def case_oracle(out):
    """The paper table's tracking errors beside those of an exact observer."""
    print(
        "oracle: paper scenario, noise-free; tracking error (rad): RMS before the fault, with "
        "it, largest"
    )
    for mode in ("ctc", "ctc_nn"):  # the modes that read x̂2 and Δ̂ alone, not φ̂
        for tag, method, oracle in (
            ("paper", "paper", False),
            ("robust", "robust", False),
            ("oracle", "robust", True),
        ):
            ov = {
                "ftc_observers": {**OBSERVER, "method": method},
                "ftc_controller": {"mode": mode},
            }
            m = metrics.of_series(hl.run(hl.Scenario.load(None, ov), oracle=oracle))
            pre, post, top = m["rms_error_pre"], m["rms_error_post"], m["max_error"]
            out.append(("oracle", mode, tag, {"trk_pre": pre, "trk_post": post, "max": top}))
            print(
                f"  {mode:>6}, {tag:<6} pre {fmt(pre, 5)} | with the fault {fmt(post, 5)} | "
                f"largest {fmt(top, 5)}"
            )
            sys.stdout.flush()


def case_order(out):
    """ESO order 1 against 2, and the noise-free bandwidth cap, on the paper fault."""
    print("ESO order and bandwidth (paper fault at 10 s)")
    for tag, sens, obs in (
        ("noise 1e-5 rad, eso_order 1", "noise", {"eso_order": 1}),
        ("noise 1e-5 rad, eso_order 2", "noise", {"eso_order": 2}),
        ("noise-free, eso_max_bandwidth 200", "none", {"eso_max_bandwidth": 200.0}),
        ("noise-free, eso_max_bandwidth 500", "none", {"eso_max_bandwidth": 500.0}),
    ):
        s = score(run("ftc", "robust", sens, obs=obs))
        out.append(("order", tag, s))
        line(tag, s)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument(
        "--cases",
        default="sensors,blind,actuator,large,sweep,inrun,order,oracle,design,fault_free",
    )
    ap.add_argument("--fault-free-hours", type=float, default=1.0)
    ap.add_argument("--sweep-runs", type=int, default=96)
    ap.add_argument("--fault-free-seed", type=int, default=2, help="seed of the references")
    ap.add_argument(
        "--fault-free-references",
        default="0.8,0.3",
        help="largest reference amplitude (rad) and frequency (Hz) of the fault-free case",
    )
    ap.add_argument(
        "--fault-free-signed", action="store_true", help="reference amplitudes of either sign"
    )
    ap.add_argument(
        "--fault-free-sensor",
        default="quant",
        choices=("none", "quant", "noise", "puma560"),
        help="sensor of the fault-free case (none: the model residual alone)",
    )
    ap.add_argument("--weights", help="NN weights file (.npz) instead of the packaged one")
    ap.add_argument("--json", help="write the figures to this JSON file")
    a = ap.parse_args(argv)
    if a.weights:
        OBSERVER["weights_file"] = a.weights
    out: list = []
    t0 = time.perf_counter()
    for c in a.cases.split(","):
        if c == "sensors":
            case_sensors(out)
        elif c == "blind":
            case_blind(out)
        elif c == "actuator":
            case_actuator(out)
        elif c == "large":
            case_large(out)
        elif c == "sweep":
            case_sweep(out, a.sweep_runs)
        elif c == "inrun":
            case_inrun(out)
        elif c == "order":
            case_order(out)
        elif c == "design":
            case_design(out)
        elif c == "oracle":
            case_oracle(out)
        elif c == "fault_free":
            refs = tuple(float(x) for x in a.fault_free_references.split(","))
            case_fault_free(
                out, a.fault_free_hours, seed=a.fault_free_seed, sens=a.fault_free_sensor,
                refs=refs, signed=a.fault_free_signed,
            )  # fmt: skip
        else:
            ap.error(f"unknown case {c!r}")
    print(f"({time.perf_counter() - t0:.0f} s wall)")
    if a.json:

        def conv(o):
            if isinstance(o, np.ndarray):
                return o.tolist()
            if isinstance(o, (np.floating, np.integer, np.bool_)):
                return o.item()
            raise TypeError(type(o))

        with open(a.json, "w") as fh:
            json.dump(out, fh, default=conv, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
