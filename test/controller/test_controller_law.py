"""The controller core: reference, eq. 24-26 in each mode on short closed loops, safe hold."""

import math
from types import SimpleNamespace

import numpy as np
import pytest

from ftc_common.parameters import resolve
from ftc_controller.law import (
    NODE_PARAMETERS,
    ControllerParams,
    FTCController,
    SafeHold,
    params_from_values,
    unpack_estimate,
)
from ftc_controller.trajectory import ResumeBlend, Trajectory, TrajectoryParams
from puma560_model import akb_model as akb
from puma_sim.plant import PlantParams, PumaPlant, uncertainty_acceleration

TICK = 1e-3
ZERO = (0.0, 0.0, 0.0)


def closed_loop(mode, seconds, plant_params, fault=ZERO, fault_hat=None, traj=None):
    """Run plant + law with perfect estimates; return t and the tracking error q_d - q (N x 3).

    Perfect estimates: x2_hat = the plant's true velocity, Delta_hat = the true Delta of
    eq. 3, phi_hat = ``fault_hat`` (default: the true fault).
    """
    plant = PumaPlant(plant_params)
    ctrl = FTCController(ControllerParams(mode=mode, trajectory=traj or TrajectoryParams()))
    fh = fault if fault_hat is None else fault_hat
    ts, errs = [], []
    for k in range(int(round(seconds / TICK))):
        t = k * TICK
        delta = tuple(uncertainty_acceleration(plant.q, plant.qd, plant.params.uncertainty_scale))
        tau = ctrl.torque(t, plant.q, (plant.qd, delta, fh))
        ts.append(t)
        errs.append([ctrl.reference[0][i] - plant.q[i] for i in range(3)])
        plant.step(tau, fault)
    return np.array(ts), np.array(errs)


@pytest.mark.parametrize(
    "mode,scale,fault",
    [
        ("ctc", 0.0, ZERO),  # nominal plant: tau0 alone is exact
        ("ctc_nn", 1.0, ZERO),  # eq. 27 uncertainty, compensated by tau_u
        ("ftc", 1.0, (0.0, 6.0, 4.0)),  # uncertainty and a fault, compensated by tau_u + tau_f
    ],
)
def test_perfect_estimates_give_critically_damped_exponential_decay(mode, scale, fault):
    e0 = np.array([0.05, -0.04, 0.03])
    plant = PlantParams(uncertainty_scale=scale, q0=tuple(-e0))  # reference starts at 0
    t, e = closed_loop(mode, 1.2, plant, fault=fault)
    # K_P = 100, K_V = 20: e'' + 20 e' + 100 e = 0, e(t) = e0 (1 + 10 t) exp(-10 t) from rest.
    wn = 10.0
    expected = np.outer((1.0 + wn * t) * np.exp(-wn * t), e0)
    assert np.abs(e - expected).max() < 0.01 * np.abs(e0).max()
    late = t > 1.0
    assert np.abs(e[late]).max() < 1e-3 * np.abs(e0).max()


def test_uncompensated_uncertainty_leaves_an_error_that_ctc_nn_removes():
    plant = PlantParams(uncertainty_scale=1.0)
    _, e_ctc = closed_loop("ctc", 2.0, plant)
    _, e_nn = closed_loop("ctc_nn", 2.0, plant)
    late = slice(1000, None)
    assert np.sqrt((e_ctc[late] ** 2).mean()) > 100 * np.sqrt((e_nn[late] ** 2).mean())


def test_fault_compensation_removes_a_constant_faults_steady_state_error():
    phi = (0.0, 6.0, 4.0)
    hold = TrajectoryParams(amplitude=ZERO)  # constant reference: a true steady state
    plant = PlantParams(uncertainty_scale=1.0)
    _, e_nn = closed_loop("ctc_nn", 2.0, plant, fault=phi, traj=hold)
    _, e_ftc = closed_loop("ftc", 2.0, plant, fault=phi, traj=hold)
    # Without tau_f the fault acts like a constant acceleration: e_ss = -phi / K_P.
    np.testing.assert_allclose(e_nn[-1], [0.0, -0.06, -0.04], atol=2e-3)
    assert np.abs(e_ftc[-1]).max() < 1e-6
    # And on the moving reference, tau_f keeps the error at the fault-free level.
    _, e_move = closed_loop("ftc", 2.0, plant, fault=phi)
    _, e_free = closed_loop("ftc", 2.0, plant)
    # (what remains is the zero-order hold of the 1 ms tick, ~1e-5 rad, fault or not)
    assert np.abs(e_move[1000:]).max() < 1e-4
    assert np.abs(e_move[1000:] - e_free[1000:]).max() < 1e-3 * 0.06


def test_wrong_fault_estimate_leaves_the_difference():
    phi = (0.0, 6.0, 4.0)
    hold = TrajectoryParams(amplitude=ZERO)
    _, e = closed_loop("ftc", 2.0, PlantParams(), fault=phi, fault_hat=(0.0, 3.0, 0.0), traj=hold)
    np.testing.assert_allclose(e[-1], [0.0, -0.03, -0.04], atol=2e-3)


