"""fault_injector core on arms other than the paper's PUMA preset: panda (7 joints), ur5 (6).

Every fault shape on joint 1 and on the last joint; the torque-space faults checked against
an independent inertia matrix (pinocchio's CRBA on the same URDF); joint indices and list
lengths beyond the robot's joints refused naming the parameter.
"""

import math

import numpy as np
import pytest

from arm_model.robot import load_robot
from fault_injector.faults import (
    FaultSpec,
    check_field,
    min_inertia_eigenvalue,
    paper_fault,
)
from fault_injector.injector import (
    FAULT_PARAMETERS,
    NODE_PARAMETERS,
    FaultInjector,
    spec_from_values,
)
from ftc_common.parameters import resolve

ROBOTS = ("panda", "ur5")
T, ONSET = 1.7, 1.0


def _state(robot):
    """A joint position inside the limits, a velocity and a torque, one value per joint."""
    r = load_robot(robot)
    rng = np.random.default_rng(3)
    lo = np.where(np.isfinite(r.lower), r.lower, -math.pi)
    hi = np.where(np.isfinite(r.upper), r.upper, math.pi)
    q = lo + (hi - lo) * rng.uniform(0.2, 0.8, r.n)
    qd = rng.uniform(-0.5, 0.5, r.n)
    tau = rng.uniform(-2.0, 2.0, r.n) * r.effort_limit  # some beyond the limits
    return r, q, qd, tau


def _pinocchio_mass(r, q):
    """M(q) of ``r``'s URDF by pinocchio (CRBA fills the upper triangle), plus armature."""
    pinocchio = pytest.importorskip("pinocchio")
    model = pinocchio.buildModelFromUrdf(str(r.urdf_path))
    assert model.nq == r.n and list(model.names)[1:] == list(r.joint_names)
    m = pinocchio.crba(model, model.createData(), np.asarray(q, dtype=float))
    m = np.triu(m) + np.triu(m, 1).T
    return m + np.diag(r.armature)


def _spec(n, shape, joint, **kw):
    fields = dict(
        shape=shape,
        joints=(joint,),
        magnitude=tuple(0.5 + 0.25 * i for i in range(n)),
        frequency=tuple(0.2 * (i + 1) for i in range(n)),
        phase=tuple(0.1 * i for i in range(n)),
        evolution_rate=(1.0,) * n,
        onset=ONSET,
    )
    fields.update(kw)
    return FaultSpec(**fields)


@pytest.mark.parametrize("robot", ROBOTS)
@pytest.mark.parametrize("where", ["first", "last"])
@pytest.mark.parametrize(
    "shape", ["constant", "sinusoid", "paper", "torque_bias", "loss_of_effectiveness"]
)
def test_every_shape_on_joint_1_and_the_last_joint(robot, where, shape):
    r, q, qd, tau = _state(robot)
    n = r.n
    j = 1 if where == "first" else n
    spec = _spec(n, shape, j)
    if shape == "loss_of_effectiveness":
        spec = _spec(n, shape, j, magnitude=(0.4,) * n)
    inj = FaultInjector(r.effort_limit, 1e12, robot)
    assert inj.n == n
    inj.arm(spec, now=0.0)
    assert inj.acceleration(0.5, q, qd, tau) == (0.0,) * n  # armed, before the onset
    got = inj.acceleration(T, q, qd, tau)
    assert isinstance(got, tuple) and len(got) == n
    assert all(math.isfinite(x) for x in got)
    # the injector's per-tick path and the compiled loop's kernel: the same floats
    assert got == spec.acceleration(T, ONSET, q, tau, r.effort_limit, robot)
    a = spec.magnitude[j - 1]
    e = np.zeros(n)
    if shape == "constant":
        e[j - 1] = a
        assert got == tuple(e)
    elif shape == "sinusoid":
        e[j - 1] = a * math.sin(2.0 * math.pi * spec.frequency[j - 1] * T + spec.phase[j - 1])
        np.testing.assert_allclose(got, e, rtol=1e-14, atol=0.0)
    elif shape == "paper":
        # The paper's phi has nothing on joint 1 and, on these arms, nothing on joint n.
        assert got == (0.0,) * n
    else:
        m = _pinocchio_mass(r, q)
        if shape == "torque_bias":
            e[j - 1] = a
        else:
            sat = np.clip(tau[j - 1], -r.effort_limit[j - 1], r.effort_limit[j - 1])
            e[j - 1] = -0.4 * sat
        expected = np.linalg.solve(m, e)
        np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-9 * np.abs(expected).max())
        # M(q)^-1 couples the joints: others than the faulty one feel it
        others = np.delete(np.abs(got), j - 1)
        assert others.max() > 1e-6 * abs(got[j - 1])


@pytest.mark.parametrize("robot", ROBOTS)
def test_paper_fault_on_any_arm_is_the_papers_values_on_joints_2_and_3(robot):
    r, q, qd, tau = _state(robot)
    inj = FaultInjector(r.effort_limit, 1000.0, robot)
    inj.arm(spec_from_values({"fault.shape": "paper", "fault.onset": ONSET}, r.n), now=0.0)
    got = inj.acceleration(T, q, qd, tau)
    assert got == (0.0, 6.0, 4.0 * math.sin(T)) + (0.0,) * (r.n - 3)
    assert got == paper_fault(T, r.n)


