"""The arm's model as the cores call it every tick: one compiled interface for any robot.

A :class:`Dynamics` is what every per-tick core (plant, fault injector, observers,
controller, momentum residual) takes as ``model``: the robot's :class:`~arm_model.kernels.Chain`,
its uncertainty of the paper's eq. 27 form, and ``closed_form``:

* ``GENERIC`` (0): the kernels of :mod:`arm_model.kernels` (CRBA, RNEA) on the chain;
* ``AKB`` (1): the PUMA 560 joints 1-3 closed form of :mod:`puma560_model.akb_model`, the
  paper preset (robot ``puma560_3dof``, sidecar ``closed_form: akb``).  Its floats are the
  ones the project computed before it took any arm, bit for bit.

Every function works on numpy arrays of length n (and n x n), writes into its first
argument and returns it.  :func:`of` gives a :class:`ClosedFormDynamics` or a
:class:`ChainDynamics`: numba compiles each function apart for each, with the one branch of
``closed_form`` it takes (:func:`is_closed_form`), and the small functions here inline into
their callers, so that a core's per-tick compiled code pays neither a branch nor numba's
reference counting of the model's arrays (in a plant tick's 40 RK4 stages, that counting
cost more than the closed form).  :func:`solve_into` is the Cholesky solve of
``kernels._cholesky_solve``; on a 3 x 3 matrix its operations are those of the AKB module's
``_solve_sym3`` in the same order, so the generic code path gives the preset's floats
(``test/model/test_dynamics.py`` checks both against each other and against the closed form).

Units: rad, rad/s, rad/s^2, N m, kg m^2 (m, m/s, N, kg for prismatic joints).
"""

from __future__ import annotations

from collections import namedtuple
from math import sin

import numpy as np
from numba import njit
from numba.extending import overload

from arm_model import kernels as kn
from puma560_model import akb_model as akb
from puma560_model.jit import refresh

GENERIC, AKB = 0, 1

#: What the cores take as ``model`` (a namedtuple, so one compiled function serves every
#: robot): ``closed_form`` (GENERIC or AKB), ``chain`` (kernels.Chain), ``unc``
#: (kernels.Uncertainty: Delta'_i = viscous_i qd_i + amplitude_i sin(frequency_i q_i), N m).
Dynamics = namedtuple("Dynamics", ("closed_form", "chain", "unc"))


class ClosedFormDynamics(Dynamics):
    """A :class:`Dynamics` with ``closed_form`` AKB, as :func:`of` gives it: numba types it
    apart, so that the compiled code for it has the closed form's branch only (see
    :func:`is_closed_form`)."""

    __slots__ = ()


class ChainDynamics(Dynamics):
    """A :class:`Dynamics` with ``closed_form`` GENERIC, as :func:`of` gives it (the
    compiled code for it has the chain's branch only)."""

    __slots__ = ()


def is_closed_form(model) -> bool:
    """Whether ``model`` takes the AKB closed form (``model.closed_form == AKB``).

    In compiled code a constant of the model's type for :class:`ClosedFormDynamics` and
    :class:`ChainDynamics`, so that the branch not taken is not compiled in: a compiled
    function whose body calls the chain's kernels cannot drop the reference counting of
    its array arguments (numba counts every array of the model at each call, some 40
    atomic operations, more than the closed form itself costs).  A plain Dynamics: the
    value, at run time."""
    return model.closed_form == AKB


@overload(is_closed_form)
def _is_closed_form(model):
    cls = getattr(model, "instance_class", None)
    if cls is ClosedFormDynamics:
        return lambda model: True
    if cls is ChainDynamics:
        return lambda model: False
    return lambda model: model.closed_form == AKB


@njit(cache=True, error_model="numpy", inline="always")
def _akb_fill(m, out):
    """The AKB upper-triangle tuple as a symmetric 3 x 3 array."""
    m11, m12, m13, m22, m23, m33 = m
    out[0, 0], out[0, 1], out[0, 2] = m11, m12, m13
    out[1, 0], out[1, 1], out[1, 2] = m12, m22, m23
    out[2, 0], out[2, 1], out[2, 2] = m13, m23, m33
    return out


# Each function below is a small dispatch on ``closed_form`` (so that LLVM inlines it into
# its caller) to a body that takes only what it needs: the closed form's on q, qd (no model),
# the generic one's on the chain.  A namedtuple argument is passed as its every array's
# fields, and a call that is not inlined copies them all.


@njit(cache=True, error_model="numpy", inline="always")
def _akb_mass_matrix_into(out, q):
    return _akb_fill(akb.inertia_terms((q[0], q[1], q[2])), out)


