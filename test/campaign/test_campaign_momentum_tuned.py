"""The ``momentum_tuned`` baseline: the momentum residual on the robust loop's velocity, with
the robust method's learnt uncertainty in its model, its gain and thresholds chosen on the
held-out fault-free runs."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from ftc_campaign import methods, momentum, sets

GAINS = methods.TUNED_GAINS


def cal_row(peaks_per_gain, sensor="s", **kw):
    row = {"sensor": sensor, "robot": sets.PRESET_ROBOT, "model_error": "ideal", **kw}
    for k, p in zip(GAINS, peaks_per_gain, strict=True):
        row[f"momentum_tuned_calibration_peak_{k:g}"] = " ".join(str(x) for x in p)
    return row


def test_the_gain_taken_flags_the_reference_step_soonest_at_its_thresholds():
    f = methods._step_torque(sets.PRESET_ROBOT)  # M_jj(q0) x 2 rad/s² (N·m)
    assert f.shape == (3,) and np.all(f > 0.0)
    m = methods.METHODS["momentum"]
    # peaks growing as sqrt(K): a slower gain is quieter but slower
    peaks = [list(0.1 * math.sqrt(k) * f / 10.0) for k in GAINS]
    rows = [cal_row(peaks), cal_row([[0.5 * x for x in p] for p in peaks])]
    got = methods.tuned_momentum(rows)["s"]
    delays = []
    for k, p in zip(GAINS, peaks, strict=True):
        thr = m["factor"] * np.array(p) + m["floor"]
        ratio = thr / f
        delays.append(np.max(-np.log1p(-ratio) / k) if np.all(ratio < 1) else math.inf)
    best = int(np.argmin(delays))
    assert got["gain"] == GAINS[best]
    assert got["thresholds"] == pytest.approx(m["factor"] * np.array(peaks[best]) + m["floor"])
    # no gain below the step on every joint: the least largest ratio
    loud = [[10.0 * x for x in fj] for fj in [list(f)] * len(GAINS)]
    loud[2] = [5.0 * x for x in f]
    assert methods.tuned_momentum([cal_row(loud)])["s"]["gain"] == GAINS[2]
    # keys per sensor and plant, rows without the columns ignored
    two = methods.tuned_momentum([cal_row(peaks, "a"), cal_row(peaks, "a", plant="mj"), {}])
    assert set(two) == {"a", "a:mj"}


@pytest.fixture(scope="module")
def runs():
    s = sets.load("model_error")
    cal = next(c for c in s.calibration if c.sensor == "enc18" and c.model_error == "ideal")
    cal = dataclasses.replace(cal, duration=6.0)
    fault = next(r for r in s.runs if r.fault_class == "torque_bias" and r.model_error == "ideal")
    fault = dataclasses.replace(fault, joints=(2,), magnitude=20.0, profile="abrupt", onset=4.0,
                                duration=6.0, sensor="enc18", noise_std=0.0,
                                quantization=cal.quantization)  # fmt: skip
    names = ("robust", "momentum_tuned")
    row_cal = methods.run_one(cal, methods=names)
    tuned = methods.tuned_momentum([row_cal])["enc18"]
    return row_cal, tuned, methods.run_one(fault, methods=names, tuned=tuned), fault


def test_a_calibration_run_gives_a_peak_per_gain_and_a_faulty_run_is_scored(runs):
    row_cal, tuned, row, _ = runs
    for k in GAINS:
        p = [float(x) for x in row_cal[f"momentum_tuned_calibration_peak_{k:g}"].split()]
        assert len(p) == 3 and all(0.0 < x < 20.0 for x in p)
    assert tuned["gain"] in GAINS and len(tuned["thresholds"]) == 3
    assert row["momentum_tuned_gain"] == tuned["gain"]
    assert row["momentum_tuned_detected"] and row["momentum_tuned_false_alarms"] == 0
    assert row["momentum_tuned_flagged"] == "2" and row["momentum_tuned_isolation_correct"]
    assert 0.0 < row["momentum_tuned_flag_delay_s"] < 0.1


def test_the_learnt_uncertainty_takes_the_plant_s_eq_27_term_out_of_the_residual(runs):
    """Fault-free, the robust loop: the residual with M(y) Δ̂ in its model is smaller than
    the one without it (the plant's friction-like term, which Δ̂ has learnt)."""
    from ftc_analysis import headless

    _, tuned, _, fault = runs
    spec = dataclasses.replace(fault, fault_class="none", joints=(), onset=math.nan)
    ov = methods.overrides_for(spec)
    ov["ftc_observers"].update(methods.robust_overrides(spec))
    rs = headless.run(methods.scenario(spec, ov))
    model = methods.model_of(spec)
    k = tuned["gain"]
    with_nn = methods.tuned_residual(rs, k, model)
    bare = momentum.residual(rs.y, rs.x2_hat, rs.tau, 1e-3, k, model)
    late = rs.t >= 1.0
    rms_nn, rms_bare = (np.sqrt(np.mean(r[late] ** 2, axis=0)) for r in (with_nn, bare))
    assert np.all(rms_nn < 0.8 * rms_bare)  # measured: 0.55, 0.69, 0.34 of it
