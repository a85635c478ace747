"""Measure the observer targets on the paper's scenario, headless (no ROS).

    python -m ftc_analysis.evaluate_observers [--duration 16] [--quick]

Scenario: the plant of ``puma_sim.plant`` (RK4 0.1 ms, eq. 27 uncertainty) at a 1 kHz graph
rate, q(0) = 0, closed by the FTC law of eq. 24-26 on the observer's outputs
(computed torque on x̂2 with Kp = 100, Kv = 20, minus M(y)(Δ̂ + φ̂)), reference
q_d,i(t) = a_i (1 - cos w_i t) with a = (0.8, 0.6, 0.7) rad, w = (1.0, 0.8, 1.2) rad/s,
and the paper's fault φ = [0, 6, 4 sin t] rad/s² abrupt (β = step) at T_f = 10 s.

Printed per configuration (implicit / explicit STO; noise-free / measurement noise /
quantization), per joint:

* velocity estimate RMS error from 0.5 s (rad/s);
* fault estimate RMS error from T_f + 0.5 s, against the lumped disturbance the EOI
  reconstructs, φ + Δ - Δ̂ (φ̂ minus residual uncertainty, eq. 23) (rad/s²);
* NN: RMS of Δ̂ - Δ over the last second of learning and over [learning end, T_f] (rad/s²);
* diagnosis: thresholds, detection delay after T_f (flag time and onset estimate), false
  alarms before T_f, joint 1 flagged or not;
* mean wall time of one pipeline update (µs).

The evaluation reads the plant's true state to score the estimates; the observer sees only
the measured positions and the torque.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from ftc_analysis.metrics import rms
from ftc_common.timebase import seconds, tick_ns
from ftc_observers.pipeline import ObserverParams, ObserverPipeline
from puma560_model import akb_model as akb
from puma_sim.plant import PlantParams, PumaPlant, uncertainty_acceleration

REF_AMPLITUDE = (0.8, 0.6, 0.7)  # rad
REF_FREQUENCY = (1.0, 0.8, 1.2)  # rad/s
FAULT_TIME = 10.0  # s
#: Measurement imperfections evaluated (rad): white noise std, and encoder resolution
#: 2π / 2^20 (a 20-bit absolute encoder on the joint).
NOISE_STD = 1e-6
QUANTIZATION = 2.0 * math.pi / 2**20


def reference(t: float):
    """q_d, q̇_d, q̈_d at t (rad, rad/s, rad/s²)."""
    q, qd, qdd = [], [], []
    for a, w in zip(REF_AMPLITUDE, REF_FREQUENCY, strict=False):
        q.append(a * (1.0 - math.cos(w * t)))
        qd.append(a * w * math.sin(w * t))
        qdd.append(a * w * w * math.cos(w * t))
    return q, qd, qdd


def paper_fault(t: float, fault_time: float = FAULT_TIME):
    """φ = [0, 6, 4 sin t] rad/s² from t = fault_time (abrupt), zero before."""
    if t < fault_time:
        return (0.0, 0.0, 0.0)
    return (0.0, 6.0, 4.0 * math.sin(t))


def ftc_torque(t: float, y, est, kp: float = 100.0, kv: float = 20.0, compensate=True):
    """Eq. 24-26 on the observer's estimates (N·m)."""
    qd_, vd, ad = reference(t)
    x2 = est.x2_hat
    m, hb = akb.mass_and_bias(y, x2)
    v = [ad[i] + kv * (vd[i] - x2[i]) + kp * (qd_[i] - y[i]) for i in range(3)]
    if compensate:
        v = [v[i] - est.delta_hat[i] - est.fault_hat[i] for i in range(3)]
    mv = akb.mass_times(m, tuple(v))
    return tuple(mv[i] + hb[i] for i in range(3))


