"""The observers on arms other than the paper's PUMA 560 joints 1-3: the Franka Panda (n = 7)
and the UR5 (n = 6).

The plant of these tests is arm_model's own forward dynamics (kernels.forward_dynamics,
CRBA and RNEA, checked against pinocchio in test_arm_model.py) integrated with 4 sub-steps
per 1 ms tick, under a computed-torque law on the true state tracking sinusoids, with no
model uncertainty and, from T_FAULT on, a constant acceleration fault on joint 7.  The
observers see the positions at the ticks and the torque held over each tick, as in the
graph; their model f = M⁻¹(u − h) is the plant's, so what they are left with is the fault
(and the discretization).
"""

import math

import numpy as np
import pytest

from arm_model import dynamics as dyn
from arm_model import kernels as kn
from ftc_common.parameters import robot_joints
from ftc_observers import diagnosis as dg
from ftc_observers import eso as es
from ftc_observers import pipeline as pipeline_module
from ftc_observers import super_twisting as st
from ftc_observers.diagnosis import FaultDiagnoser, NoiseModelDiagnoser
from ftc_observers.eso import ExtendedStateObserver
from ftc_observers.nn_observer import NNUncertaintyObserver, n_inputs
from ftc_observers.pipeline import (
    PRETRAINED_WEIGHTS,
    ObserverParams,
    ObserverPipeline,
    params_from_values,
)
from ftc_observers.super_twisting import SuperTwistingObserver

H = 1e-3
SUB = 4
T_FAULT = 3.0
DURATION = 5.0
FAULT = 5.0  # rad/s², on joint 7 (below the super-twisting gain alpha = 12)
PANDA_Q0 = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])


def _fault(t, n):
    f = np.zeros(n)
    if t >= T_FAULT:
        f[n - 1] = FAULT
    return f


def simulate(robot="panda", q0=PANDA_Q0, duration=DURATION, seed=0):
    """(t, q, qd, tau, fault) per tick of the module docstring's plant: tau[k] is applied
    over [t_k, t_k+1]."""
    model = dyn.load(robot)
    n = model.chain.mass.shape[0]
    rng = np.random.default_rng(seed)
    amp, w = rng.uniform(0.1, 0.3, n), rng.uniform(0.5, 2.0, n)
    q, qd = np.array(q0, float), 0.3 * np.ones(n)  # the observers start from x̂2 = 0
    m, hb = np.empty((n, n)), np.empty(n)
    ticks = int(round(duration / H)) + 1
    rec = {k: np.zeros((ticks, n)) for k in ("q", "qd", "tau", "fault")}
    for k in range(ticks):
        t = k * H
        rec["q"][k], rec["qd"][k] = q, qd
        q_r = q0 + amp * np.sin(w * t)
        v_r, a_r = amp * w * np.cos(w * t), -amp * w * w * np.sin(w * t)
        dyn.mass_and_bias_into(m, hb, model, q, qd)
        tau = m @ (a_r + 400.0 * (q_r - q) + 40.0 * (v_r - qd)) + hb
        rec["tau"][k] = tau
        fault = rec["fault"][k] = _fault(t, n)
        for _ in range(SUB):  # semi-implicit Euler
            qd = qd + (H / SUB) * (kn.forward_dynamics(model.chain, q, qd, tau) + fault)
            q = q + (H / SUB) * qd
    rec["t"] = np.arange(ticks) * H
    return rec


@pytest.fixture(scope="module")
def panda():
    return simulate()


def _run(pipe, rec):
    """The pipeline over the record (y_k = q_k, torque tau_{k-1}): per tick x̂2, the fault
    estimate, Δ̂ and the flags (row 0: the reset)."""
    est = pipe.reset(rec["q"][0])
    rows = [est]
    for k in range(1, len(rec["t"])):
        rows.append(pipe.update(rec["q"][k], rec["tau"][k - 1], rec["t"][k]))
    return {
        f: np.array([getattr(e, f) for e in rows])
        for f in ("x2_hat", "fault_hat", "delta_hat", "status", "learning")
    }


PAPER = dict(
    robot="panda",
    method="paper",
    learning_start=0.2,
    learning_duration=2.0,
    diag_startup_time=0.5,
    diag_calibration_time=0.5,
)


