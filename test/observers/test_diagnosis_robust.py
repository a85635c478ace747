"""The robust diagnosis (ESO tuned to the sensor, noise-model thresholds, actuator-space
isolation, no blind window) and the plant's sensor model, from the cores alone."""

import math

import numpy as np
import pytest

from ftc_analysis.evaluate_observers import metrics, simulate
from ftc_observers.diagnosis import NoiseModelDiagnoser
from ftc_observers.eso import (
    _closed_loop,
    design_bandwidth,
    disturbance_noise,
    eso_gains,
    filtered_disturbance_noise,
)
from ftc_observers.pipeline import ObserverParams, ObserverPipeline
from puma560_model import akb_model as akb
from puma560_model.sensors import SENSOR_PRESETS, encoder_resolution, measurement_error_std
from puma_sim.plant import PlantParams, PumaPlant

H = 1e-3
T_F = 1.0


# --- sensor model ----------------------------------------------------------------------


def test_puma560_encoder_preset_quantizes_each_joint_to_its_count():
    plant = PumaPlant(PlantParams(sensor_preset="puma560_encoder", q0=(0.1234567, -0.4, 0.77)))
    p = SENSOR_PRESETS["puma560_encoder"]
    r = encoder_resolution(p["counts_per_rev"], p["gear_ratio"])
    np.testing.assert_allclose(r, (2.509e-5, 1.457e-5, 2.925e-5), rtol=1e-3)
    assert plant.resolution == r
    y = plant.measure()
    for yi, qi, ri in zip(y, plant.q, r, strict=True):
        assert abs(yi / ri - round(yi / ri)) < 1e-6  # a whole number of counts
        assert abs(yi - qi) <= 0.5 * ri + 1e-15
    assert plant.q == (0.1234567, -0.4, 0.77)  # the state (ground truth) is not quantized


def test_counts_and_gear_give_the_resolution_and_noise_and_quantization_combine():
    pp = PlantParams(encoder_counts_per_rev=1000.0, encoder_gear_ratio=(10.0, 20.0, 40.0))
    assert PumaPlant(pp).resolution == encoder_resolution(1000.0, (10.0, 20.0, 40.0))
    both = PumaPlant(PlantParams(noise_std=1e-4, quantization=1e-3, q0=(0.2005,) * 3))
    ys = np.array([both.measure() for _ in range(2000)])
    assert np.allclose(np.round(ys / 1e-3) * 1e-3, ys)  # quantized after the noise
    assert len(np.unique(ys[:, 0])) > 1  # ... and the noise dithers it
    noisy = PumaPlant(PlantParams(noise_std=1e-4, q0=(0.2, 0.2, 0.2)))
    e = np.array([noisy.measure() for _ in range(4000)]) - 0.2
    assert 0.9e-4 < e.std() < 1.1e-4
    assert measurement_error_std((1e-3,) * 3, 0.0)[0] == pytest.approx(1e-3 / math.sqrt(12))
    with pytest.raises(ValueError, match="sensor_preset"):
        PumaPlant(PlantParams(sensor_preset="laser"))
    with pytest.raises(ValueError, match="encoder_gear_ratio"):
        PumaPlant(PlantParams(encoder_gear_ratio=(1.0, 0.0, 1.0)))


# --- extended-state observer -----------------------------------------------------------


@pytest.mark.parametrize("order", [1, 2])
def test_eso_gains_place_every_eigenvalue_at_the_bandwidth(order):
    g = eso_gains(150.0, H, order)
    ev = np.linalg.eigvals(_closed_loop(g, H))
    # a multiple eigenvalue is ill-conditioned: compare the characteristic polynomial
    np.testing.assert_allclose(
        np.poly(ev), np.poly([math.exp(-150.0 * H)] * (order + 2)), atol=1e-9
    )


def test_noise_design_picks_the_largest_quiet_bandwidth():
    w = design_bandwidth(H, 1e-5, 0.05, 300.0, 2)
    assert 10.0 < w < 300.0
    assert disturbance_noise(w, H, 1e-5, 2)[0] == pytest.approx(0.05, rel=1e-3)
    assert disturbance_noise(1.1 * w, H, 1e-5, 2)[0] > 0.05
    assert design_bandwidth(H, 0.0, 0.05, 300.0, 2) == 300.0  # noise-free: full bandwidth


def _hold(t, y, est, kp=100.0, kv=20.0):
    """Computed torque holding q = (0, 0.3, 0.2) with Δ̂ + φ̂ compensation."""
    qd = (0.0, 0.3, 0.2)
    m, h = akb.mass_and_bias(y, est.x2_hat)
    v = [
        kp * (qd[i] - y[i]) - kv * est.x2_hat[i] - est.delta_hat[i] - est.fault_hat[i]
        for i in range(3)
    ]
    mv = akb.mass_times(m, tuple(v))
    return tuple(mv[i] + h[i] for i in range(3))


