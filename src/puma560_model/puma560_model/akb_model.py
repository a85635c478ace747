"""Explicit dynamic model of the PUMA 560, joints 1-3 (wrist held at zero).

Armstrong, Khatib & Burdick, "The Explicit Dynamic Model and Inertial
Parameters of the PUMA 560 Arm", IEEE ICRA 1986 (AKB), with the wrist joints held at
q4 = q5 = q6 = 0; the expressions were checked against each other and for internal
consistency (the velocity terms are exactly the Christoffel symbols of M(q))::

    tau = M(q) qdd + B(q) [qd1 qd2, qd1 qd3, qd2 qd3] + C(q) [qd1^2, qd2^2, qd3^2] + G(q)

Units: rad, rad/s, N*m, kg*m^2.  ``q = 0`` is AKB's "L" pose (upper arm
horizontal); the vertical "ready" pose is ``q = [0, -pi/2, pi/2]``.

The functions work on scalars: a 3x3 model is too small for numpy to pay
off (each numpy call costs about a microsecond), and the plant evaluates the
model 40 times per 1 ms graph tick (RK4 at 0.1 ms).  The scalar functions are
compiled by numba (``njit``, compiled code cached on disk): the plant's tick
then costs about 5 us instead of 140 us in the interpreter (BENCHMARKS.md,
section 2).  Compiled and interpreted code give the same floats bit for bit
(``test/model/test_jit.py``; ``NUMBA_DISABLE_JIT=1`` runs this source as plain
Python).  Tuples and numpy arrays are accepted as inputs (indexed element by
element); the tuple interface returns tuples, the array interface arrays.
The tuple functions are inlined into their callers by numba (``inline="always"``): a call
that is not inlined keeps a status check whose error path stops numba from dropping the
reference counting of the caller's array arguments (``arm_model.dynamics``).
"""

from __future__ import annotations

from math import cos, sin, sqrt

import numpy as np
from numba import njit

from puma560_model.joints import JOINT_NAMES, N_JOINTS  # noqa: F401 (part of this module's API)

# Inertial constants (kg*m^2), AKB Table 5, wrist at zero.
I1, I2, I3, I4, I5, I6 = 1.43, 1.75, 1.38, 0.69, 0.372, 0.333
I7, I8, I9, I10, I11, I12 = 0.298, -0.134, 0.0238, -0.0213, -0.0142, -0.011
I13, I14, I15, I16, I17, I18 = -0.00379, 0.00164, 0.00125, 0.00124, 0.000642, 0.000431
I19, I20, I21, I22, I23 = 0.0003, -0.000202, -0.0001, -0.000058, 0.00004
# Motor (reflected) inertias (kg*m^2).
IM1, IM2, IM3 = 1.14, 4.71, 0.827
# Gravitational constants (N*m).
G1, G2, G3, G4, G5 = -37.2, -8.44, 1.02, 0.249, -0.0282


@njit(cache=True, error_model="numpy", inline="always")
def _trig(q):
    q2, q3 = q[1], q[2]
    s2, c2 = sin(q2), cos(q2)
    s3, c3 = sin(q3), cos(q3)
    s23, c23 = sin(q2 + q3), cos(q2 + q3)
    s223, c223 = sin(2.0 * q2 + q3), cos(2.0 * q2 + q3)
    return s2, c2, s3, c3, s23, c23, s223, c223


@njit(cache=True, error_model="numpy", inline="always")
def _inertia(t):
    s2, c2, s3, c3, s23, c23, _, _ = t
    m11 = (
        IM1
        + I1
        + I3 * c2 * c2
        + I7 * s23 * s23
        + I10 * s23 * c23
        + I11 * s2 * c2
        + I21 * s23 * s23
        + 2.0
        * (I5 * c2 * s23 + I12 * c2 * c23 + I15 * s23 * s23 + I16 * c2 * s23 + I22 * s23 * c23)
    )
    m13 = I8 * c23 + I13 * s23 - I18 * c23
    m12 = I4 * s2 + I9 * c2 + m13
    m22 = IM2 + I2 + I6 + 2.0 * (I5 * s3 + I12 * c3 + I15 + I16 * s3)
    m23 = I5 * s3 + I6 + I12 * c3 + I16 * s3 + 2.0 * I15
    m33 = IM3 + I6 + 2.0 * I15
    return m11, m12, m13, m22, m23, m33


