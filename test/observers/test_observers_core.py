"""ftc_observers cores without ROS: super-twisting schemes, filter, NN, diagnosis, closed loop."""

import math

import numpy as np
import pytest

from ftc_analysis.evaluate_observers import metrics, simulate
from ftc_common.parameters import load_node_parameters, resolve
from ftc_observers.diagnosis import FaultDiagnoser
from ftc_observers.pipeline import (
    NODE_PARAMETERS,
    ObserverParams,
    ObserverPipeline,
    params_from_values,
)
from ftc_observers.super_twisting import SuperTwistingObserver, implicit_step
from puma560_model import akb_model as akb
from puma_sim.plant import PlantParams, PumaPlant

H = 1e-3


# --- super-twisting observer ---------------------------------------------------------


@pytest.mark.parametrize("r", [0.0, 3e-6, -1.2e-5, 1.2e-5, 4e-5, -2e-3, 0.7])
def test_implicit_step_solves_its_inclusion(r):
    alpha, lam = 12.0, 8.0
    e, s = implicit_step(r, H, alpha, lam)
    assert -1.0 <= s <= 1.0
    if e != 0.0:
        assert s == math.copysign(1.0, e)  # s ∈ Sign(e⁺)
    residual = e + H * lam * math.sqrt(abs(e)) * s + H * H * alpha * s - r
    assert abs(residual) <= 1e-15 + 1e-12 * abs(r)
    assert (e == 0.0) == (abs(r) <= H * H * alpha)


def _open_loop(scheme, qd0=(1.0, -0.8, 0.5), ticks=600):
    """Plant without uncertainty under a smooth torque; STO starting with x̂2 = 0."""
    plant = PumaPlant(PlantParams(uncertainty_scale=0.0, qd0=qd0, q0=(0.0, 0.3, 0.2)))
    sto = SuperTwistingObserver(scheme=scheme)
    sto.reset(plant.measure())
    errs, es = [], []
    for k in range(ticks):
        t = k * H
        tau = tuple(akb.gravity_torque(plant.q) + np.array([2.0, 5.0, 1.0]) * math.sin(3 * t))
        plant.step(tau)
        x1, x2, _, _ = sto.step(plant.measure(), plant.applied_torque, (0.0, 0.0, 0.0), H)
        errs.append(np.abs(np.array(x2) - plant.qd))
        es.append(np.abs(np.array(plant.q) - x1))
    return np.array(errs), np.array(es)


def test_implicit_sto_converges_in_finite_time_from_wrong_velocity():
    errs, es = _open_loop("implicit")
    assert errs[0].max() > 0.4  # starts ~1 rad/s off
    # finite time: the discrete sliding set e = 0 is reached exactly and kept
    reached = [np.nonzero(es[:, i] != 0.0)[0].max() + 1 for i in range(3)]
    assert 0 < max(reached) < 400
    assert np.all(es[400:] == 0.0)
    assert errs[400:].max() < 2e-3  # only the h/2 q̈ lag of a difference is left


def test_explicit_sto_converges_from_wrong_velocity_with_chattering():
    errs, _ = _open_loop("explicit")
    assert errs[0].max() > 0.4
    assert errs[400:].max() < 0.05  # bounded by the sign() ripple, ~h α
    assert errs[400:].max() > 1e-3  # ... which the implicit scheme removes


def test_filter_is_the_exact_discretization_of_eq_21():
    a = 0.002
    sto = SuperTwistingObserver(filter_time_constant=a)
    plant = PumaPlant(PlantParams(uncertainty_scale=0.0))
    sto.reset(plant.measure())
    zbar, g = np.zeros(3), 1.0 - math.exp(-H / a)
    for k in range(50):
        plant.step(tuple(akb.gravity_torque(plant.q)), (0.0, 6.0 if k >= 10 else 0.0, 0.0))
        _, _, z_eq, z_bar = sto.step(plant.measure(), plant.applied_torque, (0.0,) * 3, H)
        zbar += g * (np.array(z_eq) - zbar)
        np.testing.assert_allclose(z_bar, zbar, rtol=1e-12, atol=1e-15)
    assert abs(z_bar[1] - 6.0) < 0.05  # the step fault, reconstructed


# --- closed loop from the cores alone ---------------------------------------------------


def _ctc(t, y, est, kp=100.0, kv=20.0):
    """Computed torque on x̂2 with Δ̂ + φ̂ compensation (the test's own law, eq. 24-26)."""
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


T_F = 1.0
SHORT = dict(
    method="paper", learning_duration=0.0, diag_startup_time=0.3, diag_calibration_time=0.4
)


def constant_fault(t):
    return (0.0, 6.0, -3.0) if t >= T_F else (0.0, 0.0, 0.0)


def sinusoidal_fault(t):
    return (0.0, 6.0 * math.sin(2.0 * t), 4.0 * math.sin(t)) if t >= T_F else (0.0, 0.0, 0.0)


@pytest.mark.parametrize("fault", [constant_fault, sinusoidal_fault])
def test_closed_loop_fault_reconstruction_and_diagnosis(fault):
    rec = simulate(ObserverParams(**SHORT), T_F + 0.8, fault=fault, controller=_ctc)
    mt = metrics(rec, fault_time=T_F)
    assert np.all(mt["velocity_rms"] <= 1e-3)
    assert np.all(mt["fault_rms"] <= 0.05), mt["fault_rms"]  # the implicit-scheme target
    assert not mt["false_alarm"]
    assert math.isnan(mt["flag_delay"][0])  # joint 1 never flagged
    assert 0.0 <= mt["flag_delay"][1] <= 0.02 and 0.0 <= mt["flag_delay"][2] <= 0.02
    assert all(0.0 <= mt["onset_error"][i] <= mt["flag_delay"][i] for i in (1, 2))


