"""Refit the robust method's NN output layer to the observer's own disturbance estimate.

    python bench/diagnosis_refit.py [--runs 150] [--duration 20] [--seed 5] [--ridge 1e-3]
                                    [--hold-out 50] [--torque-input] [--hidden N]
                                    [--amplitude 0.8] [--frequency 0.35]
                                    [--weights PATH] [--out PATH]

The NN of eq. 9/14 is linear in its output weights Ŵ: Δ̂ = Ŵ σ̄(V̂ x̄).  Online learning
(eq. 10-11, ``bench/diagnosis_pretrain.py``) gives the hidden weights V̂ and a first Ŵ; this
script keeps V̂ and solves for Ŵ by ridge regression over many fault-free runs at once, the
way a practitioner identifies a friction model from logged data:

* data: ``--runs`` fault-free closed-loop runs (compiled headless loop, ``ftc`` mode,
  ``method: robust`` with the current weights) of ``--duration`` s, each on its own random
  reference (amplitudes 0.2-``--amplitude`` rad, frequencies 0.05-``--frequency`` Hz per
  joint), under the
  ``puma560_encoder`` sensor; the first 1 s of each run is dropped (start-up);
* regressors: σ̄(V̂ x̄_{k-1}), x̄_{k-1} = [y_{k-1}, x̂2_{k-1}, 0] scaled, exactly the NN
  input of step k: without the torque (the weights are saved with ``torque_input`` false,
  and V̂'s torque columns set to 0), since Δ depends on the state only and a network that
  reads τ moves its Δ̂ when the fault compensation moves τ; ``--torque-input`` keeps τ;
* target: what the observer sees of the uncertainty over step k, Δ̂_k + d̂_k (the NN's
  output plus the extended-state observer's lumped disturbance estimate): measured
  positions and commanded torques only, no ground truth;
* Ŵ = argmin Σ_k |Ŵ σ̄_k − target_k|² + ridge · n · |Ŵ|² (per joint, bias column included).

It prints, on ``--hold-out`` further runs with their own references, the RMS and the largest
|d̂| (the residual the diagnosis thresholds must cover, rad/s²) with the weights before and
after, and against the true Δ of the simulator (evaluation only) the RMS of Δ − Δ̂.  Writes
the weights (``NNUncertaintyObserver`` .npz) to ``--out`` (default: the packaged
``ftc_observers/data/nn_weights_puma560.npz``) only when the hold-out residual got smaller.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from ftc_analysis import headless as hl
from ftc_observers.nn_observer import WEIGHTS_FORMAT
from ftc_observers.pipeline import PRETRAINED_WEIGHTS


def random_traj(rng, amplitude=0.8, frequency=0.35):
    """Amplitudes in [0.2, amplitude] rad and frequencies in [0.05, frequency] Hz per joint."""
    return {
        "traj_amplitude": [float(x) for x in rng.uniform(0.2, amplitude, 3)],
        "traj_frequency": [float(x) for x in rng.uniform(0.05, frequency, 3)],
    }


def run(weights_file, traj, duration, seed):
    with np.load(weights_file) as d:
        hidden = int(d["hidden"])
    ov = {
        "ftc_observers": {
            "method": "robust",
            "weights_file": str(weights_file),
            "hidden": hidden,
            "sensor_preset": "puma560_encoder",
        },
        "puma_sim": {"sensor_preset": "puma560_encoder", "noise_seed": seed, "duration": duration},
        "fault_injector": {"arm_on_start": False},
        "ftc_controller": dict(traj, mode="ftc"),
    }
    sc = hl.Scenario.load(None, ov)
    return hl.run(sc), sc


def features(V, scale, y, x2, tau, torque_input):
    """σ̄(V x̄) for rows x̄ = [y, x2, tau] (N x 9): the NN's hidden layer and bias, N x (H+1)."""
    inv = np.repeat(1.0 / np.asarray(scale, dtype=float), 3)
    if not torque_input:
        inv[6:9] = 0.0
    xb = np.hstack([np.hstack([y, x2, tau]) * inv, np.ones((len(y), 1))])
    sig = 1.0 / (1.0 + np.exp(-(xb @ V.T)))
    return np.hstack([sig - 0.5, np.ones((len(y), 1))])


