"""The NN metrics split (learning / frozen), the learning window, and the pre-training workflow."""

import json
import math
from types import SimpleNamespace

import numpy as np

from ftc_analysis import figures, metrics, paper
from ftc_common.exit_codes import EXIT_USAGE
from ftc_observers.pipeline import ObserverParams, ObserverPipeline

H = 1e-3


def test_metrics_split_learning_and_frozen_windows():
    t = np.arange(0, 10000) * H  # 0 .. 9.999 s, fault at 9 s
    delta = np.stack([np.sin(t), np.cos(t), 2 + 0 * t], axis=1)
    learning = (t >= 0.2 - 1e-9) & (t < 6.2 - 1e-9)
    # exact while learning, 0 afterwards: learning error 0, frozen error = RMS of delta
    delta_hat = np.where(learning[:, None], delta, 0.0)
    fault = np.zeros_like(delta)
    fault[t >= 9.0, 1] = 6.0
    q = np.zeros_like(delta)
    m = metrics.compute(t, q, q, delta=delta, delta_hat=delta_hat, fault=fault, learning=learning)
    assert m["nn_window_learning_s"] == [3.2, 6.2]
    np.testing.assert_allclose(m["nn_window_frozen_s"], [6.2, 9.0])
    assert m["rel_uncertainty_error_learning"] == [0.0, 0.0, 0.0]
    np.testing.assert_allclose(m["rel_uncertainty_error_frozen"], [1.0, 1.0, 1.0])
    # no learning in the run (weights loaded): the whole [settle, T_f) window is "frozen"
    m = metrics.compute(
        t, q, q, delta=delta, delta_hat=delta, fault=fault, learning=np.zeros(len(t), bool)
    )
    assert m["nn_window_learning_s"] is None and m["rel_uncertainty_error_learning"] == [None] * 3
    assert m["nn_window_frozen_s"] == [1.0, 9.0]
    assert m["rel_uncertainty_error_frozen"] == [0.0, 0.0, 0.0]


def test_learning_flag_follows_learning_start_and_diagnosis_waits_for_the_freeze():
    p = ObserverParams(
        method="paper",
        learning_start=0.3,
        learning_duration=0.2,
        diag_startup_time=0.1,
        diag_calibration_time=0.1,
    )
    pipe = ObserverPipeline(p)
    est = pipe.reset((0.0, 0.0, 0.0))
    flags, phases = [est.learning], [pipe.diag.phase]
    w_before = pipe.nn.W.copy()
    for k in range(1, 700):
        est = pipe.update((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), k * H)
        flags.append(est.learning)
        phases.append(pipe.diag.phase)
        if k == 299:  # no learning step before 0.3 s
            np.testing.assert_array_equal(pipe.nn.W, w_before)
    flags, t = np.array(flags), np.arange(700) * H
    np.testing.assert_array_equal(flags, (t >= 0.3 - 1e-9) & (t < 0.5 - 1e-9))
    # the diagnosis calibrates only after the freeze (0.5 s), although it is past its
    # start-up (0.1 s) and the NN is not learning yet before 0.3 s
    first_cal = phases.index("calibrating")
    assert abs(t[first_cal] - 0.5) < 1.5 * H
    assert phases[-1] == "armed"


def test_fig2_shading_is_the_learning_window():
    t = np.arange(0, 1000) * H
    s = SimpleNamespace(t=t, learning=(t >= 0.2 - 1e-9) & (t < 0.6 - 1e-9))
    a, b = figures.learning_span(s)
    assert math.isclose(a, 0.2) and math.isclose(b, 0.6)
    assert figures.learning_span(SimpleNamespace(t=t, learning=np.zeros(1000, bool))) is None


def test_pretrain_workflow_saves_weights_and_runs_frozen(tmp_path):
    out = tmp_path / "paper"
    paper.main(
        [
            "--out",
            str(out),
            "--modes",
            "ftc",
            "--duration",
            "1.2",
            "--pretrain",
            "1.0",
            "--no-figures",
            "--set",
            "ftc_observers.learning_duration=0.5",
            "--set",
            "ftc_observers.method=paper",
        ]
    )
    doc = json.loads((out / "metrics.json").read_text())
    pre = doc["pretrained"]
    assert pre["seconds"] == 1.0 and pre["k"] == 3.0
    weights = out / "nn_weights.npz"
    assert pre["weights_file"] == str(weights.resolve()) and weights.is_file()
    # the training run learnt from learning_start (0.2 s) to its end (1.0 s)
    np.testing.assert_allclose(pre["training_run"]["nn_window_learning_s"], [0.6, 1.0])
    # the in-run variant learnt over [0.2, 0.7) s; the pre-trained one not at all
    np.testing.assert_allclose(doc["modes"]["ftc"]["nn_window_learning_s"], [0.45, 0.7])
    assert pre["modes"]["ftc"]["nn_window_learning_s"] is None
    assert pre["modes"]["ftc"]["nn_window_frozen_s"] == [1.0, 1.2]
    loaded = ObserverPipeline(ObserverParams(weights_file=str(weights)))
    trained = ObserverPipeline(ObserverParams(method="paper"))
    assert loaded.trained and not np.array_equal(loaded.nn.W, trained.nn.W)
    report = (out / "report.md").read_text()
    assert "pre-trained 1 s, frozen from the start" in report
    assert "stated for the paper-as-printed in-run" in report


def test_pretrain_of_the_robust_default_is_refused_with_the_way_out(tmp_path, capsys):
    """The robust default loads a network trained once: --pretrain (in-run learning of the
    paper's network) would save that network unchanged, so it is refused, saying why."""
    args = ["--out", str(tmp_path), "--modes", "ftc", "--duration", "0.5", "--no-figures"]
    assert paper.main([*args, "--pretrain", "1.0"]) == EXIT_USAGE
    assert "method=paper" in capsys.readouterr().err
    assert not (tmp_path / "nn_weights.npz").exists()
    assert not (tmp_path / "report.md").exists()  # refused before any run