def test_disturbance_estimate_noise_matches_the_lyapunov_design():
    """White position noise: the spread of d̂ is the σ_d the thresholds are built on."""
    p = ObserverParams(
        method="robust", learning_duration=0.0, nn_pretrained=False, sensor_noise_std=1e-5
    )
    pp = PlantParams(uncertainty_scale=0.0, noise_std=1e-5, q0=(0.0, 0.3, 0.2), noise_seed=3)
    rec = simulate(p, 4.0, pp, fault=lambda t: (0.0, 0.0, 0.0), controller=_hold)
    pipe = rec["pipeline"]
    d = rec["fault_hat"][rec["t"] >= 1.0]
    predicted = np.array(pipe.rdiag.sigma)
    np.testing.assert_allclose(d.std(axis=0), predicted, rtol=0.15)
    assert np.all(np.abs(d.mean(axis=0)) < 0.3 * predicted)
    assert pipe.rdiag.status == (0, 0, 0)


# --- robust diagnosis, closed loop ------------------------------------------------------


def constant_fault(t):
    return (0.0, 6.0, -3.0) if t >= T_F else (0.0, 0.0, 0.0)


def _ctc(t, y, est, kp=100.0, kv=20.0):
    qd = [0.5 * (1 - math.cos(t)), 0.4 * (1 - math.cos(1.3 * t)), 0.6 * (1 - math.cos(0.9 * t))]
    vd = [0.5 * math.sin(t), 0.52 * math.sin(1.3 * t), 0.54 * math.sin(0.9 * t)]
    ad = [0.5 * math.cos(t), 0.676 * math.cos(1.3 * t), 0.486 * math.cos(0.9 * t)]
    m, h = akb.mass_and_bias(y, est.x2_hat)
    v = [
        ad[i]
        + kv * (vd[i] - est.x2_hat[i])
        + kp * (qd[i] - y[i])
        - est.delta_hat[i]
        - est.fault_hat[i]
        for i in range(3)
    ]
    mv = akb.mass_times(m, tuple(v))
    return tuple(mv[i] + h[i] for i in range(3))


@pytest.mark.parametrize("sensor", ["quantization", "noise"])
def test_robust_detects_and_reconstructs_under_real_sensors_where_the_paper_fails(sensor):
    if sensor == "quantization":
        pp = dict(quantization=2.5e-5)
        op = dict(sensor_resolution=(2.5e-5,) * 3)
    else:
        pp = dict(noise_std=1e-5)
        op = dict(sensor_noise_std=1e-5)
    common = dict(
        learning_duration=0.0,
        nn_pretrained=False,
        diag_startup_time=0.3,
        diag_calibration_time=0.4,
    )
    robust = metrics(
        simulate(
            ObserverParams(method="robust", **common, **op),
            T_F + 1.5,
            PlantParams(**pp),
            constant_fault,
            _ctc,
        ),
        fault_time=T_F,
    )
    assert not robust["false_alarm"]
    assert math.isnan(robust["flag_delay"][0])  # joint 1 never flagged
    assert all(0.0 <= robust["flag_delay"][i] <= 0.05 for i in (1, 2)), robust["flag_delay"]
    assert all(0.0 <= robust["onset_error"][i] <= robust["flag_delay"][i] for i in (1, 2))
    # against φ + Δ − Δ̂ (no NN here: Δ̂ = 0): what the sensor leaves in the estimate
    assert np.all(robust["fault_rms"] <= 0.15), robust["fault_rms"]
    paper = metrics(
        simulate(
            ObserverParams(method="paper", **common),
            T_F + 1.5,
            PlantParams(**pp),
            constant_fault,
            _ctc,
        ),
        fault_time=T_F,
    )
    assert np.all(paper["fault_rms"] > 0.5)  # the 1/h² amplification of the EOI


def test_large_fault_keeps_the_velocity_estimate_where_the_sto_loses_it():
    def big(t):
        return (0.0, 20.0, 0.0) if t >= T_F else (0.0, 0.0, 0.0)

    common = dict(
        learning_duration=0.0,
        nn_pretrained=False,
        diag_startup_time=0.3,
        diag_calibration_time=0.4,
    )
    r = metrics(
        simulate(ObserverParams(method="robust", **common), T_F + 1.0, None, big, _ctc),
        fault_time=T_F,
    )
    assert np.all(r["velocity_rms"] < 0.01) and np.all(r["fault_rms"] < 0.2)
    assert 0.0 <= r["flag_delay"][1] <= 0.02 and math.isnan(r["flag_delay"][0])
    p = metrics(
        simulate(ObserverParams(method="paper", **common), T_F + 1.0, None, big, _ctc),
        fault_time=T_F,
    )
    assert p["fault_rms"][1] > 1.0  # α = 12 < 20: the sliding mode is lost


