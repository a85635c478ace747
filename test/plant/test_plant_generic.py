"""The plant core on arms other than the PUMA preset: Panda (7 joints) and UR5 (6).

One tick of the compiled RK4 against an RK4 written here on ``arm_model.forward_dynamics``,
the measurement, the torque limits, the divergence check and the refusals, per joint of n;
the MuJoCo plant on the Panda's URDF against the built-in plant."""

import math

import numpy as np
import pytest

from arm_model import forward_dynamics, load_robot
from ftc_analysis import closed_loop
from puma_sim.plant import PlantParams, PumaPlant, params_from_values, uncertainty_acceleration

PANDA_READY = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
ROBOTS = ("panda", "ur5")


def plant_of(name, **values):
    """A plant of robot ``name`` with the URDF's effort limits and a moving start state."""
    r = load_robot(name)
    n = r.n
    base = {
        "robot": name,
        "torque_limits": r.effort_limit.tolist(),
        "q0": (0.3 * np.sin(np.arange(n) + 1.0)).tolist(),
        "qd0": (0.5 * np.cos(np.arange(n))).tolist(),
    }
    base.update(values)
    return PumaPlant(params_from_values(base)), r


def reference_tick(r, q, qd, tau, fault, scale, h, substeps):
    """RK4 as in a textbook on arm_model.forward_dynamics plus the sidecar's uncertainty."""
    u = r.uncertainty

    def f(q, v):
        unc = scale * (u.viscous * v + u.amplitude * np.sin(u.frequency * q))
        return v, forward_dynamics(r.model, q, v, tau - unc) + fault

    q, v = np.array(q, dtype=float), np.array(qd, dtype=float)
    for _ in range(substeps):
        k1q, k1v = f(q, v)
        k2q, k2v = f(q + 0.5 * h * k1q, v + 0.5 * h * k1v)
        k3q, k3v = f(q + 0.5 * h * k2q, v + 0.5 * h * k2v)
        k4q, k4v = f(q + h * k3q, v + h * k3v)
        q = q + h / 6.0 * (k1q + 2.0 * k2q + 2.0 * k3q + k4q)
        v = v + h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v)
    return q, v


@pytest.mark.parametrize("name", ROBOTS)
def test_one_tick_is_rk4_of_forward_dynamics_with_the_uncertainty(name):
    plant, r = plant_of(name)
    n = r.n
    assert plant.n == n and len(plant.q) == n and len(plant.qd) == n
    q0, qd0 = np.array(plant.q), np.array(plant.qd)
    tau = 0.05 * r.effort_limit * np.cos(np.arange(n))
    fault = np.linspace(-2.0, 3.0, n)
    plant.step(tuple(tau), tuple(fault))
    q, qd = reference_tick(r, q0, qd0, tau, fault, 1.0, 1e-4, 10)
    assert np.max(np.abs(np.array(plant.q) - q)) < 1e-12
    assert np.max(np.abs(np.array(plant.qd) - qd)) < 1e-12
    # the tick moved the arm well beyond that tolerance, and the uncertainty mattered
    assert np.max(np.abs(np.array(plant.qd) - qd0)) > 1e-3
    q_nom, qd_nom = reference_tick(r, q0, qd0, tau, fault, 0.0, 1e-4, 10)
    assert np.max(np.abs(np.array(plant.qd) - qd_nom)) > 1e-6
    assert not plant.diverged and plant.saturated == (False,) * n


@pytest.mark.parametrize("name", ROBOTS)
def test_acceleration_and_true_uncertainty_are_eq_3_of_the_robot(name):
    plant, r = plant_of(name)
    n = r.n
    q, qd = np.array(plant.q), np.array(plant.qd)
    tau, fault = np.linspace(-5.0, 5.0, n), np.linspace(1.0, -1.0, n)
    u = r.uncertainty
    unc = u.viscous * qd + u.amplitude * np.sin(u.frequency * q)
    want = forward_dynamics(r.model, q, qd, tau - unc) + fault
    np.testing.assert_allclose(plant.acceleration(q, qd, tau, fault), want, rtol=0, atol=1e-11)
    nominal = forward_dynamics(r.model, q, qd, tau)
    delta = uncertainty_acceleration(q, qd, 1.0, plant.model)
    np.testing.assert_allclose(nominal + delta + fault, want, rtol=0, atol=1e-11)
    out = closed_loop.true_uncertainty(np.empty(n), plant.model, q, qd, 1.0, *plant._work)
    assert out.shape == (n,) and np.array_equal(out, delta)