def test_paper_pipeline_on_the_panda_converges_learns_and_isolates_joint_7(panda, tmp_path):
    pipe = ObserverPipeline(ObserverParams(**PAPER))
    assert pipe.n == 7 and pipe.sto.state.shape == (st.state_size(7),) == (35,)
    assert pipe.nn.V.shape == (20, n_inputs(7)) == (20, 22) and pipe.nn.W.shape == (7, 21)
    out = _run(pipe, panda)
    t = panda["t"]
    err = np.abs(out["x2_hat"] - panda["qd"])
    assert err[0].max() > 0.25  # starts 0.3 rad/s off
    # measured max |x̂2 - q̇|: 3.4e-4 rad/s over [0.5, 3) s and from 3.05 s on, 1.9e-3 in
    # the 50 ms after the fault's step
    assert err[(t >= 0.5) & (t < T_FAULT)].max() < 1e-3
    assert err[t >= T_FAULT + 0.05].max() < 1e-3
    assert err[t >= T_FAULT].max() < 5e-3
    # the NN learnt in the run (from W = 0) over [0.2, 2.2) s; no model uncertainty here, so
    # Δ̂ stays small (measured |Δ̂| <= 0.41 while learning, 0.033 rad/s² once frozen)
    lrn = out["learning"]
    assert lrn[(t > 0.2 + 1e-9) & (t < 2.2 - 1e-9)].all() and not lrn[t > 2.2 + 1e-9].any()
    assert np.abs(pipe.nn.W).max() > 0.0
    assert np.abs(out["delta_hat"][t >= 2.3]).max() < 0.1
    # the fault estimate follows the fault on joint 7 and stays near 0 elsewhere (measured
    # errors: 0.025 rad/s² before the fault, 0.022 on joint 7 and 0.038 elsewhere after it)
    fh = out["fault_hat"]
    before, after = (t >= 2.3) & (t < T_FAULT), t >= T_FAULT + 0.05
    assert np.abs(fh[before]).max() < 0.1
    assert np.abs(fh[after, 6] - FAULT).max() < 0.1 and np.abs(fh[after, :6]).max() < 0.15
    # and the calibrated diagnosis flags joint 7 alone
    assert out["status"][-1].tolist() == [0] * 6 + [1]
    onset = pipe.estimate().detection_time[6]
    assert T_FAULT <= onset < T_FAULT + 0.05

    # weights made for the panda load into a panda pipeline, not into an arm of another n
    path = tmp_path / "panda.npz"
    pipe.save_weights(path)
    again = ObserverPipeline(ObserverParams(robot="panda", method="paper", weights_file=str(path)))
    assert again.trained and np.array_equal(again.nn.W, pipe.nn.W)
    with pytest.raises(ValueError, match=r"made for robot panda \(7 joints\).*ur5 \(6 joints\)"):
        ObserverPipeline(ObserverParams(robot="ur5", method="paper", weights_file=str(path)))
    with pytest.raises(ValueError, match=r"made for robot puma560_3dof \(3 joints\)"):
        ObserverPipeline(ObserverParams(**PAPER, weights_file=str(PRETRAINED_WEIGHTS)))
    with pytest.raises(ValueError, match=r"made for robot panda"):
        NNUncertaintyObserver(hidden=20).load(path)  # the PUMA preset's network


ROBUST = dict(
    robot="panda",
    method="robust",
    nn_pretrained=False,
    learning_duration=0.0,
    diag_model_bound=(1.0,) * 7,
    diag_torque_bound=(100.0,) * 7,
)


def test_extended_state_observer_on_the_panda_follows_the_fault(panda):
    # the robust pipeline: ESO at its full bandwidth (noise-free sensor), Δ̂ = 0 (W = 0)
    pipe = ObserverPipeline(ObserverParams(**ROBUST))
    assert pipe.eso.gains.shape == (7, 4) and pipe.rdiag.state.shape == (dg.noise_model_size(7),)
    out = _run(pipe, panda)
    t = panda["t"]
    err = np.abs(out["x2_hat"] - panda["qd"])
    # measured max |x̂2 - q̇|: 1.1e-4 rad/s from 0.5 s on but for 3.6e-3 in the 50 ms after
    # the fault's step
    assert err[0].max() > 0.25
    assert err[(t >= 0.5) & (t < T_FAULT)].max() < 5e-4
    assert err[t >= T_FAULT + 0.05].max() < 5e-4
    assert err[t >= T_FAULT].max() < 1e-2
    assert not out["delta_hat"].any()
    # measured |d̂ - φ|: 0.011 rad/s² before the fault, 0.005 on joint 7 and 0.009 elsewhere
    # after it
    fh = out["fault_hat"]
    before, after = (t >= 0.5) & (t < T_FAULT), t >= T_FAULT + 0.05
    assert np.abs(fh[before]).max() < 0.05
    assert np.abs(fh[after, 6] - FAULT).max() < 0.05 and np.abs(fh[after, :6]).max() < 0.05
    assert out["status"][-1].tolist() == [0] * 6 + [1]
    assert T_FAULT <= pipe.estimate().detection_time[6] < T_FAULT + 0.01

    # the observer alone gives the pipeline's d̂ (Δ̂ = 0): the same compiled step
    obs = ExtendedStateObserver(pipe.eso_bandwidths, H, pipe.params.eso_order, "panda")
    obs.reset(panda["q"][0])
    for k in range(1, len(t)):
        x1, x2, d = obs.step(panda["q"][k], panda["tau"][k - 1], np.zeros(7), H)
    assert len(d) == 7 and abs(d[6] - FAULT) < 0.05 and x2 == pipe.estimate().x2_hat


