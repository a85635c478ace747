"""The controller core and the momentum residual on arms other than the PUMA preset.

On the Panda (7 joints) and the UR5 (6): the computed torque of eq. 24 with exact estimates
and no compensation is inverse dynamics, checked against pinocchio's RNEA; the cosine
reference, the joint trajectories and the reference families have the robot's joints and
limits; the momentum residual is ~0 on a fault-free simulation and recovers a torque fault.
"""

import math

import numpy as np
import pinocchio as pin
import pytest

from arm_model import dynamics as dyn
from arm_model import kernels as kn
from arm_model.robot import load_robot
from ftc_campaign import momentum
from ftc_controller import families
from ftc_controller import joint_trajectory as jt
from ftc_controller.law import (
    ControllerParams,
    FTCController,
    SafeHold,
    computed_torque,
    params_from_values,
)
from ftc_controller.trajectory import ResumeBlend, Trajectory, TrajectoryParams, reference_into

ROBOTS = ("panda", "ur5")
#: The Panda's "ready" pose (inside its joint limits: joint 4 < 0, joint 6 > 0).
PANDA_READY = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
PUMA_NAMES = ("joint_1", "joint_2", "joint_3")


def values(robot: str, **extra) -> dict:
    """Node parameter values for ``robot``: the per-joint lists whose PUMA defaults are not
    uniform, given (the others default per joint or to the URDF's)."""
    n = load_robot(robot).n
    v = {
        "robot": robot,
        "traj_amplitude": [0.2] * n,
        "traj_frequency": [0.1 * (1 + i % 3) for i in range(n)],
        "safe_kp": [200.0] * n,
        "safe_kd": [40.0] * n,
    }
    v.update(extra)
    return v


def close(a, ref, rtol=1e-10):
    a, ref = np.asarray(a, float), np.asarray(ref, float)
    assert a.shape == ref.shape
    err = float(np.linalg.norm(a - ref) / max(float(np.linalg.norm(ref)), 1e-12))
    assert err <= rtol, f"relative error {err:.3e} > {rtol:g}"


@pytest.mark.parametrize("name", ROBOTS)
def test_computed_torque_is_pinocchios_inverse_dynamics(name):
    robot = load_robot(name)
    n = robot.n
    model = pin.buildModelFromUrdf(str(robot.urdf_path))
    assert model.nv == n
    data = model.createData()
    p = params_from_values(values(name, mode="ctc", torque_limits=[1e6] * n))
    ctrl = FTCController(p)
    assert ctrl.n == n and ctrl.names == robot.joint_names
    kp, kv = np.full(n, 100.0), np.full(n, 20.0)
    rng = np.random.default_rng(7)
    for k in range(10):
        q = rng.uniform(robot.lower, robot.upper)
        qd = rng.normal(0.0, 1.0, n)
        t = 0.37 * k
        tau = np.array(ctrl.torque(t, q, (qd, rng.normal(size=n), rng.normal(size=n))))
        assert tau.shape == (n,) and len(ctrl.saturated) == n and not any(ctrl.saturated)
        q_d, qd_d, qdd_d = (np.array(x) for x in ctrl.reference)
        assert q_d.shape == (n,)
        qdd_cmd = qdd_d + kv * (qd_d - qd) + kp * (q_d - q)
        close(tau, pin.rnea(model, data, q, qd, qdd_cmd))
    # The compiled function itself, with the compensation of eq. 25, 26 on.
    m = dyn.load(name)
    ref = rng.normal(size=(3, n))
    q, qd, dh, fh = rng.normal(size=(4, n))
    out, raw, sat = np.empty(n), np.empty(n), np.zeros(n, dtype=np.bool_)
    work = np.empty((n, n)), np.empty(n), np.empty(n)
    lim = np.full(n, 1e6)
    computed_torque(out, raw, sat, *work, m, True, True, kp, kv, lim, ref, q, qd, dh, fh)
    qdd_cmd = ref[2] + kv * (ref[1] - qd) + kp * (ref[0] - q) - dh - fh
    close(out, pin.rnea(model, data, q, qd, qdd_cmd))
    assert np.array_equal(out, raw) and not sat.any()
    # Saturation to the limits, per joint.
    lim = np.abs(raw) / 2.0
    computed_torque(out, raw, sat, *work, m, True, True, kp, kv, lim, ref, q, qd, dh, fh)
    assert sat.all() and np.array_equal(np.abs(out), lim)


