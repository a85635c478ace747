"""The robust method's NN weights and residual bounds for one arm, from fault-free operation.

    python -m ftc_analysis.fit_diagnosis --robot panda [--runs 20] [--hold-out 6]
        [--duration 15] [--hidden 80] [--amplitude 0.5] [--frequency 0.05,0.3]
        [--weight-std 2.0] [--seed 5]
        [--ridge 1e-4] [--margin 1.25] [--model-error typical [--model-error-seed S]]
        [--step-speed 0.01] [--set puma_sim.NAME=VALUE ...] [--out PATH]

What a practitioner does on a real arm before trusting a residual-based detector: log
fault-free motion over varied references, identify the model error, and size the
thresholds on runs the fit did not see.  Here, on the arm's scenario file
(``scenarios/<robot>_scenario.yaml``, :func:`ftc_analysis.headless.scenario_for`), with the
``robust`` method and the scenario's sensor:

1. ``--runs`` fault-free compiled headless runs of ``--duration`` s with Ŵ = 0 (so the
   extended-state observer's d̂ takes all of the uncertainty), each on its own random cosine
   reference q_d = q0 + A (1 - cos 2πft) (|A| up to ``--amplitude`` rad, one value for every
   joint or one per joint, both signs, within
   the joint limits and half the velocity limits; f in 0.05-0.3 Hz), first second dropped;
2. a hidden layer V̂ of ``--hidden`` units drawn on that data (each unit reads 1-3 of the
   2n scaled positions and velocities with N(0, ``--weight-std``²) weights, its sigmoid's
   midpoint at a logged state: ``bench/diagnosis_refit.py --draw``, as for the PUMA's
   packaged weights), the torque inputs off (Δ depends on the state only); with
   ``--step-speed v`` one more unit per joint, σ(2 x̂2_j / v), whose output weight and the
   bias give a Coulomb friction step Fc tanh(x̂2_j / v) at each velocity reversal, which
   smooth units drawn on the data cannot follow;
3. Ŵ by ridge regression of what the observer sees of the uncertainty, Δ̂_k + d̂_k (measured
   positions and commanded torques only, no ground truth), on the NN's features
   σ̄(V̂ x̄_{k-1});
4. ``--hold-out`` further runs with the new weights: the largest |d̂| per joint (rad/s²) and
   |M d̂| per actuator (N·m) after start-up; the bounds are ``--margin`` times these.

Writes the weights (``NNUncertaintyObserver`` .npz, robot and joint count recorded) to
``--out`` (default: the packaged ``ftc_observers/data/nn_weights_<robot>.npz``, which
``method: robust`` loads when ``weights_file`` is empty) and prints the
``diag_model_bound`` and ``diag_torque_bound`` lines for the scenario file.

With ``--model-error NAME`` (an :mod:`arm_model.model_error` preset other than ``ideal``)
every run's plant is another draw of that preset (``model_error_seed`` = the run's index;
the hold-out runs' draws are others, from 1000 on), so the weights and the bounds are
those of the preset's population of arms, not of one: the design the campaign's
``robust`` method takes for runs of that preset (:func:`design_path`).  The default
``--out`` is then ``ftc_observers/data/nn_weights_<robot>_<preset>.npz``, and beside it
``robust_<robot>_<preset>.yaml`` holds the design (weights file, hidden units, bounds).
With ``--set NODE.NAME=VALUE`` (as ``ftc_analysis.paper``'s, repeatable; ``--out`` then
required) every run takes that parameter: ``--set puma_sim.plant=mujoco --set
puma_sim.mujoco_damping=[1,2,1]`` identifies the arm on the MuJoCo plant with its terms,
and the design file beside ``--out`` is what a campaign set's ``plants`` entry names as its
``design``.  With ``--model-error-seed S`` as well, every run is on the one draw S: one arm
identified on its own, as a user identifies the arm in front of them.  On ``puma560_3dof`` typical
(``--amplitude 0.8,0.5,0.5 --frequency 0.05,0.4 --step-speed 0.01 --runs 10
--hold-out 10``) the bounds of draws 7 and 11 came out [0.806, 0.971, 2.12] and
[0.915, 0.634, 1.75] rad/s², against [0.991, 1.4, 4.14] for the population of draws
(30 + 20 runs) and the nominal plant's (0.75, 0.5, 0.9).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from arm_model.robot import load_robot
from ftc_analysis import headless as hl
from ftc_analysis.paper import _merge, parse_sets
from ftc_common.exit_codes import EXIT_OK, EXIT_USAGE
from ftc_observers import pipeline as obs


def random_reference(rng, robot, q0, amplitude=0.5, frequency=(0.05, 0.3), margin=0.1):
    """A cosine reference within the joint limits (``margin`` rad inside) and half the
    velocity limits: {traj_amplitude, traj_frequency} per joint; ``amplitude`` (rad) the
    largest |A|, one for every joint or one per joint."""
    q0 = np.asarray(q0, dtype=float)
    top = np.broadcast_to(np.asarray(amplitude, dtype=float), robot.n)
    amp = rng.uniform(0.1, top) * rng.choice((-1.0, 1.0), robot.n)
    room = np.where(amp > 0, robot.upper - q0, q0 - robot.lower) - margin
    amp = np.sign(amp) * np.minimum(np.abs(amp), np.maximum(room, 0.0) / 2.0)
    freq = rng.uniform(*frequency, robot.n)
    vmax = 0.5 * robot.velocity_limit
    freq = np.minimum(freq, vmax / np.maximum(2.0 * np.pi * np.abs(amp), 1e-9))
    return {"traj_amplitude": amp.tolist(), "traj_frequency": freq.tolist()}


def design_path(robot: str, model_error: str) -> Path:
    """The robust method's design for ``robot``'s plants of the preset ``model_error``
    (written by ``--model-error``): ``ftc_observers/data/robust_<robot>_<preset>.yaml``."""
    return obs.WEIGHTS_DIR / f"robust_{robot}_{model_error}.yaml"


def load_design(robot: str, model_error: str) -> dict | None:
    """``ftc_observers`` overrides of the design :func:`design_path` (``weights_file``
    resolved beside it, ``hidden``, ``diag_model_bound``, ``diag_torque_bound``), or None
    when none ships."""
    path = design_path(robot, model_error)
    return read_design(path) if path.is_file() else None


def read_design(path) -> dict:
    """``ftc_observers`` overrides of a design file (written by this command): its
    ``weights_file`` resolved beside it, ``hidden`` and the bounds."""
    import yaml

    path = Path(path)
    d = yaml.safe_load(path.read_text())
    return {
        "weights_file": str(path.parent / d["weights_file"]),
        "hidden": int(d["hidden"]),
        "diag_model_bound": [float(x) for x in d["diag_model_bound"]],
        "diag_torque_bound": [float(x) for x in d["diag_torque_bound"]],
    }


def _overrides(weights, traj, duration, seed, hidden, model_error="ideal", plant_seed=None):
    plant = {"noise_seed": seed, "duration": duration}
    if model_error != "ideal":
        plant.update(
            model_error=model_error, model_error_seed=seed if plant_seed is None else plant_seed
        )
    return {
        "ftc_observers": {"method": "robust", "weights_file": str(weights), "hidden": hidden},
        "puma_sim": plant,
        "fault_injector": {"arm_on_start": False},
        "ftc_controller": dict(traj, mode="ftc"),
    }


def step_units(n, scale, step_speed):
    """V̂ rows of one unit per joint, σ(2 x̂2_j / v) with v = ``step_speed`` (rad/s): with its
    output weight and the bias column, Fc tanh(x̂2_j / v) = Fc (2 σ(2 x̂2_j / v) - 1), a
    Coulomb friction's step at each velocity reversal (n x 3n + 1)."""
    V = np.zeros((n, 3 * n + 1))
    for j in range(n):
        V[j, n + j] = 2.0 * scale[1] / step_speed
    return V