def test_law_is_eq_24_to_26():
    ctrl = FTCController(
        ControllerParams(mode="ftc", trajectory=TrajectoryParams(q0=(0.1, 0.2, 0.3)))
    )
    t = 1.3
    y = tuple(
        q + d for q, d in zip(ctrl.trajectory.sample(t)[0], (0.02, -0.03, 0.01), strict=False)
    )
    x2, dh, fh = (0.2, -0.1, 0.4), (0.5, -0.3, 0.2), (0.0, 6.0, 4.0 * math.sin(1.3))
    tau = np.array(ctrl.torque(t, y, (x2, dh, fh)))
    qd, vd, ad = (np.array(v) for v in ctrl.trajectory.sample(t))
    M = akb.inertia_matrix(y)
    H = akb.velocity_torque(y, x2) + akb.gravity_torque(y)
    tau0 = M @ (ad + 20.0 * (vd - np.array(x2)) + 100.0 * (qd - np.array(y))) + H
    np.testing.assert_allclose(tau, tau0 - M @ np.array(dh) - M @ np.array(fh), rtol=1e-12)
    assert not any(ctrl.saturated)
    for mode, expected in (("ctc", tau0), ("ctc_nn", tau0 - M @ np.array(dh))):
        c = FTCController(
            ControllerParams(mode=mode, trajectory=TrajectoryParams(q0=(0.1, 0.2, 0.3)))
        )
        np.testing.assert_allclose(c.torque(t, y, (x2, dh, fh)), expected, rtol=1e-12)


def test_estimate_objects_and_tuples_are_the_same():
    est = SimpleNamespace(
        x1_hat=(0, 0, 0),
        x2_hat=(0.1, 0.2, 0.3),
        delta_hat=(1.0, 2.0, 3.0),
        fault_hat=(0.0, 6.0, 0.0),
        status="ok",
    )
    assert unpack_estimate(est) == ((0.1, 0.2, 0.3), (1.0, 2.0, 3.0), (0.0, 6.0, 0.0))
    a, b = FTCController(), FTCController()
    y = (0.01, -0.02, 0.03)
    assert a.torque(0.5, y, est) == b.torque(0.5, y, unpack_estimate(est))


def test_torque_limits_are_respected_and_reported():
    ctrl = FTCController()
    tau = ctrl.torque(0.0, (-2.0, -2.0, 0.0), (ZERO, ZERO, ZERO))  # a 2 rad error
    assert tau[0] == 97.6 and tau[1] == 186.4
    assert ctrl.saturated[:2] == (True, True) and ctrl.raw_torque[0] > 97.6
    assert ctrl.saturation_counts[:2] == [1, 1]
    limits = (97.6, 186.4, 89.4)
    assert all(abs(x) <= lim for x, lim in zip(tau, limits, strict=False))


def test_reference_starts_at_rest_at_q0_and_repeats_every_10_s():
    traj = Trajectory(TrajectoryParams(q0=(0.1, -0.2, 0.3)))
    q, qd, qdd = traj.sample(0.0)
    assert q == pytest.approx((0.1, -0.2, 0.3)) and qd == pytest.approx(ZERO)
    for t in (1.0, 3.7, 8.2):
        np.testing.assert_allclose(traj.sample(t + 10.0), traj.sample(t), atol=1e-12)
    # derivatives are those of q_d (central differences)
    h, t = 1e-5, 2.3
    qp, qm = (np.array(traj.sample(t + s)[0]) for s in (h, -h))
    vp, vm = (np.array(traj.sample(t + s)[1]) for s in (h, -h))
    np.testing.assert_allclose((qp - qm) / (2 * h), traj.sample(t)[1], atol=1e-7)
    np.testing.assert_allclose((vp - vm) / (2 * h), traj.sample(t)[2], atol=1e-7)
    # every joint moves
    qs = np.array([traj.sample(t)[0] for t in np.arange(0.0, 10.0, 0.01)])
    assert (np.ptp(qs, axis=0) > 0.5).all()


def test_resume_blend_starts_at_hold_and_ends_on_reference():
    traj = Trajectory()
    blend = ResumeBlend(2.0, (0.3, 0.1, -0.1), 1.0)
    q, qd, _ = blend.apply(2.0, traj.sample(2.0))
    assert q == pytest.approx((0.3, 0.1, -0.1)) and qd == pytest.approx(ZERO)
    np.testing.assert_allclose(blend.apply(3.0, traj.sample(3.0)), traj.sample(3.0), atol=1e-12)
    assert not blend.done(2.5) and blend.done(3.0)
    h, t = 1e-6, 2.4
    dq = (
        np.array(blend.apply(t + h, traj.sample(t + h))[0])
        - np.array(blend.apply(t - h, traj.sample(t - h))[0])
    ) / (2 * h)
    np.testing.assert_allclose(dq, blend.apply(t, traj.sample(t))[1], atol=1e-6)


def test_safe_hold_brakes_and_holds_without_estimates():
    plant = PumaPlant(PlantParams(q0=(0.2, 0.3, -0.2), qd0=(0.5, -0.4, 0.6)))
    hold = SafeHold(ControllerParams())
    hold.update(0.0, plant.measure())
    plant.step(tuple(akb.gravity_torque(plant.q)))
    hold.update(TICK, plant.measure())
    y_engage = plant.measure()
    hold.engage(y_engage)
    for k in range(2, 3000):
        tau = hold.torque(plant.measure())
        plant.step(tau)
        hold.update(k * TICK, plant.measure())
    assert max(map(abs, plant.qd)) < 1e-3  # at rest
    # close to where it engaged: the offset is friction/backlash of eq. 27 over the PD stiffness
    assert np.abs(np.array(plant.q) - np.array(y_engage)).max() < 0.05
    assert np.abs(np.array(hold.velocity) - np.array(plant.qd)).max() < 1e-3


def test_node_parameter_defaults_are_the_core_defaults():
    assert params_from_values(resolve(NODE_PARAMETERS)) == ControllerParams()
    with pytest.raises(ValueError, match="mode"):
        resolve(NODE_PARAMETERS, {"mode": "pid"})
    with pytest.raises(ValueError, match="kp"):
        FTCController(ControllerParams(kp=(1.0, -1.0, 1.0)))
