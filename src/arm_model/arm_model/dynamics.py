"""The arm's model as the cores call it every tick: one compiled interface for any robot.

A :class:`Dynamics` is what every per-tick core (plant, fault injector, observers,
controller, momentum residual) takes as ``model``: the robot's :class:`~arm_model.kernels.Chain`,
its uncertainty of the paper's eq. 27 form, and ``closed_form``:

* ``GENERIC`` (0): the kernels of :mod:`arm_model.kernels` (CRBA, RNEA) on the chain;
* ``AKB`` (1): the PUMA 560 joints 1-3 closed form of :mod:`puma560_model.akb_model`, the
  paper preset (robot ``puma560_3dof``, sidecar ``closed_form: akb``).  Its floats are the
  ones the project computed before it took any arm, bit for bit.

Every function works on numpy arrays of length n (and n x n), writes into its first
argument and returns it.  :func:`solve_into` is the Cholesky solve of
``kernels._cholesky_solve``; on a 3 x 3 matrix its operations are those of the AKB module's
``_solve_sym3`` in the same order, so the generic code path gives the preset's floats
(``test/test_dynamics.py`` checks both against each other and against the closed form).

Units: rad, rad/s, rad/s^2, N m, kg m^2 (m, m/s, N, kg for prismatic joints).
"""

from __future__ import annotations

from collections import namedtuple
from math import sin

import numpy as np
from numba import njit

from arm_model import kernels as kn
from puma560_model import akb_model as akb
from puma560_model.jit import refresh

GENERIC, AKB = 0, 1

#: What the cores take as ``model`` (a namedtuple, so one compiled function serves every
#: robot): ``closed_form`` (GENERIC or AKB), ``chain`` (kernels.Chain), ``unc``
#: (kernels.Uncertainty: Delta'_i = viscous_i qd_i + amplitude_i sin(frequency_i q_i), N m).
Dynamics = namedtuple("Dynamics", ("closed_form", "chain", "unc"))


@njit(cache=True)
def _akb_fill(m, out):
    """The AKB upper-triangle tuple as a symmetric 3 x 3 array."""
    m11, m12, m13, m22, m23, m33 = m
    out[0, 0], out[0, 1], out[0, 2] = m11, m12, m13
    out[1, 0], out[1, 1], out[1, 2] = m12, m22, m23
    out[2, 0], out[2, 1], out[2, 2] = m13, m23, m33
    return out


@njit(cache=True)
def mass_matrix_into(out, model, q):
    """M(q) (kg m^2), armature on the diagonal, into ``out`` (n x n)."""
    if model.closed_form == AKB:
        return _akb_fill(akb.inertia_terms((q[0], q[1], q[2])), out)
    return kn.crba_into(out, model.chain, q)


@njit(cache=True)
def bias_into(out, model, q, qd):
    """h(q, qd) = C(q, qd) qd + g(q) (N m) into ``out`` (n)."""
    if model.closed_form == AKB:
        out[0], out[1], out[2] = akb.bias_torque((q[0], q[1], q[2]), (qd[0], qd[1], qd[2]))
        return out
    return kn.nonlinear_effects_into(out, model.chain, q, qd)


@njit(cache=True)
def mass_and_bias_into(m, h, model, q, qd):
    """M(q) into ``m`` and h(q, qd) into ``h`` (one trigonometry for the closed form)."""
    if model.closed_form == AKB:
        mt, ht = akb.mass_and_bias((q[0], q[1], q[2]), (qd[0], qd[1], qd[2]))
        _akb_fill(mt, m)
        h[0], h[1], h[2] = ht
        return m, h
    kn.crba_into(m, model.chain, q)
    kn.nonlinear_effects_into(h, model.chain, q, qd)
    return m, h


@njit(cache=True)
def gravity_into(out, model, q):
    """g(q) (N m): the torque that holds the arm still at q, into ``out``."""
    if model.closed_form == AKB:
        z = (0.0, 0.0, 0.0)
        out[0], out[1], out[2] = akb.bias_torque((q[0], q[1], q[2]), z)
        return out
    return kn.gravity_into(out, model.chain, q)


@njit(cache=True)
def solve_into(x, m, b, work):
    """x = M^-1 b for a symmetric positive definite M (Cholesky); ``m`` is kept, ``work``
    (n x n) receives its factor.  Returns ``x``."""
    n = b.shape[0]
    for i in range(n):
        for j in range(n):
            work[i, j] = m[i, j]
    return kn._cholesky_solve(work, b, x)


@njit(cache=True)
def solve(m, b):
    """M^-1 b (allocating)."""
    n = b.shape[0]
    return solve_into(np.empty(n), m, b, np.empty((n, n)))


@njit(cache=True)
def mass_times_into(out, m, v):
    """M v into ``out`` (sums in column order, as the closed form's ``mass_times``)."""
    n = v.shape[0]
    for i in range(n):
        s = m[i, 0] * v[0]
        for j in range(1, n):
            s += m[i, j] * v[j]
        out[i] = s
    return out


@njit(cache=True)
def nominal_acceleration_into(out, model, q, qd, tau):
    """f(q, qd, tau) = M(q)^-1 (tau - h(q, qd)) (rad/s^2, paper eq. 6) into ``out``."""
    n = q.shape[0]
    m = np.empty((n, n))
    h = np.empty(n)
    mass_and_bias_into(m, h, model, q, qd)
    for i in range(n):
        h[i] = tau[i] - h[i]
    return kn._cholesky_solve(m, h, out)


@njit(cache=True)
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
    return Dynamics(np.int64(closed), robot.model, robot.uncertainty)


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
    gravity_into(np.empty(n), model, z)
    solve_into(np.empty(n), m, z, np.empty((n, n)))
    mass_times_into(np.empty(n), m, z)
    nominal_acceleration_into(np.empty(n), model, z, z, z)
    uncertainty_torque_into(np.empty(n), model, z, z, 1.0)


refresh(globals())