@njit(cache=True, error_model="numpy", inline="always")
def mass_matrix_into(out, model, q):
    """M(q) (kg m^2), armature on the diagonal, into ``out`` (n x n)."""
    if is_closed_form(model):
        return _akb_mass_matrix_into(out, q)
    return kn.crba_into(out, model.chain, q)


@njit(cache=True, error_model="numpy", inline="always")
def _akb_bias_into(out, q, qd):
    out[0], out[1], out[2] = akb.bias_torque((q[0], q[1], q[2]), (qd[0], qd[1], qd[2]))
    return out


@njit(cache=True, error_model="numpy", inline="always")
def bias_into(out, model, q, qd):
    """h(q, qd) = C(q, qd) qd + g(q) (N m) into ``out`` (n)."""
    if is_closed_form(model):
        return _akb_bias_into(out, q, qd)
    return kn.nonlinear_effects_into(out, model.chain, q, qd)


@njit(cache=True, error_model="numpy", inline="always")
def _akb_mass_and_bias_into(m, h, q, qd):
    mt, ht = akb.mass_and_bias((q[0], q[1], q[2]), (qd[0], qd[1], qd[2]))
    _akb_fill(mt, m)
    h[0], h[1], h[2] = ht
    return m, h


@njit(cache=True, error_model="numpy")
def _generic_mass_and_bias_into(m, h, chain, q, qd):
    kn.crba_into(m, chain, q)
    kn.nonlinear_effects_into(h, chain, q, qd)
    return m, h


@njit(cache=True, error_model="numpy", inline="always")
def mass_and_bias_into(m, h, model, q, qd):
    """M(q) into ``m`` and h(q, qd) into ``h`` (one trigonometry for the closed form)."""
    if is_closed_form(model):
        return _akb_mass_and_bias_into(m, h, q, qd)
    return _generic_mass_and_bias_into(m, h, model.chain, q, qd)


@njit(cache=True, error_model="numpy", inline="always")
def _akb_acceleration(q, qd, tau, extra):
    mt, ht = akb.mass_and_bias(q, qd)
    b = (tau[0] - ht[0] - extra[0], tau[1] - ht[1] - extra[1], tau[2] - ht[2] - extra[2])
    return akb._solve_sym3(mt, b)


@njit(cache=True, error_model="numpy")
def _generic_acceleration_into(out, chain, q, qd, tau, extra, m, h, work):
    kn.crba_into(m, chain, q)
    kn.nonlinear_effects_into(h, chain, q, qd)
    for i in range(q.shape[0]):
        h[i] = tau[i] - h[i] - extra[i]
    return solve_into(out, m, h, work)


@njit(cache=True, error_model="numpy", inline="always")
def acceleration_into(out, model, q, qd, tau, extra, m, h, work):
    """M(q)^-1 (tau - h(q, qd) - extra) (rad/s^2; ``extra``: a torque beside h, N m) into
    ``out``: what a forward-dynamics step needs, M, h and the solve in one call (on the
    closed form's values, with its own 3 x 3 solve, which :func:`solve_into` equals bit for
    bit).  ``m`` (n x n), ``h`` (n) and ``work`` (n x n) are scratch of the generic path
    (the closed form leaves them as they are)."""
    if is_closed_form(model):
        out[0], out[1], out[2] = _akb_acceleration(
            (q[0], q[1], q[2]), (qd[0], qd[1], qd[2]), (tau[0], tau[1], tau[2]),
            (extra[0], extra[1], extra[2]),
        )  # fmt: skip
        return out
    return _generic_acceleration_into(out, model.chain, q, qd, tau, extra, m, h, work)


@njit(cache=True, error_model="numpy", inline="always")
def _akb_gravity_into(out, q):
    z = (0.0, 0.0, 0.0)
    out[0], out[1], out[2] = akb.bias_torque((q[0], q[1], q[2]), z)
    return out


@njit(cache=True, error_model="numpy", inline="always")
def gravity_into(out, model, q):
    """g(q) (N m): the torque that holds the arm still at q, into ``out``."""
    if is_closed_form(model):
        return _akb_gravity_into(out, q)
    return kn.gravity_into(out, model.chain, q)


@njit(cache=True, error_model="numpy")
def solve_into(x, m, b, work):
    """x = M^-1 b for a symmetric positive definite M (Cholesky); ``m`` is kept, ``work``
    (n x n) receives its factor.  Returns ``x``."""
    return kn._cholesky_solve_from(m, work, b, x)


@njit(cache=True, error_model="numpy")
def solve(m, b):
    """M^-1 b (allocating)."""
    n = b.shape[0]
    return solve_into(np.empty(n), m, b, np.empty((n, n)))