def collect(weights_file, V, scale, trajs, duration, seeds, torque_input, stride=1):
    phi, target, resid, true_err = [], [], [], []
    for traj, seed in zip(trajs, seeds, strict=True):
        s, _ = run(weights_file, traj, duration, seed)
        keep = (s.t[1:] >= 1.0) & (np.arange(len(s.t) - 1) % stride == 0)
        phi.append(features(V, scale, s.y[:-1], s.x2_hat[:-1], s.tau[:-1], torque_input)[keep])
        target.append((s.delta_hat[1:] + s.z_eq[1:])[keep])
        resid.append(s.z_eq[1:][keep])
        true_err.append((s.delta[:-1] - s.delta_hat[1:])[keep])
    return (np.vstack(phi), np.vstack(target), np.vstack(resid), np.vstack(true_err))


def stats(resid, true_err):
    return (
        np.sqrt(np.mean(resid**2, axis=0)),
        np.max(np.abs(resid), axis=0),
        np.sqrt(np.mean(true_err**2, axis=0)),
    )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=150)
    ap.add_argument("--hold-out", type=int, default=50)
    ap.add_argument("--duration", type=float, default=20.0, help="s per run")
    ap.add_argument("--seed", type=int, default=5)
    ap.add_argument("--ridge", type=float, default=1e-3)
    ap.add_argument(
        "--stride", type=int, default=1, help="fit on every n-th tick (memory; ticks correlate)"
    )
    ap.add_argument(
        "--amplitude", type=float, default=0.8, help="largest reference amplitude (rad)"
    )
    ap.add_argument(
        "--frequency", type=float, default=0.35, help="largest reference frequency (Hz)"
    )
    ap.add_argument("--torque-input", action="store_true", help="keep τ as an NN input")
    ap.add_argument("--force", action="store_true", help="write --out whatever the hold-out")
    ap.add_argument(
        "--hidden", type=int, default=0, help="add random hidden units up to this many (0: keep)"
    )
    ap.add_argument("--weights", default=str(PRETRAINED_WEIGHTS), help="weights to start from")
    ap.add_argument("--out", default=str(PRETRAINED_WEIGHTS))
    a = ap.parse_args(argv)
    with np.load(a.weights) as d:
        V, W0 = np.array(d["V"]), np.array(d["W"])
        scale = tuple(float(x) for x in d["input_scale"])
        hidden = int(d["hidden"])
        tin0 = bool(d["torque_input"]) if "torque_input" in d else True
    tin = a.torque_input
    rng = np.random.default_rng(a.seed)
    if a.hidden > hidden:  # random features on the state (and bias), as V̂(0) is drawn
        extra = rng.uniform(-3.0, 3.0, (a.hidden - hidden, V.shape[1]))
        V, hidden = np.vstack([V, extra]), a.hidden
    if not tin:
        V[:, 6:9] = 0.0
    n = a.runs + a.hold_out
    trajs = [random_traj(rng, a.amplitude, a.frequency) for _ in range(n)]
    seeds = [int(x) for x in rng.integers(0, 2**31 - 1, n)]
    fit, hold = slice(0, a.runs), slice(a.runs, n)
    phi, target, _, _ = collect(
        a.weights, V, scale, trajs[fit], a.duration, seeds[fit], tin, a.stride
    )
    print(f"data: {a.runs} runs of {a.duration:g} s, {len(phi)} ticks, {phi.shape[1]} regressors")
    lam = a.ridge * len(phi)
    gram = phi.T @ phi + lam * np.eye(phi.shape[1])
    W = np.linalg.solve(gram, phi.T @ target).T
    tmp = Path(a.out).with_suffix(".refit.npz")
    np.savez(
        tmp, format=WEIGHTS_FORMAT, W=W, V=V, input_scale=np.array(scale), hidden=hidden,
        torque_input=tin,
    )  # fmt: skip
    hold_args = (scale, trajs[hold], a.duration, seeds[hold])
    before = stats(*collect(a.weights, V, *hold_args, tin0)[2:])
    after = stats(*collect(tmp, V, *hold_args, tin)[2:])
    names = ("RMS |d̂|", "max |d̂|", "RMS Δ − Δ̂ (true Δ)")
    print(f"hold-out: {a.hold_out} runs of {a.duration:g} s (rad/s², joints 1 / 2 / 3)")
    for name, b, f in zip(names, before, after, strict=True):
        print(f"  {name:22s} before {np.round(b, 4)}  after {np.round(f, 4)}")
    if a.force or np.max(after[1]) < np.max(before[1]):
        Path(a.out).write_bytes(tmp.read_bytes())
        print(f"wrote {a.out} ({W.shape[1] - 1} hidden units, {W0.shape[1] - 1} before)")
    else:
        print(f"kept {a.weights}: the refit did not lower the largest hold-out residual")
    tmp.unlink()
    return 0


if __name__ == "__main__":
    sys.exit(main())
