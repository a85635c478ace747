"""Generalized-momentum residual: the fault detector a practitioner would pick instead.

De Luca & Mattone (ICRA 2003); Haddadin, De Luca & Albu-Schäffer, "Robot Collisions: A
Survey on Detection, Isolation, and Identification", IEEE T-RO 33(6), 2017, Sec. IV.
With p = M(q) q̇ the generalized momentum, the robot's dynamics give

    ṗ = τ + C(q, q̇)ᵀ q̇ − g(q) + τ_ext,   C(q, q̇)ᵀ q̇ = Ṁ(q) q̇ − C(q, q̇) q̇

and the residual (N·m)

    r(t) = K_I ( p(t) − p(0) − ∫₀ᵗ (τ + Cᵀq̇ − g + r) ds )

obeys ṙ = K_I (τ_ext − r): a first-order low-pass of the external/fault torque with
bandwidth K_I (1/s), without the acceleration.  Here τ_ext is everything the nominal model
(:mod:`arm_model.dynamics`: the AKB closed form on the PUMA preset, CRBA/RNEA of the URDF on
any other arm of n joints) leaves out: the actuator fault (M(q) β φ for an acceleration
fault, the torque for a torque fault) **and** the plant's uncertainty −Δ'(q, q̇) of eq. 27,
which the thresholds must cover.

Only positions are measured, so q̇ is the super-twisting observer's velocity estimate x̂2
and q the measurement y.  C q̇ + g = H(q, q̇) (``dynamics.bias_into``), so
Cᵀq̇ − g = Ṁ q̇ − H; Ṁ q̇ = Σ_j ∂M/∂q_j q̇_j q̇ is the derivative of M along q̇, taken by a
central difference ``(M(q + ε q̇) − M(q − ε q̇)) / (2ε)`` with ε = 1e-6 s (M is smooth
trigonometry; the truncation error is O(ε² |q̇|³), far below the residual's noise).

Discretisation (tick h, τ_k held over [t_k, t_{k+1}] as the plant applies it): the integral
is a left Riemann sum, ``I_{k+1} = I_k + h (τ_k + Ṁq̇_k − H_k + r_k)``, ``r_{k+1} =
K_I (p_{k+1} − p_0 − I_{k+1})``.  This module has no ROS import; the loop over the series is
compiled by numba (``cache=True``), as the plant's model is.  Series are N x n arrays;
``model`` is the robot's :class:`arm_model.dynamics.Dynamics` (default: the PUMA preset).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from arm_model import dynamics as dyn
from puma560_model.jit import refresh

#: Default observer gain K_I (1/s): residual bandwidth about 8 Hz.
DEFAULT_GAIN = 50.0
#: Step of the directional central difference of M(q) along q̇ (s).
MDOT_STEP = 1e-6


@njit(cache=True, error_model="numpy")
def _mdot_qd(out, model, q, qd, qp, mp, mm):
    """Ṁ(q) q̇ into ``out`` (work: ``qp`` n, ``mp``, ``mm`` n x n; ``mp`` ends as Ṁ)."""
    e = MDOT_STEP
    n = q.shape[0]
    for i in range(n):
        qp[i] = q[i] + e * qd[i]
    dyn.mass_matrix_into(mp, model, qp)
    for i in range(n):
        qp[i] = q[i] - e * qd[i]
    dyn.mass_matrix_into(mm, model, qp)
    for i in range(n):
        for j in range(n):
            mp[i, j] = (mp[i, j] - mm[i, j]) / (2.0 * e)
    return dyn.mass_times_into(out, mp, qd)


@njit(cache=True, error_model="numpy")
def residual_series(model, q, qd, tau, h, gain):
    """r (N x n, N·m) over series q (rad), qd (rad/s), tau (N·m), N x n, sampled every h s."""
    N, n = q.shape
    r = np.zeros((N, n))
    if N == 0:
        return r
    m = np.empty((n, n))
    mm = np.empty((n, n))
    hk, md, p0, pn, qp, integral = (np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n),
                                     np.zeros(n), np.zeros(n))  # fmt: skip
    dyn.mass_and_bias_into(m, hk, model, q[0], qd[0])
    dyn.mass_times_into(p0, m, qd[0])
    for k in range(N - 1):
        dyn.mass_and_bias_into(m, hk, model, q[k], qd[k])
        _mdot_qd(md, model, q[k], qd[k], qp, m, mm)
        for i in range(n):
            integral[i] += h * (tau[k, i] + md[i] - hk[i] + r[k, i])
        dyn.mass_matrix_into(m, model, q[k + 1])
        dyn.mass_times_into(pn, m, qd[k + 1])
        for i in range(n):
            r[k + 1, i] = gain * (pn[i] - p0[i] - integral[i])
    return r


@njit(cache=True, error_model="numpy")
def _torque_to_acceleration(model, q, torque):
    N, n = q.shape
    out = np.empty((N, n))
    m, work = np.empty((n, n)), np.empty((n, n))
    for k in range(N):
        dyn.mass_matrix_into(m, model, q[k])
        dyn.solve_into(out[k], m, torque[k], work)
    return out


@njit(cache=True, error_model="numpy")
def _acceleration_to_torque(model, q, acc):
    N, n = q.shape
    out = np.empty((N, n))
    m = np.empty((n, n))
    for k in range(N):
        dyn.mass_matrix_into(m, model, q[k])
        dyn.mass_times_into(out[k], m, acc[k])
    return out


def _model(model):
    return dyn.load() if model is None else model


def _series(a):
    return np.ascontiguousarray(a, dtype=float)


def torque_to_acceleration(q, torque, model=None):
    """M(q)⁻¹ torque per sample (N x n): a torque residual as a joint acceleration (rad/s²)."""
    return _torque_to_acceleration(_model(model), _series(q), _series(torque))


def acceleration_to_torque(q, acc, model=None):
    """M(q) acc per sample (N x n): a fault acceleration (rad/s²) as the torque it takes."""
    return _acceleration_to_torque(_model(model), _series(q), _series(acc))


def residual(y, x2_hat, tau, tick: float, gain: float = DEFAULT_GAIN, model=None) -> np.ndarray:
    """The momentum residual (N·m) fed by the measurement y and the velocity estimate x̂2
    (N x n series; ``model``: the robot's ``arm_model.dynamics.Dynamics``, default the PUMA
    preset)."""
    f = _series
    return residual_series(_model(model), f(y), f(x2_hat), f(tau), float(tick), float(gain))


# Cached compiled code of this module that calls into changed modules is compiled anew.
refresh(globals())