@njit(cache=True, error_model="numpy", inline="always")
def _bc_terms(t):
    """The independent entries (b112, b113, b123, b223, c12) of B(q) and C(q)."""
    s2, c2, s3, c3, s23, c23, s223, c223 = t
    one_m_2s23 = 1.0 - 2.0 * s23 * s23
    s23c23 = s23 * c23
    b112 = (
        2.0
        * (
            -I3 * s2 * c2
            + I5 * c223
            + I7 * s23c23
            - I12 * s223
            + 2.0 * I15 * s23c23
            + I16 * c223
            + I21 * s23c23
            + I22 * one_m_2s23
        )
        + I10 * one_m_2s23
        + I11 * (1.0 - 2.0 * s2 * s2)
    )
    b113 = (
        2.0
        * (
            I5 * c2 * c23
            + I7 * s23c23
            - I12 * c2 * s23
            + 2.0 * I15 * s23c23
            + I16 * c2 * c23
            + I21 * s23c23
            + I22 * one_m_2s23
        )
        + I10 * one_m_2s23
    )
    b123 = 2.0 * (-I8 * s23 + I13 * c23 + I18 * s23)
    b223 = 2.0 * (-I12 * s3 + I5 * c3 + I16 * c3)
    c12 = I4 * c2 - I8 * s23 - I9 * s2 + I13 * c23 + I18 * s23
    return b112, b113, b123, b223, c12


@njit(cache=True, error_model="numpy", inline="always")
def _velocity_torque(t, qd):
    """B(q)[qd1 qd2, qd1 qd3, qd2 qd3] + C(q)[qd1^2, qd2^2, qd3^2]."""
    b112, b113, b123, b223, c12 = _bc_terms(t)
    qd1, qd2, qd3 = qd[0], qd[1], qd[2]
    p12, p13, p23 = qd1 * qd2, qd1 * qd3, qd2 * qd3
    w1, w2, w3 = qd1 * qd1, qd2 * qd2, qd3 * qd3
    v1 = b112 * p12 + b113 * p13 + b123 * p23 + c12 * w2 + 0.5 * b123 * w3
    v2 = b223 * p23 - 0.5 * b112 * w1 + 0.5 * b223 * w3
    v3 = -0.5 * b113 * w1 - 0.5 * b223 * w2
    return v1, v2, v3


@njit(cache=True, error_model="numpy", inline="always")
def _gravity(t):
    s2, c2, _, _, s23, c23, _, _ = t
    g3 = G2 * s23 + G4 * c23 + G5 * s23
    return 0.0, G1 * c2 + G3 * s2 + g3, g3


@njit(cache=True, error_model="numpy", inline="always")
def _solve_sym3(m, b):
    """Solve M x = b for a symmetric positive definite 3x3 M (Cholesky)."""
    m11, m12, m13, m22, m23, m33 = m
    l11 = sqrt(m11)
    l21 = m12 / l11
    l31 = m13 / l11
    l22 = sqrt(m22 - l21 * l21)
    l32 = (m23 - l31 * l21) / l22
    l33 = sqrt(m33 - l31 * l31 - l32 * l32)
    y1 = b[0] / l11
    y2 = (b[1] - l21 * y1) / l22
    y3 = (b[2] - l31 * y1 - l32 * y2) / l33
    x3 = y3 / l33
    x2 = (y2 - l32 * x3) / l22
    x1 = (y1 - l21 * x2 - l31 * x3) / l11
    return x1, x2, x3


# --- scalar-tuple interface used on the hot paths (tuples or numpy arrays in) -------


@njit(cache=True, error_model="numpy", inline="always")
def inertia_terms(q):
    """Upper triangle (m11, m12, m13, m22, m23, m33) of M(q) in kg*m^2."""
    return _inertia(_trig(q))


@njit(cache=True, error_model="numpy", inline="always")
def bias_torque(q, qd):
    """H(q, qd) = V_m(q, qd) qd + G(q) in N*m, as a 3-tuple."""
    t = _trig(q)
    v = _velocity_torque(t, qd)
    g = _gravity(t)
    return v[0] + g[0], v[1] + g[1], v[2] + g[2]


@njit(cache=True, error_model="numpy", inline="always")
def mass_and_bias(q, qd):
    """(M upper-triangle tuple, H tuple) sharing one evaluation of the trigonometry."""
    t = _trig(q)
    v = _velocity_torque(t, qd)
    g = _gravity(t)
    return _inertia(t), (v[0] + g[0], v[1] + g[1], v[2] + g[2])


