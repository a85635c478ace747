"""Generalized-momentum residual: the fault detector a practitioner would pick instead.

De Luca & Mattone (ICRA 2003); Haddadin, De Luca & Albu-Schäffer, "Robot Collisions: A
Survey on Detection, Isolation, and Identification", IEEE T-RO 33(6), 2017, Sec. IV.
With p = M(q) q̇ the generalized momentum, the robot's dynamics give

    ṗ = τ + C(q, q̇)ᵀ q̇ − g(q) + τ_ext,   C(q, q̇)ᵀ q̇ = Ṁ(q) q̇ − C(q, q̇) q̇

and the residual (N·m)

    r(t) = K_I ( p(t) − p(0) − ∫₀ᵗ (τ + Cᵀq̇ − g + r) ds )

obeys ṙ = K_I (τ_ext − r): a first-order low-pass of the external/fault torque with
bandwidth K_I (1/s), without the acceleration.  Here τ_ext is everything the nominal AKB
model leaves out: the actuator fault (M(q) β φ for an acceleration fault, the torque for a
torque fault) **and** the plant's uncertainty −Δ'(q, q̇) of eq. 27, which the thresholds
must cover.

Only positions are measured, so q̇ is the super-twisting observer's velocity estimate x̂2
and q the measurement y.  In the AKB model C q̇ + g = H(q, q̇) (``bias_torque``), so
Cᵀq̇ − g = Ṁ q̇ − H; Ṁ q̇ = Σ_j ∂M/∂q_j q̇_j q̇ is the derivative of M along q̇, taken by a
central difference ``(M(q + ε q̇) − M(q − ε q̇)) / (2ε)`` with ε = 1e-6 s (M is smooth
trigonometry; the truncation error is O(ε² |q̇|³), far below the residual's noise).

Discretisation (tick h, τ_k held over [t_k, t_{k+1}] as the plant applies it): the integral
is a left Riemann sum, ``I_{k+1} = I_k + h (τ_k + Ṁq̇_k − H_k + r_k)``, ``r_{k+1} =
K_I (p_{k+1} − p_0 − I_{k+1})``.  This module has no ROS import; the loop over the series is
compiled by numba (``cache=True``), as the plant's model is.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from puma560_model.akb_model import inertia_terms, mass_and_bias, mass_times, solve_inertia
from puma560_model.jit import refresh

#: Default observer gain K_I (1/s): residual bandwidth about 8 Hz.
DEFAULT_GAIN = 50.0
#: Step of the directional central difference of M(q) along q̇ (s).
MDOT_STEP = 1e-6


@njit(cache=True)
def _mdot_qd(q, qd):
    e = MDOT_STEP
    qp = (q[0] + e * qd[0], q[1] + e * qd[1], q[2] + e * qd[2])
    qm = (q[0] - e * qd[0], q[1] - e * qd[1], q[2] - e * qd[2])
    mp, mm = inertia_terms(qp), inertia_terms(qm)
    d = (
        (mp[0] - mm[0]) / (2.0 * e),
        (mp[1] - mm[1]) / (2.0 * e),
        (mp[2] - mm[2]) / (2.0 * e),
        (mp[3] - mm[3]) / (2.0 * e),
        (mp[4] - mm[4]) / (2.0 * e),
        (mp[5] - mm[5]) / (2.0 * e),
    )
    return mass_times(d, qd)


@njit(cache=True)
def residual_series(q, qd, tau, h, gain):
    """r (N x 3, N·m) over series q (rad), qd (rad/s), tau (N·m) sampled every h s."""
    n = q.shape[0]
    r = np.zeros((n, 3))
    if n == 0:
        return r
    m0, _ = mass_and_bias((q[0, 0], q[0, 1], q[0, 2]), (qd[0, 0], qd[0, 1], qd[0, 2]))
    p0 = mass_times(m0, (qd[0, 0], qd[0, 1], qd[0, 2]))
    i0 = i1 = i2 = 0.0
    for k in range(n - 1):
        qk = (q[k, 0], q[k, 1], q[k, 2])
        vk = (qd[k, 0], qd[k, 1], qd[k, 2])
        _, hk = mass_and_bias(qk, vk)
        md = _mdot_qd(qk, vk)
        i0 += h * (tau[k, 0] + md[0] - hk[0] + r[k, 0])
        i1 += h * (tau[k, 1] + md[1] - hk[1] + r[k, 1])
        i2 += h * (tau[k, 2] + md[2] - hk[2] + r[k, 2])
        qn = (q[k + 1, 0], q[k + 1, 1], q[k + 1, 2])
        vn = (qd[k + 1, 0], qd[k + 1, 1], qd[k + 1, 2])
        mn = inertia_terms(qn)
        pn = mass_times(mn, vn)
        r[k + 1, 0] = gain * (pn[0] - p0[0] - i0)
        r[k + 1, 1] = gain * (pn[1] - p0[1] - i1)
        r[k + 1, 2] = gain * (pn[2] - p0[2] - i2)
    return r


@njit(cache=True)
def torque_to_acceleration(q, torque):
    """M(q)⁻¹ torque per sample (N x 3): a torque residual as a joint acceleration (rad/s²)."""
    n = q.shape[0]
    out = np.empty((n, 3))
    for k in range(n):
        m = inertia_terms((q[k, 0], q[k, 1], q[k, 2]))
        a = solve_inertia(m, (torque[k, 0], torque[k, 1], torque[k, 2]))
        out[k, 0], out[k, 1], out[k, 2] = a[0], a[1], a[2]
    return out


@njit(cache=True)
def acceleration_to_torque(q, acc):
    """M(q) acc per sample (N x 3): a fault acceleration (rad/s²) as the torque it takes."""
    n = q.shape[0]
    out = np.empty((n, 3))
    for k in range(n):
        m = inertia_terms((q[k, 0], q[k, 1], q[k, 2]))
        a = mass_times(m, (acc[k, 0], acc[k, 1], acc[k, 2]))
        out[k, 0], out[k, 1], out[k, 2] = a[0], a[1], a[2]
    return out


def residual(y, x2_hat, tau, tick: float, gain: float = DEFAULT_GAIN) -> np.ndarray:
    """The momentum residual (N·m) fed by the measurement y and the velocity estimate x̂2."""
    f = np.ascontiguousarray
    return residual_series(
        f(y, dtype=float), f(x2_hat, dtype=float), f(tau, dtype=float), float(tick), float(gain)
    )


# Cached compiled code of this module that calls into changed modules is compiled anew.
refresh(globals())