@pytest.mark.parametrize("name", ROBOTS)
def test_measurement_noise_and_quantization_per_joint(name):
    n = load_robot(name).n
    res = 2 * math.pi / 4096
    plant, _ = plant_of(name, quantization=res)
    y = np.array(plant.measure())
    assert y.shape == (n,)
    np.testing.assert_allclose(y / res, np.round(y / res), atol=1e-9)
    assert 0.0 < np.abs(y - plant.q).max() <= res / 2
    # encoders behind per-joint gears: joint i quantized to 2 pi / (counts N_i)
    gears = [10.0 * (i + 1) for i in range(n)]
    enc, _ = plant_of(name, encoder_counts_per_rev=1000.0, encoder_gear_ratio=gears)
    r = np.array([2 * math.pi / (1000.0 * g) for g in gears])
    assert enc.resolution == tuple(r)
    y = np.array(enc.measure())
    np.testing.assert_allclose(y / r, np.round(y / r), atol=1e-9)
    noisy, _ = plant_of(name, noise_std=1e-3, noise_seed=3)
    draws = np.array([noisy.measure() for _ in range(2000)]) - noisy.q
    assert draws.shape == (2000, n)
    assert np.all(np.abs(draws.std(axis=0) - 1e-3) < 1e-4)
    assert noisy.noise_draws(4).shape == (4, n)


@pytest.mark.parametrize("name", ROBOTS)
def test_torque_saturates_at_the_urdf_effort_limits(name):
    plant, r = plant_of(name)
    n, e = r.n, r.effort_limit
    sign = np.where(np.arange(n) % 2 == 0, 1.0, -1.0)
    tau = 3.0 * e * sign
    tau[-1] = 0.5 * e[-1]  # the last joint within its limit
    plant.step(tuple(tau))
    want = e * sign
    want[-1] = 0.5 * e[-1]
    assert plant.applied_torque == tuple(want)
    assert plant.saturated == (True,) * (n - 1) + (False,)
    assert plant.saturate(tuple(tau)) == (tuple(want), plant.saturated)


@pytest.mark.parametrize("name", ROBOTS)
def test_divergence_on_the_last_joint_holds_the_state(name):
    plant, r = plant_of(name, max_speed=5.0)
    fault = np.zeros(r.n)
    fault[-1] = 1e4  # only the last joint runs away
    start = None
    for _ in range(10):
        if not plant.diverged:
            start = plant.q + plant.qd
        plant.step(np.zeros(r.n), fault)
    assert plant.diverged
    assert plant.q + plant.qd == start  # the last state before the diverged step
    assert max(map(abs, plant.qd)) <= 5.0


def test_wrong_lengths_are_refused_with_the_parameter_named():
    r = load_robot("panda")
    limits = r.effort_limit.tolist()
    with pytest.raises(ValueError, match=r"q0 must have 7 values \(one per joint of the robot\)"):
        params_from_values({"robot": "panda", "torque_limits": limits, "q0": [0.0, 0.0, 0.0]})
    with pytest.raises(ValueError, match="torque_limits must be given for this robot"):
        params_from_values({"robot": "panda"})
    defaults = dict(
        torque_limits=tuple(limits),
        q0=(0.0,) * 7,
        qd0=(0.0,) * 7,
        encoder_gear_ratio=(1.0,) * 7,
        mujoco_armature=(0.0,) * 7,
        mujoco_damping=(0.0,) * 7,
        mujoco_frictionloss=(0.0,) * 7,
    )
    PumaPlant(PlantParams(robot="panda", **defaults))  # the right lengths pass
    with pytest.raises(
        ValueError, match=r"q0 must be 7 finite numbers \(one per joint of panda\)"
    ):
        PumaPlant(PlantParams(robot="panda", **dict(defaults, q0=(0.0, 0.0, 0.0))))
    with pytest.raises(ValueError, match="mujoco_damping must be 7 finite numbers"):
        PumaPlant(PlantParams(robot="panda", **dict(defaults, mujoco_damping=(0.0,) * 3)))
    with pytest.raises(ValueError, match="sensor_preset puma560_encoder has 3 joints"):
        PumaPlant(PlantParams(robot="panda", sensor_preset="puma560_encoder", **defaults))
    with pytest.raises(ValueError, match="robot 'no_such_arm'"):
        PumaPlant(PlantParams(robot="no_such_arm"))
    plant = PumaPlant(PlantParams(robot="panda", **defaults))
    with pytest.raises(ValueError, match="tau must have 7 values"):
        plant.step((0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="fault must have 7 values"):
        plant.step((0.0,) * 7, (0.0, 0.0, 0.0))
    assert plant.k == 0


def test_mujoco_plant_on_the_panda_urdf_agrees_with_the_builtin_plant():
    from puma_sim import mujoco_plant as mp

    plant, r = plant_of("panda", plant="mujoco", q0=PANDA_READY, qd0=[0.0] * 7)
    e = plant.engine
    assert e.n == 7 and e.model.nv == 7 and e.robot.urdf_path == r.urdf_path
    plant.step(tuple(np.zeros(7)))
    assert len(plant.q) == 7 and plant.k == 1
    # Every extra term off, the uncertainty off: measured 4.4e-16 rad, 1.9e-15 rad/s.
    eq, ev = mp.builtin_difference(0.2, robot="panda", q0=PANDA_READY)
    assert eq < 1e-12 and ev < 1e-12
    # With the uncertainty (its position term held per substep in MuJoCo): measured
    # 2.2e-10 rad, 8.8e-9 rad/s.
    eq, ev = mp.builtin_difference(0.2, 1.0, robot="panda", q0=PANDA_READY)
    assert 1e-12 < ev and eq < 1e-8 and ev < 1e-7