@njit(cache=True, error_model="numpy")
def solve_inertia(m, b):
    """x = M^-1 b for M given as its upper-triangle tuple."""
    return _solve_sym3(m, b)


@njit(cache=True, error_model="numpy")
def mass_times(m, v):
    """M v for M given as its upper-triangle tuple."""
    m11, m12, m13, m22, m23, m33 = m
    return (
        m11 * v[0] + m12 * v[1] + m13 * v[2],
        m12 * v[0] + m22 * v[1] + m23 * v[2],
        m13 * v[0] + m23 * v[1] + m33 * v[2],
    )


@njit(cache=True, error_model="numpy")
def nominal_acceleration(q, qd, tau):
    """f(x1, x2, u) = M(q)^-1 (tau - H(q, qd)) in rad/s^2 (paper eq. 6), as a 3-tuple."""
    m, h = mass_and_bias(q, qd)
    return _solve_sym3(m, (tau[0] - h[0], tau[1] - h[1], tau[2] - h[2]))


def warm_up() -> None:
    """Load the compiled tuple interface for float tuples now (numba compiles it, or loads it
    from its cache, at the first call: 10-150 ms).  Nodes call this before their first tick,
    so that the loop never pays it."""
    z = (0.0, 0.0, 0.0)
    m, _ = mass_and_bias(z, z)
    inertia_terms(z)
    bias_torque(z, z)
    solve_inertia(m, z)
    mass_times(m, z)
    nominal_acceleration(z, z, z)


# --- array interface for users, tests and analysis ---------------------------------


def _floats(v):
    """Any 3-sequence (list, tuple, array) as the float tuple the compiled functions take."""
    return tuple(float(x) for x in v)


def inertia_matrix(q) -> np.ndarray:
    """M(q), the 3x3 joint-space inertia matrix in kg*m^2 (symmetric positive definite)."""
    m11, m12, m13, m22, m23, m33 = inertia_terms(_floats(q))
    return np.array([[m11, m12, m13], [m12, m22, m23], [m13, m23, m33]])


def coriolis_matrix(q) -> np.ndarray:
    """B(q), 3x3 in kg*m^2; columns multiply [qd1 qd2, qd1 qd3, qd2 qd3]."""
    b112, b113, b123, b223, _ = _bc_terms(_trig(_floats(q)))
    return np.array([[b112, b113, b123], [0.0, 0.0, b223], [0.0, 0.0, 0.0]])


def centrifugal_matrix(q) -> np.ndarray:
    """C(q), 3x3 in kg*m^2; columns multiply [qd1^2, qd2^2, qd3^2]."""
    b112, b113, b123, b223, c12 = _bc_terms(_trig(_floats(q)))
    return np.array(
        [[0.0, c12, b123 / 2.0], [-b112 / 2.0, 0.0, b223 / 2.0], [-b113 / 2.0, -b223 / 2.0, 0.0]]
    )


def gravity_torque(q) -> np.ndarray:
    """G(q) in N*m: the torque that holds the arm still at q."""
    return np.array(_gravity(_trig(_floats(q))))


def velocity_torque(q, qd) -> np.ndarray:
    """V_m(q, qd) qd = B(q)[qd_i qd_j] + C(q)[qd_i^2] in N*m."""
    return np.array(_velocity_torque(_trig(_floats(q)), _floats(qd)))


def kinetic_energy(q, qd) -> float:
    """0.5 qd^T M(q) qd in J."""
    q, qd = _floats(q), _floats(qd)
    mv = mass_times(inertia_terms(q), qd)
    return 0.5 * (qd[0] * mv[0] + qd[1] * mv[1] + qd[2] * mv[2])


def potential_energy(q) -> float:
    """Gravitational potential energy in J, defined up to a constant so that dU/dq = G(q)."""
    q2, q3 = q[1], q[2]
    s2, c2 = sin(q2), cos(q2)
    s23, c23 = sin(q2 + q3), cos(q2 + q3)
    # dU/dq2 = G1 c2 + G3 s2 + (G2 + G5) s23 + G4 c23,  dU/dq3 = (G2 + G5) s23 + G4 c23
    return G1 * s2 - G3 * c2 - (G2 + G5) * c23 + G4 * s23