def draw_hidden(rng, y, x2, scale, units, weight_std):
    """V̂ (units x 3n + 1) drawn on logged states: each unit reads 1-3 of the 2n scaled
    inputs [y, x̂2], its bias puts the sigmoid's midpoint at a logged state; torque columns 0."""
    n = y.shape[1]
    x = np.hstack([y / scale[0], x2 / scale[1]])
    w = rng.normal(0.0, weight_std, (units, 2 * n))
    for row in w:
        row[rng.permutation(2 * n)[rng.integers(1, 4) :]] = 0.0  # keep 1-3 inputs
    V = np.zeros((units, 3 * n + 1))
    V[:, : 2 * n] = w
    V[:, 3 * n] = -np.einsum("ij,ij->i", w, x[rng.integers(0, len(x), units)])
    return V


def features(V, scale, y, x2):
    """σ̄(V̂ x̄) with its bias column for rows x̄ = [y, x̂2, 0, 1] scaled (N x (H + 1))."""
    n = y.shape[1]
    xb = np.hstack([y / scale[0], x2 / scale[1], np.zeros((len(y), n)), np.ones((len(y), 1))])
    sig = 1.0 / (1.0 + np.exp(-(xb @ V.T)))
    return np.hstack([sig - 0.5, np.ones((len(y), 1))])