@njit(cache=True, error_model="numpy")
def mass_times_into(out, m, v):
    """M v into ``out`` (sums in column order, as the closed form's ``mass_times``)."""
    n = v.shape[0]
    for i in range(n):
        s = m[i, 0] * v[0]
        for j in range(1, n):
            s += m[i, j] * v[j]
        out[i] = s
    return out


@njit(cache=True, error_model="numpy", inline="always")
def _akb_forward(q, qd, tau):
    mt, ht = akb.mass_and_bias(q, qd)
    return akb._solve_sym3(mt, (tau[0] - ht[0], tau[1] - ht[1], tau[2] - ht[2]))


@njit(cache=True, error_model="numpy")
def _generic_forward_into(out, chain, q, qd, tau, m, h, work):
    kn.crba_into(m, chain, q)
    kn.nonlinear_effects_into(h, chain, q, qd)
    for i in range(q.shape[0]):
        h[i] = tau[i] - h[i]
    return solve_into(out, m, h, work)


@njit(cache=True, error_model="numpy", inline="always")
def forward_into(out, model, q, qd, tau, m, h, work):
    """f(q, qd, tau) = M(q)^-1 (tau - h(q, qd)) (rad/s^2, paper eq. 6) into ``out``, M, h
    and the solve in one call as :func:`acceleration_into`; ``m`` (n x n), ``h`` (n) and
    ``work`` (n x n) are scratch of the generic path."""
    if is_closed_form(model):
        out[0], out[1], out[2] = _akb_forward(
            (q[0], q[1], q[2]), (qd[0], qd[1], qd[2]), (tau[0], tau[1], tau[2])
        )
        return out
    return _generic_forward_into(out, model.chain, q, qd, tau, m, h, work)


@njit(cache=True, error_model="numpy")
def nominal_acceleration_into(out, model, q, qd, tau):
    """f(q, qd, tau) = M(q)^-1 (tau - h(q, qd)) (rad/s^2, paper eq. 6) into ``out``
    (allocating its scratch; :func:`forward_into` takes it)."""
    n = q.shape[0]
    return forward_into(out, model, q, qd, tau, np.empty((n, n)), np.empty(n), np.empty((n, n)))


@njit(cache=True, error_model="numpy", inline="always")
def uncertainty_torque_into(out, model, q, qd, scale):
    """Delta'(q, qd) times ``scale`` (N m; paper eq. 27 for the PUMA preset) into ``out``:
    ``scale (viscous_i qd_i + amplitude_i sin(frequency_i q_i))``."""
    u = model.unc
    for i in range(q.shape[0]):
        out[i] = scale * (u.viscous[i] * qd[i] + u.amplitude[i] * sin(u.frequency[i] * q[i]))
    return out


def of(robot) -> Dynamics:
    """The :class:`Dynamics` of an :class:`arm_model.robot.Robot` (its sidecar's
    ``closed_form: akb`` selects the closed form, which needs the AKB robot's 3 joints)."""
    closed = AKB if robot.closed_form == "akb" else GENERIC
    if closed == AKB and robot.n != 3:
        raise ValueError(f"{robot.name}: closed_form akb needs 3 joints, the URDF has {robot.n}")
    cls = ClosedFormDynamics if closed == AKB else ChainDynamics
    return cls(np.int64(closed), robot.model, robot.uncertainty)


_CACHE: dict = {}


def load(name_or_path="puma560_3dof") -> Dynamics:
    """:func:`of` the robot :func:`arm_model.robot.load_robot` gives for ``name_or_path``,
    cached per argument (the cores of one process share one)."""
    key = str(name_or_path)
    if key not in _CACHE:
        from arm_model.robot import load_robot

        _CACHE[key] = of(load_robot(name_or_path))
    return _CACHE[key]


def warm_up(model: Dynamics) -> None:
    """Compile (or load from numba's cache) this module's functions for ``model``'s types."""
    n = model.chain.mass.shape[0]
    z, m = np.zeros(n), np.eye(n)
    mass_matrix_into(np.empty((n, n)), model, z)
    bias_into(np.empty(n), model, z, z)
    mass_and_bias_into(np.empty((n, n)), np.empty(n), model, z, z)
    acceleration_into(np.empty(n), model, z, z, z, z, np.empty((n, n)), np.empty(n), m.copy())
    gravity_into(np.empty(n), model, z)
    solve_into(np.empty(n), m, z, np.empty((n, n)))
    mass_times_into(np.empty(n), m, z)
    nominal_acceleration_into(np.empty(n), model, z, z, z)
    forward_into(np.empty(n), model, z, z, z, np.empty((n, n)), np.empty(n), m.copy())
    uncertainty_torque_into(np.empty(n), model, z, z, 1.0)


refresh(globals())