@pytest.mark.parametrize("name", ROBOTS)
def test_limits_default_to_the_urdf_and_lengths_are_checked(name):
    robot = load_robot(name)
    n = robot.n
    p = params_from_values(values(name))
    assert p.joints == n
    assert p.torque_limits == tuple(robot.effort_limit)
    assert p.position_min == tuple(robot.lower) and p.position_max == tuple(robot.upper)
    assert p.max_velocity == tuple(robot.velocity_limit)
    assert p.kp == (100.0,) * n and p.max_acceleration == (10.0,) * n  # uniform: repeated
    with pytest.raises(ValueError, match=rf"^kp must have {n} values \(one per joint"):
        params_from_values(values(name, kp=[100.0] * 3))
    with pytest.raises(ValueError, match=r"^traj_amplitude must be given for this robot"):
        params_from_values({"robot": name})
    with pytest.raises(ValueError, match=rf"^kp must be {n} finite numbers"):
        ControllerParams(robot=name).validate()  # the PUMA's 3-tuples
    ctrl = FTCController(p)
    z = (0.0,) * n
    with pytest.raises(ValueError, match=rf"the measurement must have {n} values"):
        ctrl.torque(0.0, (0.0,) * 3, (z, z, z))
    with pytest.raises(ValueError, match=rf"x2_hat must have {n} values"):
        ctrl.torque(0.0, z, ((0.0,) * (n + 1), z, z))
    hold = SafeHold(p)
    with pytest.raises(ValueError, match=rf"the measurement must have {n} values"):
        hold.update(0.0, (0.0,) * 3)


@pytest.mark.parametrize("name", ROBOTS)
def test_safe_hold_at_rest_is_gravity_compensation(name):
    robot = load_robot(name)
    model = pin.buildModelFromUrdf(str(robot.urdf_path))
    q = np.asarray(PANDA_READY if name == "panda" else [0.3, -1.2, 1.0, -0.5, 0.4, 0.1])
    hold = SafeHold(params_from_values(values(name, torque_limits=[1e4] * robot.n)))
    hold.update(0.0, q)
    hold.update(0.001, q)
    tau = hold.torque(q)
    assert len(tau) == robot.n and hold.velocity == (0.0,) * robot.n
    close(tau, pin.computeGeneralizedGravity(model, model.createData(), q))


def test_cosine_reference_and_blend_have_n_joints():
    n = 7
    q0, a = np.linspace(-0.3, 0.3, n), np.linspace(0.1, 0.7, n)
    f = np.linspace(0.1, 0.4, n)
    tr = Trajectory(TrajectoryParams(tuple(q0), tuple(a), tuple(f)), n)
    t = 1.3
    q, qd, qdd = (np.array(x) for x in tr.sample(t))
    w = 2 * np.pi * f
    np.testing.assert_allclose(q, q0 + a * (1 - np.cos(w * t)), rtol=1e-15)
    np.testing.assert_allclose(qd, a * w * np.sin(w * t), rtol=1e-14)
    np.testing.assert_allclose(qdd, a * w * w * np.cos(w * t), rtol=1e-14)
    out = reference_into(np.empty((3, n)), q0, a, w, t)
    assert out.tolist() == [q.tolist(), qd.tolist(), qdd.tolist()]
    with pytest.raises(ValueError, match="trajectory amplitude must be 7 finite numbers"):
        Trajectory(TrajectoryParams((0.0,) * n, (0.1,) * 3, tuple(f)), n)
    hold = np.full(n, 0.5)
    b = ResumeBlend(0.0, hold, 1.0)
    assert b.apply(0.0, tr.sample(0.0))[0] == tuple(hold)  # starts at the held position
    end = np.array(b.apply(1.0, tr.sample(1.0)))  # ends on the reference
    np.testing.assert_allclose(end, np.array(tr.sample(1.0)), rtol=0, atol=1e-15)