def test_fault_during_learning_is_flagged_and_not_learnt():
    """Paper fault at 1 s while the NN learns over [0.2, 6.2) s: flagged, learning stops."""
    rec = simulate(
        ObserverParams(method="robust", nn_pretrained=False), 2.0, None, constant_fault, _ctc
    )
    t, st, lrn = rec["t"], rec["status"], rec["learning"]
    flag = [t[np.argmax(st[:, i] > 0)] if st[:, i].any() else math.nan for i in range(3)]
    assert math.isnan(flag[0]) and T_F <= flag[1] <= T_F + 0.05 and T_F <= flag[2] <= T_F + 0.05
    assert lrn[(t > 0.3) & (t < T_F)].all()
    assert not lrn[t >= min(flag[1:]) + H].any()  # learning stopped for good
    w = rec["pipeline"].nn.W.copy()
    assert np.all(np.abs(rec["fault_hat"][t >= T_F + 0.5] - (0.0, 6.0, -3.0)).max(axis=0) < 1.5)
    assert np.array_equal(w, rec["pipeline"].nn.W)


# --- the decision rule -----------------------------------------------------------------


def test_noise_model_thresholds_rate_and_actuator_isolation():
    d = NoiseModelDiagnoser(
        (0.05, 0.05, 0.1),
        (0.04, 0.04, 0.08),
        H,
        (1.0, 1.0, 1.0),
        (2.0, 2.0, 2.0),
        z=6.0,
        persistence=2,
        startup_time=0.5,
    )
    assert d.thresholds == pytest.approx((1.3, 1.3, 1.6))
    nu0 = 0.04 / H / (2 * math.pi * 0.05)
    assert d.false_alarm_rate[0] == pytest.approx(2 * nu0 * math.exp(-18.0))
    assert d.update(0.1, (9.0, 9.0, 9.0))[0] == (0, 0, 0)  # before start-up
    # a torque fault of 40 N*m on actuator 2 seen in joint acceleration: M⁻¹ e2 τ couples
    q = (0.0, 0.3, 0.2)
    m, _ = akb.mass_and_bias(q, (0.0, 0.0, 0.0))
    rows = ((m[0], m[1], m[2]), (m[1], m[3], m[4]), (m[2], m[4], m[5]))
    acc = akb.solve_inertia(m, (0.0, 40.0, 0.0))
    t = 0.5
    for _ in range(3):
        d.update(t := t + H, (0.0, 0.0, 0.0), rows)
    on = t
    for _ in range(2):
        d.update(t := t + H, acc, rows)
    assert d.actuator_status == (0, 1, 0)  # isolated to actuator 2
    assert d.actuator_onset[1] == on and d.actuator_flag_time[1] == t
    assert sum(d.status) >= 2  # the acceleration view flags more than one joint
    assert d.suspect


def test_robust_loads_the_pretrained_weights_and_paper_does_not():
    robust = ObserverPipeline(ObserverParams(method="robust"))
    assert robust.trained and not robust.reset((0.0, 0.0, 0.0)).learning
    assert robust.diag is robust.rdiag and robust.diag.phase == "startup"
    paper = ObserverPipeline(ObserverParams(method="paper"))
    assert not paper.trained and not np.any(paper.nn.W)
    with pytest.raises(ValueError, match="method"):
        ObserverPipeline(ObserverParams(method="magic"))


@pytest.mark.parametrize(
    "reference",
    [{}, {"traj_amplitude": [-0.8, 0.5, -0.6], "traj_frequency": [0.2, 0.3, 0.4]}],
    ids=["paper", "negative_amplitudes"],
)
def test_packaged_network_approximates_the_uncertainty_on_references_it_never_saw(reference):
    """The report's Fig. 2 criterion (NN error at most 0.3 of Δ's RMS on every joint), frozen,
    noise-free, on the paper's reference and on one below q0 (measured: 0.13 / 0.06 / 0.03
    and 0.08 / 0.08 / 0.02)."""
    from ftc_analysis import headless

    ov = {
        "puma_sim": {"duration": 10.0},
        "fault_injector": {"arm_on_start": False},
        "ftc_controller": dict(reference, mode="ctc_nn"),
    }
    s = headless.run(headless.Scenario.load(None, ov))
    on = s.t >= 1.0
    err = np.sqrt(np.mean((s.delta_hat[on] - s.delta[on]) ** 2, axis=0))
    assert np.all(err < 0.3 * np.sqrt(np.mean(s.delta[on] ** 2, axis=0)))
    assert not s.status.any() and not s.actuator_status.any()  # no false alarm either view


# --- the low-passed second test -----------------------------------------------------------