def test_ur5_parts_take_six_joints_and_refuse_other_lengths():
    n = robot_joints("ur5")
    assert n == 6
    pipe = ObserverPipeline(ObserverParams(robot="ur5", method="paper"))
    rec = simulate("ur5", q0=np.array([0.0, -1.2, 1.2, -1.5, -1.5, 0.0]), duration=0.3)
    out = _run(pipe, rec)
    assert out["x2_hat"].shape == out["fault_hat"].shape == (len(rec["t"]), 6)
    assert np.abs(out["x2_hat"][-1] - rec["qd"][-1]).max() < 2e-3
    est = pipe.estimate()
    fields = ("thresholds", "torque_fault_hat", "actuator_status", "actuator_detection_time")
    assert all(len(getattr(est, f)) == 6 for f in fields)
    for bad in (np.zeros(3), np.zeros(7)):
        with pytest.raises(ValueError, match="y must have 6 values"):
            pipe.update(bad, np.zeros(6), 1.0)
    with pytest.raises(ValueError, match="u_prev must have 6 values"):
        pipe.update(np.zeros(6), np.zeros(3), 1.0)
    with pytest.raises(ValueError, match="y0 must have 6 values"):
        pipe.reset(np.zeros(3))
    # the parts on their own
    sto = SuperTwistingObserver(model="ur5")
    assert (
        sto.state.shape == (30,)
        and len(sto.step(np.zeros(6), np.zeros(6), np.zeros(6), H)[1]) == 6
    )
    with pytest.raises(ValueError, match="y_new must have 6"):
        sto.step(np.zeros(3), np.zeros(6), np.zeros(6), H)
    with pytest.raises(ValueError, match="bandwidths must have 6 values"):
        ExtendedStateObserver((100.0,) * 3, H, 1, "ur5")
    assert es.state_size(6) == 30
    fd = FaultDiagnoser(joints=6)
    assert fd.state.shape == (dg.calibrated_size(6),) == (45,)
    assert fd.update(0.1, np.zeros(6), False)[0] == (0,) * 6
    with pytest.raises(ValueError, match="phi_hat must have 6"):
        fd.update(0.2, np.zeros(3), False)
    nd = NoiseModelDiagnoser((0.1,) * 6, (0.01,) * 6, H, (1.0,) * 6, (2.0,) * 6)
    assert nd.update(1.0, np.zeros(6), np.eye(6))[0] == (0,) * 6
    with pytest.raises(ValueError, match="torque_bound must have 6"):
        NoiseModelDiagnoser((0.1,) * 6, (0.01,) * 6, H, (1.0,) * 6, (2.0,) * 3)
    with pytest.raises(ValueError, match="mass must be 6 x 6"):
        nd.update(1.1, np.zeros(6), np.eye(3))


def test_per_joint_parameters_follow_the_robot(monkeypatch, tmp_path):
    # a uniform default is repeated for the arm, a non-uniform PUMA default must be given
    pipe = ObserverPipeline(ObserverParams(robot="ur5", method="paper"))
    assert pipe.nn.k == (3.0,) * 6
    with pytest.raises(ValueError, match=r"ftc_observers.nn_k must have 6 values"):
        ObserverPipeline(ObserverParams(robot="ur5", method="paper", nn_k=(3.0,) * 7))
    with pytest.raises(ValueError, match="diag_model_bound must be given for this robot"):
        ObserverPipeline(ObserverParams(**{**ROBUST, "diag_model_bound": (0.75, 0.5, 0.9)}))
    with pytest.raises(ValueError, match=r"diag_model_bound must have 7 values"):
        params_from_values({"robot": "panda", "diag_model_bound": [1.0] * 3})
    # the robust method loads the arm's packaged weights; an arm without them is refused
    # with the command that makes them
    ObserverPipeline(ObserverParams(robot="panda", diag_model_bound=(1.0,) * 7,
                                    diag_torque_bound=(1.0,) * 7))  # fmt: skip
    with monkeypatch.context() as m:
        m.setattr(pipeline_module, "WEIGHTS_DIR", tmp_path)
        with pytest.raises(ValueError, match=r"robot panda: no pretrained NN weights.*"
                           r"fit_diagnosis --robot panda"):  # fmt: skip
            ObserverPipeline(ObserverParams(robot="panda", diag_model_bound=(1.0,) * 7,
                                            diag_torque_bound=(1.0,) * 7))  # fmt: skip
    # the encoder preset is the PUMA 560's
    with pytest.raises(ValueError, match="sensor_preset puma560_encoder has 3 joints"):
        ObserverPipeline(ObserverParams(**ROBUST, sensor_preset="puma560_encoder"))
    assert not math.isnan(ObserverPipeline(ObserverParams(**ROBUST)).eso_bandwidths[6])