def simulate(
    params: ObserverParams,
    duration: float,
    plant_params: PlantParams | None = None,
    fault=paper_fault,
    controller=ftc_torque,
    nn_true_velocity: bool = False,
    rate: float = 1000.0,
):
    """Closed-loop headless run (docs/graph_contract.md loop); returns arrays of the run.

    Keys: t (s), q, qd (true), y (measured), x2_hat, delta_hat, fault_hat, delta (true Δ at
    the start of each step), phi (fault over the step), status, onset, learning, tau;
    plus 'pipeline' and 'update_us' (mean wall time of one update).
    """
    tns = tick_ns(rate)
    pp = plant_params or PlantParams()
    pp.tick = 1.0 / rate
    plant = PumaPlant(pp)
    pipe = ObserverPipeline(params, tick=1.0 / rate)
    n = int(round(duration * rate))
    rec = {
        key: np.empty((n + 1, 3))
        for key in (
            "q",
            "qd",
            "y",
            "x2_hat",
            "delta_hat",
            "fault_hat",
            "delta",
            "phi",
            "status",
            "onset",
            "tau",
        )
    }
    rec["t"] = np.empty(n + 1)
    rec["learning"] = np.empty(n + 1, dtype=bool)
    y = plant.measure()
    est = pipe.reset(y, nn_velocity=plant.qd if nn_true_velocity else None)
    busy = 0.0

    def record(k, t, y, est):
        rec["t"][k] = t
        rec["q"][k], rec["qd"][k], rec["y"][k] = plant.q, plant.qd, y
        rec["x2_hat"][k], rec["delta_hat"][k] = est.x2_hat, est.delta_hat
        rec["fault_hat"][k], rec["status"][k] = est.fault_hat, est.status
        rec["onset"][k], rec["learning"][k] = est.detection_time, est.learning

    record(0, 0.0, y, est)
    rec["delta"][0] = rec["phi"][0] = np.nan
    for k in range(n):
        t = seconds(k * tns)
        tau = controller(t, y, est)
        phi = fault(t)
        # what the EOI of step k+1 reconstructs: Δ at the step's start, the fault over it
        rec["delta"][k + 1] = uncertainty_acceleration(
            plant.q, plant.qd, pp.uncertainty_scale, plant.model
        )
        rec["phi"][k + 1] = phi
        plant.step(tau, phi)
        rec["tau"][k] = plant.applied_torque
        y = plant.measure()
        t1 = seconds((k + 1) * tns)
        c0 = time.perf_counter()
        est = pipe.update(
            y, plant.applied_torque, t1, nn_velocity=plant.qd if nn_true_velocity else None
        )
        busy += time.perf_counter() - c0
        record(k + 1, t1, y, est)
    rec["tau"][n] = np.nan
    rec["pipeline"] = pipe
    rec["update_us"] = 1e6 * busy / max(n, 1)
    rec["diverged"] = plant.diverged
    return rec


def metrics(rec, fault_time: float = FAULT_TIME):
    """The figures of the module docstring from a :func:`simulate` record."""
    t = rec["t"]
    p = rec["pipeline"].params
    out = {"update_us": rec["update_us"], "diverged": rec["diverged"]}
    m = t >= 0.5
    out["velocity_rms"] = rms(rec["x2_hat"][m] - rec["qd"][m])
    lumped = rec["phi"] + rec["delta"] - rec["delta_hat"]
    err = rec["fault_hat"] - lumped
    m = t >= fault_time + 0.5
    if m.any():
        out["fault_rms"] = rms(err[m])
        out["fault_vs_phi_rms"] = rms(rec["fault_hat"][m] - rec["phi"][m])
    m = (t >= 0.5) & (t < fault_time)
    out["normal_residual_max"] = np.max(np.abs(rec["fault_hat"][m]), axis=0)
    learn_end = p.learning_start + p.learning_duration
    nn_err = rec["delta_hat"] - rec["delta"]
    windows = {}
    if not rec["pipeline"].trained and p.learning_duration > 0.0:
        step = max(1.0, round(p.learning_duration / 5.0))
        for a in np.arange(p.learning_start, learn_end - 1e-9, step):
            mm = (t >= a) & (t < min(a + step, learn_end))
            windows[f"learn {a:.1f}-{min(a + step, learn_end):.1f} s"] = rms(nn_err[mm])
    mm = (t >= max(learn_end, 0.5)) & (t < fault_time)
    if mm.any():
        windows["frozen, before fault"] = rms(nn_err[mm])
    mm = t >= fault_time
    if mm.any():
        windows["frozen, after fault"] = rms(nn_err[mm])
    out["nn_rms"] = windows
    out["nn_rel"] = (
        math.nan
        if not mm.any()
        else rms(nn_err[(t >= max(learn_end, 0.5)) & (t < fault_time)])
        / rms(rec["delta"][(t >= max(learn_end, 0.5)) & (t < fault_time)])
    )
    st = rec["status"]
    out["false_alarm"] = bool(np.any(st[t < fault_time] > 0))
    flag, onset = [], []
    for i in range(3):
        hit = np.nonzero(st[:, i] > 0)[0]
        flag.append(t[hit[0]] - fault_time if hit.size else math.nan)
        onset.append(rec["onset"][hit[0], i] - fault_time if hit.size else math.nan)
    out["flag_delay"], out["onset_error"] = flag, onset
    out["thresholds"] = rec["pipeline"].diag.thresholds
    return out


def _fmt(v, f="{:.2e}"):
    return " / ".join(f.format(x) for x in v)