def test_torque_bias_on_panda_is_the_inverse_inertia_applied_to_the_torque():
    r, q, qd, tau = _state("panda")
    assert not r.armature.any()  # panda's URDF and sidecar: no rotor inertia
    bias = np.array([3.0, -2.0, 1.5, 0.5, -0.25, 0.2, 0.1])
    inj = FaultInjector(r.effort_limit, 1e12, "panda")
    spec = _spec(r.n, "torque_bias", 1, joints=tuple(range(1, 8)), magnitude=tuple(bias))
    inj.arm(spec, now=0.0)
    for k, scale in enumerate((1.0, 0.3, -0.7)):
        qk = np.clip(q * scale + 0.1 * k, r.lower, r.upper)
        got = inj.acceleration(T, qk, qd, tau)
        expected = np.linalg.solve(_pinocchio_mass(r, qk), bias)
        np.testing.assert_allclose(got, expected, rtol=1e-10, atol=1e-12)
    # the plant's view: M(q) times the fault is the bias torque
    m = _pinocchio_mass(r, q)
    np.testing.assert_allclose(m @ np.array(inj.acceleration(T, q, qd, tau)), bias, rtol=1e-9)


@pytest.mark.parametrize("robot", ROBOTS)
def test_joint_beyond_the_robot_is_refused_naming_fault_joints(robot):
    r, q, qd, tau = _state(robot)
    n = r.n
    inj = FaultInjector(r.effort_limit, 1000.0, robot)
    good = _spec(n, "constant", n)
    inj.arm(good, now=0.0)
    with pytest.raises(
        ValueError, match=rf"fault\.joints: joint index {n + 1} out of range 1\.\.{n}"
    ):
        inj.arm(_spec(n, "constant", n + 1), now=0.0)
    with pytest.raises(ValueError, match="fault.joints"):
        check_field("joints", [n + 1], robot)
    assert check_field("joints", [n, 1], robot) == (1, n)
    # a PUMA-sized list on this arm
    with pytest.raises(ValueError, match=rf"fault\.magnitude must have {n} values"):
        inj.arm(_spec(n, "constant", 1, magnitude=(1.0, 2.0, 3.0)), now=0.0)
    with pytest.raises(ValueError, match=rf"fault\.evolution_rate must have {n} values"):
        inj.arm(_spec(n, "constant", 1, evolution_rate=(1.0,) * (n + 1)), now=0.0)
    assert inj.spec == good  # refused requests change nothing
    with pytest.raises(ValueError, match=rf"torque_limits must be {n} finite numbers"):
        FaultInjector((97.6, 186.4, 89.4), 1000.0, robot)


@pytest.mark.parametrize("robot", ROBOTS)
def test_torque_faults_are_bounded_by_the_robots_smallest_inertia(robot):
    r, q, qd, tau = _state(robot)
    low = min_inertia_eigenvalue(robot)
    # below the smallest eigenvalue of M anywhere in the sampled range, and close to it
    rng = np.random.default_rng(11)
    lo = np.where(np.isfinite(r.lower), r.lower, -math.pi)
    hi = np.where(np.isfinite(r.upper), r.upper, math.pi)
    eig = min(
        np.linalg.eigvalsh(_pinocchio_mass(r, lo + (hi - lo) * rng.random(r.n)))[0]
        for _ in range(200)
    )
    assert 0.0 < low <= eig < 3.0 * low
    inj = FaultInjector(r.effort_limit, 100.0, robot)
    over = 101.0 * low  # |b| / low just above max_fault
    with pytest.raises(ValueError, match="max_fault"):
        inj.arm(_spec(r.n, "torque_bias", r.n, magnitude=(over,) * r.n), now=0.0)
    ok = 99.0 * low
    inj.arm(_spec(r.n, "torque_bias", r.n, magnitude=(ok,) * r.n), now=0.0)
    assert max(map(abs, inj.acceleration(T, q, qd, tau))) <= 100.0


def test_parameter_tables_follow_the_robot():
    with pytest.raises(ValueError, match="torque_limits must be given for this robot"):
        resolve(NODE_PARAMETERS + FAULT_PARAMETERS, {"robot": "panda"})
    r = load_robot("panda")
    values = resolve(
        NODE_PARAMETERS + FAULT_PARAMETERS,
        {"robot": "panda", "torque_limits": list(r.effort_limit)},
    )
    for name in ("fault.magnitude", "fault.frequency", "fault.phase", "fault.evolution_rate"):
        assert len(values[name]) == 7
    spec = spec_from_values({"fault.shape": "constant"}, 7)
    assert spec.magnitude == (0.0,) * 7 and spec.evolution_rate == (1.0,) * 7
    with pytest.raises(ValueError, match="torque_limits"):
        resolve(NODE_PARAMETERS, {"robot": "ur5", "torque_limits": [1.0, 2.0, 3.0]})


def test_inject_fault_sizes_the_request_by_the_injectors_robot():
    from fault_injector.cli import parse_args, requested_parameters

    params = {
        p.name: p
        for p in requested_parameters(parse_args(["--magnitude", "2", "--joints", "7"]), 7)
    }
    assert list(params["fault.magnitude"].value.double_array_value) == [2.0] * 7
    assert list(params["fault.evolution_rate"].value.double_array_value) == [1.0] * 7
    assert list(params["fault.joints"].value.integer_array_value) == [7]
    # without the robot's joint count: the table's (the paper preset's)
    params = {p.name: p for p in requested_parameters(parse_args(["--phase", "1"]))}
    assert list(params["fault.phase"].value.double_array_value) == [1.0] * 3