def initial_weights(path, scenario, hidden) -> None:
    """V̂(0) as the pipeline draws it, torque inputs off, Ŵ = 0, saved to ``path``."""
    sc = hl.Scenario.load(
        scenario, {"ftc_observers": {"method": "robust", "nn_pretrained": False, "hidden": hidden}}
    )
    pipe = obs.ObserverPipeline(obs.params_from_values(sc.observer))
    nn = pipe.nn
    nn.set_torque_input(False)
    nn.W[...] = 0.0
    nn.save(path)


def peaks(series, t0=1.0):
    """Largest |d̂| (rad/s²) and |M d̂| (N·m) per joint after ``t0`` s."""
    keep = series.t >= t0
    return (
        np.abs(series.fault_hat[keep]).max(axis=0),
        np.abs(series.torque_fault_hat[keep]).max(axis=0),
    )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="fit_diagnosis", description=__doc__.split("\n\n")[0])
    ap.add_argument("--robot", required=True, help="arm_model robot (a shipped name)")
    ap.add_argument("--runs", type=int, default=20, help="fault-free runs to fit on")
    ap.add_argument("--hold-out", type=int, default=6, help="further runs for the bounds")
    ap.add_argument("--duration", type=float, default=15.0, help="s per run")
    ap.add_argument("--hidden", type=int, default=80, help="hidden units")
    ap.add_argument(
        "--amplitude",
        default="0.5",
        help="largest reference amplitude |A| (rad): one for every joint, or A1,...,An",
    )
    ap.add_argument(
        "--frequency",
        default="0.05,0.3",
        help="range LO,HI (Hz) of the references' frequencies (default 0.05,0.3)",
    )
    ap.add_argument("--weight-std", type=float, default=2.0, help="drawn units' weight std")
    ap.add_argument("--seed", type=int, default=5)
    ap.add_argument("--ridge", type=float, default=1e-4)
    ap.add_argument("--margin", type=float, default=1.25, help="bound = margin x peak")
    ap.add_argument(
        "--model-error",
        default="ideal",
        help="plants drawn from this arm_model.model_error preset, one per run (default ideal)",
    )
    ap.add_argument(
        "--model-error-seed",
        type=int,
        default=None,
        help="with --model-error: every run on this one draw (one arm identified on its own)",
    )
    ap.add_argument(
        "--step-speed",
        type=float,
        default=0.0,
        help="rad/s: one more hidden unit per joint, σ(2 x̂2_j / v), for a Coulomb friction "
        "step at velocity reversals (default 0: none)",
    )
    ap.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="NODE.NAME=VALUE",
        help="a scenario parameter of every run (value read as YAML), e.g. puma_sim.plant=mujoco",
    )
    ap.add_argument("--out", default=None, help="weights file (default: the packaged one)")
    a = ap.parse_args(argv)
    try:
        from arm_model.model_error import preset

        preset(a.model_error)
        freq = tuple(float(x) for x in a.frequency.split(","))
        if len(freq) != 2 or not 0 < freq[0] <= freq[1]:
            raise ValueError(f"--frequency {a.frequency}: give LO,HI with 0 < LO <= HI (Hz)")
        robot = load_robot(a.robot)
        scenario = hl.scenario_for(a.robot)
        amplitude = [float(x) for x in a.amplitude.split(",")]
        if len(amplitude) not in (1, robot.n) or min(amplitude) <= 0.1:
            raise ValueError(
                f"--amplitude {a.amplitude}: give one value or {robot.n}, each above 0.1 rad"
            )
        if a.set and not a.out:
            raise ValueError("--set needs --out (the packaged weights are the scenario's own)")
        extra = parse_sets(a.set)
        if a.model_error_seed is not None and a.model_error == "ideal":
            raise ValueError("--model-error-seed needs --model-error (a preset other than ideal)")
    except (ValueError, FileNotFoundError) as err:
        print(f"fit_diagnosis: {err}", file=sys.stderr)
        return EXIT_USAGE
    me = a.model_error
    stem = f"nn_weights_{robot.name}" + ("" if me == "ideal" else f"_{me}")
    out = Path(a.out) if a.out else obs.WEIGHTS_DIR / f"{stem}.npz"
    q0 = hl.Scenario.load(scenario).plant["q0"]
    rng = np.random.default_rng(a.seed)
    units = a.hidden + (robot.n if a.step_speed > 0 else 0)
    trajs = [random_reference(rng, robot, q0, amplitude, freq) for _ in range(a.runs + a.hold_out)]
    t_start = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        init = Path(tmp) / "init.npz"
        initial_weights(init, scenario, units)
        with np.load(init) as d:
            scale = d["input_scale"]
        ys, x2s, targets, before = [], [], [], []
        for i, traj in enumerate(trajs[: a.runs]):
            ov = _merge(
                _overrides(init, traj, a.duration, i, units, me, a.model_error_seed), extra
            )
            s = hl.run(hl.Scenario.load(scenario, ov))
            keep = s.t[1:] >= 1.0
            ys.append(s.y[:-1][keep])
            x2s.append(s.x2_hat[:-1][keep])
            targets.append((s.delta_hat[1:] + s.z_eq[1:])[keep])
            before.append(peaks(s)[0])
            print(f"  fit run {i + 1}/{a.runs}: largest |d̂| with Ŵ = 0 "
                  f"{np.round(before[-1], 3)} rad/s²", flush=True)  # fmt: skip
        y, x2, T = np.vstack(ys), np.vstack(x2s), np.vstack(targets)
        V = draw_hidden(rng, y, x2, scale, a.hidden, a.weight_std)
        if a.step_speed > 0:
            V = np.vstack([V, step_units(robot.n, scale, a.step_speed)])
        F = features(V, scale, y, x2)
        A = F.T @ F + a.ridge * len(F) * np.eye(F.shape[1])
        W = np.linalg.solve(A, F.T @ T).T  # n x (H + 1)
        rms_t, rms_e = (np.round(np.sqrt(np.mean(v**2, axis=0)), 3) for v in (T, F @ W.T - T))
        print(f"  fit: {len(F)} ticks, {F.shape[1]} regressors; RMS of the target {rms_t}, "
              f"of the fit's error {rms_e} rad/s²", flush=True)  # fmt: skip
        with np.load(init) as d:
            saved = {k: d[k] for k in d.files}
        saved["W"], saved["V"] = W, V
        out.parent.mkdir(parents=True, exist_ok=True)
        np.savez(out, **saved)
    model_peak, torque_peak = np.zeros(robot.n), np.zeros(robot.n)
    for j, traj in enumerate(trajs[a.runs :]):
        ov = _merge(
            _overrides(out, traj, a.duration, 1000 + j, units, me, a.model_error_seed), extra
        )
        s = hl.run(hl.Scenario.load(scenario, ov))
        d, m = peaks(s)
        model_peak, torque_peak = np.maximum(model_peak, d), np.maximum(torque_peak, m)
        print(f"  hold-out run {j + 1}/{a.hold_out}: largest |d̂| {np.round(d, 3)} rad/s²",
              flush=True)  # fmt: skip

    def fmt(v):
        return "[" + ", ".join(f"{x:.3g}" for x in v) + "]"

    print(f"wrote {out} ({robot.name}, {robot.n} joints, {units} hidden units) in "
          f"{time.perf_counter() - t_start:.0f} s")  # fmt: skip
    print(f"largest |d̂| with Ŵ = 0 over the fit runs: {fmt(np.max(before, axis=0))} rad/s²")
    print(f"largest |d̂| over the hold-out runs: {fmt(model_peak)} rad/s²; |M d̂| "
          f"{fmt(torque_peak)} N·m")  # fmt: skip
    print(f"for {scenario.name} (ftc_observers, margin {a.margin}):")
    print(f"    hidden: {units}")
    print(f"    diag_model_bound: {fmt(a.margin * model_peak)}   # rad/s^2")
    print(f"    diag_torque_bound: {fmt(a.margin * torque_peak)}  # N*m")
    if me != "ideal" or a.set:
        design = design_path(robot.name, me) if not a.out else out.with_suffix(".yaml")
        design.write_text(
            f"# The robust method's design for {robot.name} plants of the model error preset "
            f"{me}" + (", with " + ", ".join(a.set) if a.set else "") + ", from:\n"
            f"# python -m ftc_analysis.fit_diagnosis --robot {robot.name} --model-error {me}"
            + ("" if a.model_error_seed is None else f" --model-error-seed {a.model_error_seed}")
            + f" --runs {a.runs} --hold-out {a.hold_out} --duration "
            f"{a.duration:g} --hidden {a.hidden} --amplitude {a.amplitude} --frequency "
            f"{a.frequency} --seed {a.seed} --margin {a.margin:g}"
            + (f" --step-speed {a.step_speed:g}" if a.step_speed > 0 else "")
            + "".join(f" --set {s}" for s in a.set)
            + f"\nweights_file: {out.name}\n"
            f"hidden: {units}\n"
            f"diag_model_bound: {fmt(a.margin * model_peak)}   # rad/s^2\n"
            f"diag_torque_bound: {fmt(a.margin * torque_peak)}   # N*m\n"
        )
        print(f"wrote {design}")
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