def test_panda_trajectory_needs_the_panda_joint_names():
    robot = load_robot("panda")
    names = robot.joint_names
    ctrl = FTCController(params_from_values(values("panda", q0=PANDA_READY)))
    target = list(PANDA_READY)
    target[0] = 0.5
    tr = jt.check(jt.move_to(names, target, 2.0), ctrl.names, ctrl.params.limits)
    assert tr.names == names
    ctrl.source.submit(tr, "move", 0.0)
    q, _, _ = ctrl.reference_at(2.0)
    assert q == pytest.approx(target)
    assert [e[0] for e in ctrl.source.events] == ["active", "done"]
    with pytest.raises(jt.Refused, match="unknown joint names"):
        jt.check(jt.move_to(PUMA_NAMES, [0.1, 0.2, 0.3], 2.0), ctrl.names, ctrl.params.limits)
    # The Panda's own limits: its joint 4 must stay below -0.0698 rad.
    bad = list(PANDA_READY)
    bad[3] = 0.0
    with pytest.raises(jt.Refused, match="panda_joint4 position 0 rad beyond its limits"):
        jt.check(jt.move_to(names, bad, 2.0), ctrl.names, ctrl.params.limits)
    # The same through the parameters: a family and a mapping in the Panda's names.
    spec = "{family: point_to_point, seed: 2, moves: 3, span: 0.2}"
    c = FTCController(params_from_values(values("panda", q0=PANDA_READY, trajectory=spec)))
    assert not c.source.builtin and len(c.reference_at(0.5)[0]) == 7
    pts = "{points: [{time_from_start: 2.0, positions: %s}]}" % target
    c = FTCController(params_from_values(values("panda", q0=PANDA_READY, trajectory=pts)))
    c.reference_at(0.0)  # takes effect at the first tick
    assert c.reference_at(2.5)[0] == pytest.approx(target)
    puma = "{joint_names: [joint_1, joint_2, joint_3], points: [{time_from_start: 1.0, "
    puma += "positions: [0.1, 0.2, 0.3]}]}"
    with pytest.raises(ValueError, match="trajectory: unknown joint names"):
        FTCController(params_from_values(values("panda", q0=PANDA_READY, trajectory=puma)))


@pytest.mark.parametrize("name", ROBOTS)
def test_families_on_the_robots_joints_within_its_limits(name):
    robot = load_robot(name)
    p = params_from_values(values(name))
    q0 = np.asarray(PANDA_READY) if name == "panda" else np.zeros(robot.n)
    for spec in (
        {"family": "point_to_point", "seed": 1, "moves": 3, "span": 0.4},
        {"family": "spline", "seed": 2, "knots": 4, "knot_time": 2.0, "span": 0.3},
    ):
        tr = families.generate(spec, q0, robot.joint_names, p.limits)
        assert tr.names == robot.joint_names and tr.positions.shape[1] == robot.n
        assert (tr.positions >= robot.lower).all() and (tr.positions <= robot.upper).all()
    spec = {"family": "cosine", "amplitude": 0.1, "frequency": 0.2}
    got = families.generate(spec, q0, robot.joint_names, p.limits)
    assert got == {"amplitude": [0.1] * robot.n, "frequency": [0.2] * robot.n}
    with pytest.raises(jt.Refused, match=f"cosine: amplitude must be given for {robot.n} joints"):
        families.generate({"family": "cosine"}, q0, robot.joint_names, p.limits)
    with pytest.raises(jt.Refused, match=f"span: 3 values for {robot.n} joints"):
        families.generate({"family": "spline", "span": [0.1] * 3}, q0, robot.joint_names,
                          p.limits)  # fmt: skip


