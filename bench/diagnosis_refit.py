"""Refit the robust method's NN output layer to the observer's own disturbance estimate.

    python bench/diagnosis_refit.py [--runs 150] [--duration 20] [--seed 5] [--ridge 1e-3]
                                    [--hold-out 50] [--torque-input] [--hidden N]
                                    [--draw N] [--draw-weight-std 2.0]
                                    [--amplitude 0.8] [--frequency 0.35] [--signed]
                                    [--stride 1]
                                    [--weights PATH] [--out PATH]

The NN of eq. 9/14 is linear in its output weights Ŵ: Δ̂ = Ŵ σ̄(V̂ x̄).  Online learning
(eq. 10-11, ``bench/diagnosis_pretrain.py``) gives the hidden weights V̂ and a first Ŵ; this
script keeps V̂ (or draws a new one, ``--draw``) and solves for Ŵ by ridge regression over
many fault-free runs at once, the way a practitioner identifies a friction model from
logged data:

* data: ``--runs`` fault-free closed-loop runs (compiled headless loop, ``ftc`` mode,
  ``method: robust`` with the current weights) of ``--duration`` s, each on its own random
  reference (amplitudes 0.2-``--amplitude`` rad, of either sign with ``--signed``,
  frequencies 0.05-``--frequency`` Hz per joint), under the ``puma560_encoder`` sensor;
  the first 1 s of each run is dropped (start-up), and ``--stride`` keeps every n-th tick;
* regressors: σ̄(V̂ x̄_{k-1}), x̄_{k-1} = [y_{k-1}, x̂2_{k-1}, 0] scaled, exactly the NN
  input of step k: without the torque (the weights are saved with ``torque_input`` false,
  and V̂'s torque columns set to 0), since Δ depends on the state only and a network that
  reads τ moves its Δ̂ when the fault compensation moves τ; ``--torque-input`` keeps τ;
* target: what the observer sees of the uncertainty over step k, Δ̂_k + d̂_k (the NN's
  output plus the extended-state observer's lumped disturbance estimate): measured
  positions and commanded torques only, no ground truth;
* hidden layer: V̂ of ``--weights`` kept (``--hidden`` adds random units drawn as V̂(0)
  is), or with ``--draw N`` a new one of N units drawn on the fit data
  (:func:`draw_hidden`);
* Ŵ = argmin Σ_k |Ŵ σ̄_k − target_k|² + ridge · n · |Ŵ|² (per joint, bias column included).

It prints, on ``--hold-out`` further runs with their own references, the RMS and the largest
|d̂| (the residual the diagnosis thresholds must cover, rad/s²) with the weights before and
after, and against the true Δ of the simulator (evaluation only) the RMS of Δ − Δ̂.  Writes
the weights (``NNUncertaintyObserver`` .npz) to ``--out`` (default: the packaged
``ftc_observers/data/nn_weights_puma560_3dof.npz``) only when the hold-out residual got smaller.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from ftc_analysis import headless as hl
from ftc_observers.nn_observer import WEIGHTS_FORMAT
from ftc_observers.pipeline import PRETRAINED_WEIGHTS


def random_traj(rng, amplitude=0.8, frequency=0.35, signed=False):
    """A random reference q_d = q0 + A (1 - cos 2πft): |A| in [0.2, amplitude] rad and f in
    [0.05, frequency] Hz per joint; ``signed``: each A's sign drawn too (q on both sides)."""
    amp = rng.uniform(0.2, amplitude, 3)
    freq = rng.uniform(0.05, frequency, 3)
    if signed:
        amp = amp * rng.choice((-1.0, 1.0), 3)
    return {
        "traj_amplitude": [float(x) for x in amp],
        "traj_frequency": [float(x) for x in freq],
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


def collect(weights_file, trajs, duration, seeds, stride=1):
    """The fit's inputs over runs: rows of (y, x̂2, τ) of step k-1 (N x 3 each), the target
    Δ̂_k + d̂_k, the residual d̂_k and, from the simulator, Δ − Δ̂ (evaluation only)."""
    cols = {k: [] for k in ("y", "x2", "tau", "target", "resid", "true_err")}
    for traj, seed in zip(trajs, seeds, strict=True):
        s, _ = run(weights_file, traj, duration, seed)
        keep = (s.t[1:] >= 1.0) & (np.arange(len(s.t) - 1) % stride == 0)
        for k, v in (
            ("y", s.y[:-1]),
            ("x2", s.x2_hat[:-1]),
            ("tau", s.tau[:-1]),
            ("target", s.delta_hat[1:] + s.z_eq[1:]),
            ("resid", s.z_eq[1:]),
            ("true_err", s.delta[:-1] - s.delta_hat[1:]),
        ):
            cols[k].append(v[keep])
    return {k: np.vstack(v) for k, v in cols.items()}


def draw_hidden(rng, data, scale, units, weight_std):
    """A hidden layer V̂ (units x 10) drawn on the data: each unit reads 1-3 of the six
    scaled state inputs [y, x̂2] with N(0, weight_std²) weights, and its bias puts the
    sigmoid's midpoint at a state sampled from the fit data.  A unit drawn as V̂(0) is
    (uniform weights on every input and the bias) mostly sits saturated or flat where the
    arm moves; these vary where it does (random features placed on the data, as in extreme
    learning machines)."""
    x = np.hstack([data["y"] / scale[0], data["x2"] / scale[1]])
    w = rng.normal(0.0, weight_std, (units, 6))
    for row in w:
        row[rng.permutation(6)[rng.integers(1, 4) :]] = 0.0  # keep 1-3 inputs
    V = np.zeros((units, 10))
    V[:, 0:6] = w
    V[:, 9] = -np.einsum("ij,ij->i", w, x[rng.integers(0, len(x), units)])
    return V


def stats(data):
    resid, true_err = data["resid"], data["true_err"]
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
    ap.add_argument(
        "--signed", action="store_true", help="draw each amplitude's sign (q below q0 too)"
    )
    ap.add_argument("--torque-input", action="store_true", help="keep τ as an NN input")
    ap.add_argument("--force", action="store_true", help="write --out whatever the hold-out")
    ap.add_argument(
        "--hidden", type=int, default=0, help="add random hidden units up to this many (0: keep)"
    )
    ap.add_argument(
        "--draw", type=int, default=0, metavar="N",
        help="draw a new hidden layer of N units on the fit data (instead of keeping V̂)",
    )  # fmt: skip
    ap.add_argument(
        "--draw-weight-std", type=float, default=2.0,
        help="std of a drawn unit's weights per scaled input (input_scale units)",
    )  # fmt: skip
    ap.add_argument("--weights", default=str(PRETRAINED_WEIGHTS), help="weights to start from")
    ap.add_argument("--out", default=str(PRETRAINED_WEIGHTS))
    a = ap.parse_args(argv)
    with np.load(a.weights) as d:
        V, W0 = np.array(d["V"]), np.array(d["W"])
        scale = tuple(float(x) for x in d["input_scale"])
        hidden = int(d["hidden"])
    tin = a.torque_input
    rng = np.random.default_rng(a.seed)
    if not a.draw and a.hidden > hidden:  # random units on the state and bias, as V̂(0) is
        extra = rng.uniform(-3.0, 3.0, (a.hidden - hidden, V.shape[1]))
        V, hidden = np.vstack([V, extra]), a.hidden
    n = a.runs + a.hold_out
    trajs = [random_traj(rng, a.amplitude, a.frequency, a.signed) for _ in range(n)]
    seeds = [int(x) for x in rng.integers(0, 2**31 - 1, n)]
    fit, hold = slice(0, a.runs), slice(a.runs, n)
    data = collect(a.weights, trajs[fit], a.duration, seeds[fit], a.stride)
    if a.draw:
        V, hidden = draw_hidden(rng, data, scale, a.draw, a.draw_weight_std), a.draw
        print(f"hidden layer: {hidden} units drawn on the data (weight std {a.draw_weight_std:g})")
    if not tin:
        V[:, 6:9] = 0.0
    phi = features(V, scale, data["y"], data["x2"], data["tau"], tin)
    target = data["target"]
    del data
    print(f"data: {a.runs} runs of {a.duration:g} s, {len(phi)} ticks, {phi.shape[1]} regressors")
    lam = a.ridge * len(phi)
    gram = phi.T @ phi + lam * np.eye(phi.shape[1])
    W = np.linalg.solve(gram, phi.T @ target).T
    del phi, gram
    tmp = Path(a.out).with_suffix(".refit.npz")
    np.savez(
        tmp, format=WEIGHTS_FORMAT, robot="puma560_3dof", joints=W.shape[0], W=W, V=V,
        input_scale=np.array(scale), hidden=hidden, torque_input=tin,
    )  # fmt: skip
    hold_args = (trajs[hold], a.duration, seeds[hold])
    before = stats(collect(a.weights, *hold_args))
    after = stats(collect(tmp, *hold_args))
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
