"""arm_model.dynamics: the cores' one interface to the arm's model.

The PUMA preset (closed form AKB) gives the closed form's floats bit for bit, and the
generic path (CRBA, RNEA, Cholesky) on the same robot agrees with it; on every shipped
robot the interface equals the kernels (themselves checked against pinocchio in
test_arm_model.py)."""

import numpy as np
import pytest

from arm_model import dynamics as dy
from arm_model import kernels as kn
from arm_model.robot import load_robot, shipped_robots
from puma560_model import akb_model as akb


def _states(n, count, seed=0):
    rng = np.random.default_rng(seed)
    for _ in range(count):
        yield rng.uniform(-3, 3, n), rng.uniform(-4, 4, n), rng.uniform(-80, 80, n)


def test_akb_preset_is_the_closed_form_bit_for_bit():
    m = dy.load("puma560_3dof")
    assert m.closed_form == dy.AKB
    for q, qd, tau in _states(3, 500):
        mt = akb.inertia_terms(tuple(q))
        big = dy.mass_matrix_into(np.empty((3, 3)), m, q)
        assert tuple(big[np.triu_indices(3)]) == mt
        assert tuple(dy.solve(big, tau)) == akb.solve_inertia(mt, tuple(tau))
        assert tuple(dy.mass_times_into(np.empty(3), big, tau)) == akb.mass_times(mt, tuple(tau))
        assert tuple(dy.bias_into(np.empty(3), m, q, qd)) == akb.bias_torque(tuple(q), tuple(qd))
        got = dy.nominal_acceleration_into(np.empty(3), m, q, qd, tau)
        assert tuple(got) == akb.nominal_acceleration(tuple(q), tuple(qd), tuple(tau))
        mm, hh = dy.mass_and_bias_into(np.empty((3, 3)), np.empty(3), m, q, qd)
        assert np.array_equal(mm, big) and tuple(hh) == akb.bias_torque(tuple(q), tuple(qd))


def test_generic_path_on_the_puma_urdf_agrees_with_the_closed_form():
    m = dy.load("puma560_3dof")
    g = dy.Dynamics(np.int64(dy.GENERIC), m.chain, m.unc)
    for q, qd, _ in _states(3, 200, seed=1):
        a = dy.mass_matrix_into(np.empty((3, 3)), m, q)
        b = dy.mass_matrix_into(np.empty((3, 3)), g, q)
        np.testing.assert_allclose(b, a, rtol=1e-10, atol=1e-12)
        # velocity terms exact; gravity within the fit's 0.0135 N m (arm_model README)
        va = dy.bias_into(np.empty(3), m, q, qd) - dy.gravity_into(np.empty(3), m, q)
        vb = dy.bias_into(np.empty(3), g, q, qd) - dy.gravity_into(np.empty(3), g, q)
        np.testing.assert_allclose(vb, va, rtol=1e-9, atol=1e-9)
        ga, gb = dy.gravity_into(np.empty(3), m, q), dy.gravity_into(np.empty(3), g, q)
        assert np.max(np.abs(ga - gb)) < 0.0135


@pytest.mark.parametrize("name", [r for r in shipped_robots() if r != "puma560_3dof"])
def test_generic_interface_equals_the_kernels(name):
    robot = load_robot(name)
    m = dy.of(robot)
    assert m.closed_form == dy.GENERIC
    n = robot.n
    for q, qd, tau in _states(n, 50, seed=2):
        big = dy.mass_matrix_into(np.empty((n, n)), m, q)
        np.testing.assert_array_equal(big, kn.crba(robot.model, q))
        np.testing.assert_array_equal(
            dy.bias_into(np.empty(n), m, q, qd), kn.nonlinear_effects(robot.model, q, qd)
        )
        np.testing.assert_array_equal(
            dy.nominal_acceleration_into(np.empty(n), m, q, qd, tau),
            kn.forward_dynamics(robot.model, q, qd, tau),
        )
        x = dy.solve(big, tau)
        np.testing.assert_allclose(big @ x, tau, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(dy.mass_times_into(np.empty(n), big, qd), big @ qd, atol=1e-12)


def test_uncertainty_is_eq_27_for_the_preset():
    m = dy.load("puma560_3dof")
    for q, qd, _ in _states(3, 100, seed=3):
        want = (
            0.7 * (qd[0] + np.sin(3.0 * q[0])),
            0.7 * (1.1 * qd[1] + 0.8 * np.sin(2.0 * q[1])),
            0.7 * (0.8 * qd[2] + 1.1 * np.sin(q[2])),
        )
        assert tuple(dy.uncertainty_torque_into(np.empty(3), m, q, qd, 0.7)) == want


def test_closed_form_needs_three_joints():
    panda = load_robot("panda")
    with pytest.raises(ValueError, match="closed_form akb needs 3 joints"):
        dy.of(panda.__class__(**{**panda.__dict__, "closed_form": "akb"}))


def _plain(model):
    """The same model as a plain Dynamics: compiled code then branches at run time."""
    return dy.Dynamics(*model)


@pytest.mark.parametrize("name", ["puma560_3dof", "panda"])
def test_model_classes_give_the_run_time_branch_floats(name):
    """of() gives a ClosedFormDynamics or ChainDynamics (compiled with one branch only, by
    the model's type); every function gives, on it, the floats of a plain Dynamics."""
    m = dy.load(name)
    want = dy.ClosedFormDynamics if m.closed_form == dy.AKB else dy.ChainDynamics
    assert type(m) is want and isinstance(m, dy.Dynamics)
    p = _plain(m)
    n = m.chain.mass.shape[0]
    for q, qd, tau in _states(n, 50, seed=4):
        for fn, args in (
            (dy.mass_matrix_into, (np.empty((n, n)), q)),
            (dy.bias_into, (np.empty(n), q, qd)),
            (dy.gravity_into, (np.empty(n), q)),
            (dy.nominal_acceleration_into, (np.empty(n), q, qd, tau)),
        ):
            out, rest = args[0], args[1:]
            a = fn(out.copy(), m, *rest)
            b = fn(out.copy(), p, *rest)
            np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("name", ["puma560_3dof", "panda", "ur5"])
def test_acceleration_is_the_solve_of_the_torque_minus_bias_and_extra(name):
    """acceleration_into = solve_into(M, tau - h - extra), bit for bit (the closed form's
    3 x 3 solve on the preset, the Cholesky otherwise), on the model and on a plain
    Dynamics of it."""
    m = dy.load(name)
    n = m.chain.mass.shape[0]
    rng = np.random.default_rng(5)
    for q, qd, tau in _states(n, 100, seed=5):
        extra = rng.uniform(-5, 5, n)
        mm, h = dy.mass_and_bias_into(np.empty((n, n)), np.empty(n), m, q, qd)
        want = dy.solve_into(np.empty(n), mm, tau - h - extra, np.empty((n, n)))
        for model in (m, _plain(m)):
            got = dy.acceleration_into(
                np.empty(n), model, q, qd, tau, extra, np.empty((n, n)), np.empty(n),
                np.empty((n, n)),
            )  # fmt: skip
            np.testing.assert_array_equal(got, want)
        np.testing.assert_allclose(mm @ want, tau - h - extra, rtol=1e-9, atol=1e-9)