def test_low_passed_noise_matches_its_lyapunov_design_and_the_kernel_filters_as_documented():
    """White position noise, no model error: the spread of d̄ (d̂ low-passed with
    diag_slow_time_constant) is the σ̄ its thresholds are built on, a small fraction of d̂'s;
    the diagnoser's d̄ is the documented recursion over d̂."""
    from ftc_analysis import closed_loop, headless

    ov = {
        "puma_sim": {"uncertainty_scale": 0.0, "noise_std": 1e-5, "noise_seed": 3},
        "ftc_observers": {"nn_pretrained": False, "learning_duration": 0.0},
        "fault_injector": {"arm_on_start": False},
    }
    sc = headless.Scenario.load(None, ov)
    s = headless.run(sc, duration=8.0)
    pipe = headless.build(sc)[2]
    d = pipe.rdiag
    assert sc.observer["sensor_noise_std"] == 1e-5  # designed for the plant's sensor
    assert d.slow_time_constant == 0.05 and 0.0 < d.slow_c < 1.0
    # the filter starts at the residual of the tick the test is armed on (0.5 s)
    k0 = int(np.argmax(s.t >= 0.5 - 1e-9))
    acc = s.z_eq[k0].copy()
    d_bar = np.empty_like(s.z_eq)
    for k in range(k0, len(s.t)):
        acc += d.slow_c * (s.z_eq[k] - acc)
        d_bar[k] = acc
    late = s.t >= 1.5
    np.testing.assert_allclose(d_bar[late].std(axis=0), d.slow_sigma, rtol=0.25)
    np.testing.assert_allclose(s.z_eq[late].std(axis=0), d.sigma, rtol=0.15)
    assert all(sb < 0.2 * sf for sb, sf in zip(d.slow_sigma, d.sigma, strict=True))
    # the compiled diagnoser over the same y and τ ends on the same d̄
    pipe.reset(tuple(s.y[0]), float(s.t[0]))
    closed_loop.observe(pipe, s.y, s.tau, s.t)
    np.testing.assert_allclose(d.slow_residual, d_bar[-1], rtol=1e-9, atol=1e-12)
    assert d.status == (0, 0, 0) and d.actuator_status == (0, 0, 0)


def test_filtered_noise_tends_to_the_unfiltered_as_the_time_constant_vanishes():
    w, sv = 150.0, 2e-5
    assert filtered_disturbance_noise(w, H, sv, 2, 1e-9) == pytest.approx(
        disturbance_noise(w, H, sv, 2), rel=1e-9
    )
    slow = [filtered_disturbance_noise(w, H, sv, 2, tc)[0] for tc in (0.01, 0.05, 0.2)]
    assert slow[0] > slow[1] > slow[2] > 0.0


def test_low_passed_test_flags_a_fault_below_the_fast_threshold_on_its_own_joint():
    """σ = 0.1, σ̄ = 0.01 rad/s², b = 0.5, z = 7: thresholds 1.2 (d̂) and 0.57 (d̄).  A
    constant residual of 0.8 rad/s² on joint 2 stays under the first and raises the second
    T ln(0.8 / (0.8 - 0.57)) = 62 ms after it appears; without the second test, never."""

    def diag(tc):
        return NoiseModelDiagnoser(
            (0.1,) * 3, (0.05,) * 3, H, (0.5,) * 3, (2.0,) * 3, z=7.0, persistence=2,
            startup_time=0.1, slow_noise_std=(0.01,) * 3, slow_increment_std=(0.002,) * 3,
            slow_time_constant=tc,
        )  # fmt: skip

    fast, both = diag(0.0), diag(0.05)
    assert both.thresholds == pytest.approx((1.2,) * 3)
    assert both.slow_thresholds == pytest.approx((0.57,) * 3)

    # Rice's bound 2 ν0 e^{-z²/2}, ν0 = (σ'/h) / (2π σ), of each test, added
    def rice(sd, inc):
        return 2.0 * (inc / H) / (2.0 * math.pi * sd) * math.exp(-24.5)

    assert fast.false_alarm_rate[0] == pytest.approx(rice(0.1, 0.05))
    assert both.false_alarm_rate[0] == pytest.approx(rice(0.1, 0.05) + rice(0.01, 0.002))
    for d in (fast, both):
        t = 0.0
        while t < 0.3:
            d.update(t := t + H, (0.0, 0.0, 0.0))
        onset = t
        while t < 0.6:
            d.update(t := t + H, (0.0, 0.8, 0.0))
    assert fast.status == (0, 0, 0)
    assert both.status == (0, 1, 0)
    delay = both.flag_time[1] - onset
    assert 0.05 * math.log(0.8 / 0.23) < delay < 0.05 * math.log(0.8 / 0.23) + 0.005
    assert both.onset[1] < both.flag_time[1]  # the last tick d̄ was under half its threshold