def report(name, mt):
    print(
        f"== {name}  (pipeline update {mt['update_us']:.1f} us/tick"
        f"{', DIVERGED' if mt['diverged'] else ''})"
    )
    print(f"  velocity RMS error from 0.5 s (rad/s):           {_fmt(mt['velocity_rms'])}")
    if "fault_rms" in mt:
        print(
            f"  fault est. - (phi + Delta - Delta_hat) RMS from T_f+0.5 s (rad/s^2): "
            f"{_fmt(mt['fault_rms'])}"
        )
        print(
            f"  fault est. - phi RMS from T_f+0.5 s (rad/s^2):    {_fmt(mt['fault_vs_phi_rms'])}"
        )
    print(
        "  max |fault est.| in normal operation 0.5 s..T_f:  "
        f"{_fmt(mt['normal_residual_max'], '{:.3f}')}"
    )
    print(
        f"  thresholds (rad/s^2):                             {_fmt(mt['thresholds'], '{:.3f}')}"
    )
    print(
        f"  detection: flagged T_f + (s) {_fmt(mt['flag_delay'], '{:.4f}')}; onset estimate "
        f"T_f + (s) {_fmt(mt['onset_error'], '{:.4f}')}; alarm before T_f: {mt['false_alarm']}; "
        f"joint 1 flagged: {not math.isnan(mt['flag_delay'][0])}"
    )
    for w, v in mt["nn_rms"].items():
        print(f"  NN |Delta_hat - Delta| RMS, {w:24s} (rad/s^2): {_fmt(v, '{:.4f}')}")
    print(f"  NN relative RMS error after freezing, before fault: {_fmt(mt['nn_rel'], '{:.3f}')}")


def no_fault(t: float):
    return (0.0, 0.0, 0.0)


def train(path, duration: float, nn_true_velocity: bool = False, name: str = "training"):
    """Normal-operation run learning for ``duration`` s (implicit STO); weights saved to path."""
    p = ObserverParams(method="paper", learning_duration=duration - ObserverParams.learning_start)
    rec = simulate(p, duration + 5.0, fault=no_fault, nn_true_velocity=nn_true_velocity)
    rec["pipeline"].save_weights(path)
    mt = metrics(rec, fault_time=duration + 5.0)
    print(
        f"== {name}: {duration:g} s of normal operation, NN learning "
        f"{p.learning_start:g}..{duration:g} s, then 5 s frozen"
        f" ({rec['update_us']:.1f} us/tick)"
    )
    for w, v in mt["nn_rms"].items():
        if "after fault" not in w:
            w = w.replace("before fault", f"{duration:g}-{duration + 5:g} s")
            print(f"  NN |Delta_hat - Delta| RMS, {w:24s} (rad/s^2): {_fmt(v, '{:.4f}')}")
    print(f"  NN relative RMS error, frozen:                    {_fmt(mt['nn_rel'], '{:.3f}')}")
    return rec


def main(argv=None):
    import os
    import tempfile

    ap = argparse.ArgumentParser(prog="evaluate_observers", description=__doc__.split("\n\n")[0])
    ap.add_argument("--duration", type=float, default=16.0, help="simulated seconds (s)")
    ap.add_argument(
        "--train",
        type=float,
        default=100.0,
        help="length of the NN training run whose weights the fault runs load (s)",
    )
    ap.add_argument("--quick", action="store_true", help="noise-free implicit and explicit only")
    args = ap.parse_args(argv)
    tmp = tempfile.mkdtemp(prefix="ftc_observers_eval_")
    weights = os.path.join(tmp, "weights.npz")
    train(weights, args.train)
    trained = dict(weights_file=weights)
    configs = [
        ("implicit, noise-free", dict(scheme="implicit", **trained), {}),
        ("explicit, noise-free", dict(scheme="explicit", **trained), {}),
    ]
    if not args.quick:
        true_w = os.path.join(tmp, "weights_true_velocity.npz")
        train(
            true_w,
            args.train,
            nn_true_velocity=True,
            name="training on the true velocity (core-only comparison)",
        )
        configs += [
            (
                "implicit, NN trained on the true velocity",
                dict(scheme="implicit", weights_file=true_w),
                {},
            ),
            (
                "implicit, single run: NN learning 0.2..6.2 s in the fault run",
                dict(scheme="implicit"),
                {},
            ),
            (
                f"implicit, noise std {NOISE_STD:g} rad",
                dict(scheme="implicit", **trained),
                {"noise_std": NOISE_STD},
            ),
            (
                f"explicit, noise std {NOISE_STD:g} rad",
                dict(scheme="explicit", **trained),
                {"noise_std": NOISE_STD},
            ),
            (
                f"implicit, noise std {NOISE_STD:g} rad, filter a = 0.02 s",
                dict(scheme="implicit", filter_time_constant=0.02, **trained),
                {"noise_std": NOISE_STD},
            ),
            (
                f"implicit, quantization 2pi/2^20 = {QUANTIZATION:.3g} rad",
                dict(scheme="implicit", **trained),
                {"quantization": QUANTIZATION},
            ),
            (
                f"explicit, quantization 2pi/2^20 = {QUANTIZATION:.3g} rad",
                dict(scheme="explicit", **trained),
                {"quantization": QUANTIZATION},
            ),
        ]
    for name, op, meas in configs:
        # the paper method's observers (the robust method: bench/diagnosis_eval.py)
        rec = simulate(ObserverParams(method="paper", **op), args.duration, PlantParams(**meas))
        report(name, metrics(rec))


if __name__ == "__main__":
    main()