def test_explicit_scheme_reconstructs_far_worse_at_graph_rate():
    rec = simulate(
        ObserverParams(scheme="explicit", **SHORT),
        T_F + 0.8,
        fault=constant_fault,
        controller=_ctc,
    )
    assert np.all(metrics(rec, fault_time=T_F)["fault_rms"] > 0.5)


# --- NN observer ---------------------------------------------------------------------


def test_nn_error_falls_during_training_and_weights_round_trip(tmp_path, monkeypatch):
    from ftc_observers.nn_observer import NNUncertaintyObserver

    snapshots, update = {}, ObserverPipeline.update

    def update_and_snapshot(self, *args, **kwargs):
        if self.learning:  # this update takes a learning step (eq. 10-11)
            self.calls = getattr(self, "calls", 0) + 1
            if self.calls in (1, 3000, 19800):
                snapshots[self.calls] = (self.nn.W.copy(), self.nn.V.copy())
        return update(self, *args, **kwargs)

    monkeypatch.setattr(ObserverPipeline, "update", update_and_snapshot)
    p = ObserverParams(method="paper", learning_duration=19.8)
    rec = simulate(p, 20.0, fault=lambda t: (0.0, 0.0, 0.0), controller=_ctc)
    # learning runs over [learning_start, learning_start + learning_duration) = [0.2, 20.0) s
    lrn, t = rec["learning"], rec["t"]
    assert not lrn[t < 0.2 - 1e-9].any() and lrn[(t > 0.2 - 1e-9) & (t < 20.0 - 1e-9)].all()
    assert not lrn[-1]
    # generalisation error of each snapshot over the whole run's data
    nn = NNUncertaintyObserver()
    keep = rec["t"][1:] >= 0.5
    data = list(
        zip(rec["y"][:-1][keep], rec["x2_hat"][:-1][keep], rec["tau"][:-1][keep], strict=False)
    )
    errors = []
    for calls in sorted(snapshots):
        nn.W, nn.V = snapshots[calls]
        out = np.array([nn.output(*x) for x in data[::10]])
        errors.append(np.sqrt(np.mean((out - rec["delta"][1:][keep][::10]) ** 2)))
    assert errors[2] < errors[1] < errors[0], errors
    assert errors[2] < 0.6 * errors[0], errors

    pipe = rec["pipeline"]
    path = tmp_path / "w.npz"
    pipe.save_weights(path)
    loaded = ObserverPipeline(ObserverParams(weights_file=str(path)))
    assert loaded.trained and not loaded.reset((0.1, 0.2, 0.3)).learning
    x = ((0.1, 0.2, 0.3), (0.4, -0.5, 0.6), (1.0, -30.0, 2.0))
    assert loaded.nn.output(*x) == pipe.nn.output(*x)
    # a loaded network takes its file's size, whatever ``hidden`` says ...
    other = ObserverPipeline(ObserverParams(weights_file=str(path), hidden=10))
    assert other.nn.hidden == pipe.nn.hidden and other.nn.output(*x) == pipe.nn.output(*x)
    # ... and a network of another size refuses the file
    with pytest.raises(ValueError, match="shape"):
        other.nn.__class__(10).load(path)


# --- diagnosis -------------------------------------------------------------------------


def test_diagnosis_rule():
    d = FaultDiagnoser(
        startup_time=0.1, calibration_time=0.2, factor=2.0, floor=0.1, persistence=5
    )
    rng = np.random.default_rng(1)
    t = 0.0
    for k in range(1, 301):  # start-up spikes are ignored, then calibration
        t = k * H
        phi = (5.0, 5.0, 5.0) if t < 0.1 else tuple(0.2 * rng.uniform(-1, 1, 3))
        status, _ = d.update(t, phi, learning=False)
        assert status == (0, 0, 0)
    assert d.phase == "armed"
    assert all(0.1 < th <= 0.5 for th in d.thresholds)  # 2 * max|φ̂| + 0.1
    for _ in range(4):  # a spike shorter than the persistence
        d.update(t := t + H, (0.0, 3.0, 0.0), False)
    d.update(t := t + H, (0.0, 0.0, 0.0), False)
    assert d.status == (0, 0, 0)
    onset = t + H
    for _ in range(5):
        status, on = d.update(t := t + H, (0.0, 3.0, -3.0), False)
    assert status == (0, 1, 1) and on[1] == on[2] == onset and math.isnan(on[0])
    assert d.update(t + H, (0.0, 0.0, 0.0), False)[0] == (0, 1, 1)  # latched


def test_no_calibration_while_learning():
    d = FaultDiagnoser(startup_time=0.0, calibration_time=0.1)
    for k in range(200):
        d.update(k * H, (9.0, 9.0, 9.0), learning=True)
    assert d.phase == "startup" and d.status == (0, 0, 0)


# --- parameters ------------------------------------------------------------------------


def test_params_yaml_and_table_agree():
    from pathlib import Path

    cfg = Path(__file__).resolve().parents[2] / "src/ftc_observers/config/observer.yaml"
    values = resolve(NODE_PARAMETERS, load_node_parameters(cfg, "ftc_observers"))
    assert params_from_values(values) == params_from_values(resolve(NODE_PARAMETERS))
    with pytest.raises(ValueError, match="scheme"):
        resolve(NODE_PARAMETERS, {"scheme": "rk4"})
