"""Train the robust method's default NN weights on fault-free operation, varied trajectories.

    python bench/diagnosis_pretrain.py [--runs 12] [--duration 50] [--seed 11] [--out PATH]

The NN of eq. 7-14 (paper rates ρ, 20 hidden units, the node's input scales, k = 3 1/s as
the pre-training of ``ftc_analysis.paper``) learns over ``runs`` consecutive fault-free
headless runs of ``duration`` s, each with its own random reference (amplitudes 0.2-0.8 rad,
frequencies 0.05-0.3 Hz per joint, as ``bench/diagnosis_eval.py``'s fault-free and sweep
cases, seeded apart), under the ``puma560_encoder`` sensor, ``ftc`` mode, the weights
carried from one run to the next.  Writes ``ftc_observers/data/nn_weights_puma560_3dof.npz``
(``ObserverPipeline.save_weights``), which ``method: robust`` loads when ``weights_file`` is
empty and ``nn_pretrained`` is true.  Prints each run's largest fault-free |φ̂| (rad/s²).
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from ftc_analysis import headless as hl
from ftc_common.timebase import seconds, tick_ns
from ftc_observers.pipeline import PRETRAINED_WEIGHTS


def random_traj(rng):
    return {
        "traj_amplitude": [float(x) for x in rng.uniform(0.2, 0.8, 3)],
        "traj_frequency": [float(x) for x in rng.uniform(0.05, 0.3, 3)],
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=12)
    ap.add_argument("--duration", type=float, default=50.0, help="s per run")
    ap.add_argument("--seed", type=int, default=11)
    ap.add_argument("--out", default=str(PRETRAINED_WEIGHTS))
    a = ap.parse_args(argv)
    rng = np.random.default_rng(a.seed)
    weights = None
    for i in range(a.runs):
        ov = {
            "ftc_observers": {
                "method": "robust",
                "nn_pretrained": False,
                "sensor_preset": "puma560_encoder",
                "nn_k": [3.0, 3.0, 3.0],
                "learning_start": 0.2,
                "learning_duration": a.duration,
                "learning_stop_on_fault": False,
            },
            "puma_sim": {"sensor_preset": "puma560_encoder", "noise_seed": i},
            "fault_injector": {"arm_on_start": False},
            "ftc_controller": dict(random_traj(rng), mode="ftc"),
        }
        sc = hl.Scenario.load(None, ov)
        plant, _, obs, ctl = hl.build(sc)
        if weights is not None:
            obs.nn.W[...], obs.nn.V[...] = weights
        dt = tick_ns(sc.plant["rate"])
        y = plant.measure()
        est = obs.reset(y)
        peak = np.zeros(3)
        for k in range(int(round(a.duration * 1e9 / dt))):
            t = seconds(k * dt)
            tau = ctl.torque(t, y, est)
            plant.step(tau, (0.0, 0.0, 0.0))
            y = plant.measure()
            est = obs.update(y, tau, seconds((k + 1) * dt))
            if t >= 1.0:
                peak = np.maximum(peak, np.abs(est.fault_hat))
        weights = (obs.nn.W.copy(), obs.nn.V.copy())
        print(f"run {i + 1}/{a.runs}: largest |φ̂| while learning {np.round(peak, 3)} rad/s²")
        sys.stdout.flush()
    obs.save_weights(a.out)
    print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