def _simulate_panda(seconds, fault_onset=None, bias=None, tick=1e-3, substeps=4):
    """The Panda under the computed-torque law (exact estimates), integrated by RK4 on the
    model's forward dynamics with the torque held over each tick; a torque ``bias`` added
    to the commanded torque from ``fault_onset`` on.  (t, q, qd, commanded tau, q_d)."""
    robot = load_robot("panda")
    chain = robot.model
    ctrl = FTCController(params_from_values(values("panda", mode="ctc", q0=PANDA_READY)))
    q = np.asarray(PANDA_READY) + np.linspace(-0.03, 0.03, 7)  # an initial error
    qd = np.zeros(7)
    z = np.zeros(7)
    h = tick / substeps

    def f(q, qd, tau):
        return qd, kn.forward_dynamics(chain, q, qd, tau)

    out = {k: [] for k in ("t", "q", "qd", "tau", "ref")}
    for k in range(int(round(seconds / tick))):
        t = k * tick
        tau = np.array(ctrl.torque(t, q, (qd, z, z)))
        out["t"].append(t)
        out["q"].append(q.copy())
        out["qd"].append(qd.copy())
        out["tau"].append(tau)
        out["ref"].append(ctrl.reference[0])
        applied = tau + (bias if fault_onset is not None and t >= fault_onset else 0.0)
        for _ in range(substeps):
            k1 = f(q, qd, applied)
            k2 = f(q + h / 2 * k1[0], qd + h / 2 * k1[1], applied)
            k3 = f(q + h / 2 * k2[0], qd + h / 2 * k2[1], applied)
            k4 = f(q + h * k3[0], qd + h * k3[1], applied)
            q = q + h / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
            qd = qd + h / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
    return {k: np.array(v) for k, v in out.items()}


def test_panda_closed_loop_decays_critically_damped_and_momentum_sees_a_torque_fault():
    bias = np.array([0.0, 6.0, 0.0, -3.0, 0.0, 0.0, 1.0])  # N m, within the effort limits
    s = _simulate_panda(1.6, fault_onset=0.8, bias=bias)
    t = s["t"]
    # Before the fault: e'' + 20 e' + 100 e = 0 from e0 = q_d(0) - q(0) at rest.
    e = s["ref"] - s["q"]
    e0 = e[0]
    expected = np.outer((1.0 + 10.0 * t) * np.exp(-10.0 * t), e0)
    pre = t < 0.8
    assert np.abs(e[pre] - expected[pre]).max() < 0.01 * np.abs(e0).max()
    # The momentum residual on the true velocity: ~0 without a fault ...
    model = dyn.load("panda")
    r = momentum.residual(s["q"], s["qd"], s["tau"], 1e-3, gain=50.0, model=model)
    assert r.shape == (len(t), 7)
    assert np.abs(r[pre]).max() < 0.02  # N m
    # ... and the torque fault after it (first order, K_I = 50 1/s: 20 ms time constant).
    end = r[t > 1.4].mean(axis=0)
    np.testing.assert_allclose(end, bias, atol=0.05)
    k = int(np.searchsorted(t, 0.8 + 0.02))
    assert r[k, 1] == pytest.approx(6.0 * (1 - math.exp(-1)), rel=0.15)
    # The same residual mapped to accelerations and back.
    acc = momentum.torque_to_acceleration(s["q"], r, model)
    np.testing.assert_allclose(momentum.acceleration_to_torque(s["q"], acc, model), r, atol=1e-9)


def test_scenario_and_node_defaults_are_the_urdfs_for_another_robot():
    """The URDF defaults come through every reading of the table (scenario files as the
    headless run and the launch check them), and the preset keeps its own."""
    from ftc_common.parameters import JOINTS, Param, joint_default, validate_scenario
    from ftc_controller.law import NODE_PARAMETERS

    robot = load_robot("ur5")
    doc = {"ftc_controller": {"ros__parameters": values("ur5")}}
    got = validate_scenario(doc, {"ftc_controller": NODE_PARAMETERS})["ftc_controller"]
    assert got["joint_position_min"] == list(robot.lower)
    assert got["torque_limits"] == list(robot.effort_limit)
    assert got["kv"] == [20.0] * 6
    preset = validate_scenario({}, {"ftc_controller": NODE_PARAMETERS})["ftc_controller"]
    assert preset["joint_position_min"] == [-math.pi] * 3  # not the URDF's -3.14159265
    assert preset["torque_limits"] == [97.6, 186.4, 89.4]
    # A URDF value outside the parameter's range: the parameter must be given.
    p = Param("x", [1.0, 1.0, 1.0], "test", 1e-3, 1e3, length=JOINTS, units="1",
              robot_default="armature")  # fmt: skip
    with pytest.raises(ValueError, match=r"^s\.x must be given for this robot: its URDF's "):
        joint_default(p, 6, "s", "ur5")  # the UR5's armature is 0
