"""Extended-state observer of velocity and lumped disturbance, tuned to the sensor's noise.

Per joint i, the plant seen by the observer is (paper eq. 3, 5)::

    x1' = x2,   x2' = F + d,   d' = (slow)          F = f(x1, x2, u) + Δ̂   (rad/s²)

where d = Δ − Δ̂ + βφ is everything the model and the NN do not explain: the fault plus the
NN's residual.  The extended-state observer (Han, IEEE TIE 2009; bandwidth tuning after
Gao, ACC 2003) estimates (x1, x2, d) from the measured position only.  One step h from
t_{k-1} to t_k (F held over the step, zero-order hold)::

    a    = F + d̂
    x̂1⁻  = x̂1 + h x̂2 + h²/2 a,      x̂2⁻ = x̂2 + h a,      d̂⁻ = d̂
    ν    = y_k − x̂1⁻                                      (innovation, rad)
    (x̂1, x̂2, d̂) = (x̂1⁻, x̂2⁻, d̂⁻) + (l1, l2, l3) ν

The estimation error obeys e⁺ = (I − L C) A e − L v with A the step of the triple integrator,
C = [1 0 0] and v the measurement error.  The gains L place the three eigenvalues of
(I − L C) A at exp(−ω0 h) (Ackermann's formula for the pair (A, C A)), so the error decays
like a critically damped third-order system of bandwidth ω0 (rad/s).

**Matched to the noise.**  The measurement error v (noise σ and quantization r, of std
σ_v = sqrt(σ² + r²/12), puma560_model.sensors) reaches d̂ through −L v; its steady-state
covariance P solves the discrete Lyapunov equation P = Φ P Φᵀ + σ_v² L Lᵀ, Φ = (I − L C) A.
The d̂-noise std σ_d = sqrt(P_33) grows about like σ_v ω0^{5/2} (orders 1 and 2).
The design takes the largest ω0 ≤ ``max_bandwidth`` with σ_d ≤ ``noise_target``
(bisection on ω0): a noise-free sensor gets the full bandwidth, a coarse one a slower but
quiet estimate.  Nothing is differentiated twice: a quantization step enters d̂ through
the gain l3 (8.6e2 1/s² at ω0 = 100 rad/s, order 1; 4.8e3 1/s² at 114 rad/s, order 2)
instead of the 1/h² = 1e6 1/s² of a second difference at 1 kHz.

Unlike the super-twisting observer, the ESO is linear: it has no gain α that a fault must
stay below for the sliding mode to hold, so any fault the torque limits allow keeps x̂2
bounded and is reconstructed (with the lag of bandwidth ω0).

The step, :func:`eso_step`, is compiled (numba) on one state array (:data:`LAYOUT`: y, x̂1,
x̂2, d̂, d̂', n values each) and an n x 4 gain array; numpy designs the gains at
construction.
"""

from __future__ import annotations

import functools
import math

import numpy as np
from numba import njit

from ftc_observers.state import (
    PER_JOINT,
    VELOCITY_LAYOUT,
    Layout,
    VelocityObserverState,
    at,
    floats,
    model_of,
    model_work,
    nominal_into,
    values,
)
from puma560_model.jit import refresh

#: The state array of :func:`eso_step`, n values each: last measurement y (rad), x̂1 (rad),
#: x̂2 (rad/s), d̂ (rad/s²) and d̂' (rad/s³, order 2).
LAYOUT = Layout(*VELOCITY_LAYOUT, ("d", PER_JOINT), ("d1", PER_JOINT))
Y, X1, X2, D, D1 = LAYOUT.offsets("y", "x1", "x2", "d", "d1")
#: Rows of the scratch vectors of :func:`eso_step` (``work``: WORK_ROWS x n).
WORK_ROWS = 2


def state_size(n: int) -> int:
    """Length of the state array for n joints (5 n)."""
    return LAYOUT.size_for(n)


def _step_matrix(order: int, h: float) -> np.ndarray:
    """Exact step of the chain x1' = x2, x2' = d1, d1' = d2, ... (order disturbance states)."""
    n = order + 2
    a = np.zeros((n, n))
    for i in range(n):
        for j in range(i, n):
            a[i, j] = h ** (j - i) / math.factorial(j - i)
    return a


def eso_gains(bandwidth: float, h: float, order: int = 1) -> tuple:
    """Gains L placing every eigenvalue of (I − L C) A at exp(−bandwidth h) (order + 2)."""
    a = _step_matrix(order, h)
    n = a.shape[0]
    c = np.eye(1, n) @ a  # the innovation is on the predicted position
    obs = np.vstack([c @ np.linalg.matrix_power(a, k) for k in range(n)])
    p = math.exp(-bandwidth * h)
    phi_a = np.linalg.matrix_power(a - p * np.eye(n), n)
    gain = phi_a @ np.linalg.solve(obs, np.eye(n)[:, -1])
    return tuple(float(x) for x in gain)


def _closed_loop(gains, h: float) -> np.ndarray:
    n = len(gains)
    a = _step_matrix(n - 2, h)
    lv = np.array(gains).reshape(n, 1)
    return (np.eye(n) - lv @ np.eye(1, n)) @ a


def _stationary_covariance(a: np.ndarray, b: np.ndarray, var: float) -> np.ndarray:
    """P = A P Aᵀ + var · b bᵀ (x⁺ = A x + b v, v white of variance var), by doubling."""
    p = var * np.outer(b, b)
    f = a
    for _ in range(60):  # P_{2n} = P_n + F P_n Fᵀ, F = A^n: converges quadratically
        p = p + f @ p @ f.T
        f = f @ f
        if not np.any(np.abs(f) > 1e-30):
            break
    return p


def error_covariance(gains, h: float, noise_std: float) -> np.ndarray:
    """Steady-state covariance of the ESO error under white measurement error (rad, rad/s,
    rad/s², ...): P = Φ P Φᵀ + σ_v² L Lᵀ."""
    return _stationary_covariance(_closed_loop(gains, h), np.array(gains), noise_std**2)


@functools.lru_cache(maxsize=1024)
def disturbance_noise(bandwidth: float, h: float, noise_std: float, order: int = 1) -> tuple:
    """(σ_d, σ_Δd): std of d̂ and of its one-step increment due to the measurement error."""
    g = eso_gains(bandwidth, h, order)
    p = error_covariance(g, h, noise_std)
    phi = _closed_loop(g, h)
    # e⁺ = Φ e − L v: var(e⁺_3 − e_3) = 2 P33 − 2 (Φ P)_33 (v independent of e).
    inc = 2.0 * p[2, 2] - 2.0 * (phi @ p)[2, 2]
    return math.sqrt(max(p[2, 2], 0.0)), math.sqrt(max(inc, 0.0))


@functools.lru_cache(maxsize=1024)
def filtered_disturbance_noise(
    bandwidth: float, h: float, noise_std: float, order: int, time_constant: float
) -> tuple:
    """(σ̄_d, σ̄_Δd): std of the low-passed d̂ and of its one-step increment due to the
    measurement error, for the filter d̄_k = d̄_{k-1} + c (d̂_k − d̄_{k-1}), c = 1 − e^{−h/T}.

    The ESO error e and the filter's error f form one linear system driven by the same
    white measurement error v: e⁺ = Φ e − L v, f⁺ = (1 − c) f + c (Φ e − L v)_3, whose
    stationary covariance gives both stds.
    """
    g = eso_gains(bandwidth, h, order)
    n = len(g)
    phi = _closed_loop(g, h)
    c = 1.0 - math.exp(-h / time_constant)
    a = np.zeros((n + 1, n + 1))
    a[:n, :n] = phi
    a[n, :n] = c * phi[2, :]
    a[n, n] = 1.0 - c
    b = np.concatenate([-np.array(g), [-c * g[2]]])
    p = _stationary_covariance(a, b, noise_std * noise_std)
    inc = 2.0 * p[n, n] - 2.0 * (a @ p)[n, n]
    return math.sqrt(max(p[n, n], 0.0)), math.sqrt(max(inc, 0.0))


@functools.lru_cache(maxsize=256)
def design_bandwidth(
    h: float, noise_std: float, noise_target: float, max_bandwidth: float, order: int = 1
):
    """Largest ω0 ≤ max_bandwidth (rad/s) with σ_d(ω0) ≤ noise_target (rad/s²) (cached: a
    bisection of 60 Lyapunov solutions, the same for every run with this sensor)."""
    if noise_std <= 0.0:
        return float(max_bandwidth)
    if disturbance_noise(max_bandwidth, h, noise_std, order)[0] <= noise_target:
        return float(max_bandwidth)
    lo, hi = 1e-3, float(max_bandwidth)
    for _ in range(60):
        mid = math.sqrt(lo * hi)
        if disturbance_noise(mid, h, noise_std, order)[0] <= noise_target:
            lo = mid
        else:
            hi = mid
    return lo


@njit(cache=True, error_model="numpy")
def eso_step(s, gains, model, mw, work, y_new, u, delta_hat, h):
    """Advance the state ``s`` t_{k-1} -> t_k with y_k (rad), torque u (N·m) and Δ̂ (rad/s²)
    held over the step of h (s), arrays of n; ``gains``: (l1, l2, l3, l4) per joint (n x 4,
    l4 = 0 for order 1); ``model``: the arm of f; ``mw`` (``state.model_work``) and ``work``
    (WORK_ROWS x n) scratch.  Returns (x̂1, x̂2, d̂) at t_k: views of ``s``."""
    n = y_new.shape[0]
    oy, o1, o2, od, o3 = at(Y, n), at(X1, n), at(X2, n), at(D, n), at(D1, n)
    f = work[0]
    nominal_into(f, model, s[o1 : o1 + n], s[o2 : o2 + n], u, mw, work[1])
    hh = 0.5 * h * h
    h3 = hh * h / 3.0
    for i in range(n):
        x1, x2, d, d1 = s[o1 + i], s[o2 + i], s[od + i], s[o3 + i]
        a = f[i] + delta_hat[i] + d
        p1 = x1 + h * x2 + hh * a + h3 * d1
        p2 = x2 + h * a + hh * d1
        pd = d + h * d1
        nu = y_new[i] - p1
        s[o1 + i] = p1 + gains[i, 0] * nu
        s[o2 + i] = p2 + gains[i, 1] * nu
        s[od + i] = pd + gains[i, 2] * nu
        s[o3 + i] = d1 + gains[i, 3] * nu
        s[oy + i] = y_new[i]
    return s[o1 : o1 + n], s[o2 : o2 + n], s[od : od + n]


class ExtendedStateObserver(VelocityObserverState):
    """The observer of the module docstring for the n joints.

    Parameters
    ----------
    bandwidths : n floats
        ω0 per joint (rad/s); their number is the arm's joint count.
    h : float
        Design step (s); a step of another length recomputes the gains.
    order : {1, 2}
        Disturbance states: 1 models d as constant over the observer's horizon (d' = 0),
        2 as a ramp (d'' = 0; a second state d1 = d'), which removes the steady lag
        3 d'/ω0 of order 1 on a drifting fault at the price of more noise in d̂.
    model : arm_model.dynamics.Dynamics or str or None
        The arm of f(x1, x2, u) (or its robot name); None: the paper preset, puma560_3dof.
    """

    def __init__(self, bandwidths, h: float, order: int = 1, model=None):
        self.bandwidths = tuple(float(b) for b in bandwidths)
        self.model, self.n = model_of(model)
        if len(self.bandwidths) != self.n:
            raise ValueError(
                f"ESO bandwidths must have {self.n} values (one per joint), "
                f"got {len(self.bandwidths)}"
            )
        if order not in (1, 2):
            raise ValueError(f"ESO order must be 1 or 2, got {order!r}")
        if not all(b > 0.0 and b * h < 2.0 for b in self.bandwidths):
            raise ValueError(f"ESO bandwidths must be in (0, 2/h), got {self.bandwidths}")
        self.order = order
        self.gains = np.zeros((self.n, 4))
        self._gain_h = None
        self.state = np.zeros(state_size(self.n))
        self.model_work = model_work(self.n)
        self.work = np.zeros((WORK_ROWS, self.n))
        self.set_step(h)
        self.reset(np.zeros(self.n))

    def set_step(self, h: float) -> np.ndarray:
        """The gains (n x 4) for a step of h (s), recomputed only when h changes."""
        if self._gain_h != h:
            self._gain_h = h
            for i, b in enumerate(self.bandwidths):
                g = eso_gains(b, h, self.order)
                self.gains[i, :] = tuple(g) + (0.0,) * (4 - len(g))
        return self.gains

    # reset(y0): x̂1 = y0 (rad), x̂2 = 0, d̂ = 0 (and d̂' = 0).
    d = property(lambda self: values(self.state, D, self.n), doc="d̂ (rad/s²)")
    d1 = property(lambda self: values(self.state, D1, self.n), doc="d̂' (rad/s³)")

    def step(self, y_new, u, delta_hat, h: float):
        """Advance t_{k-1} -> t_k with y_k (rad), torque u (N·m) and Δ̂ (rad/s²) held over
        the step (n values each).  Returns (x̂1, x̂2, d̂) at t_k as tuples of n."""
        n = self.n
        eso_step(
            self.state,
            self.set_step(float(h)),
            self.model,
            self.model_work,
            self.work,
            floats(y_new, n, "y_new"),
            floats(u, n, "u"),
            floats(delta_hat, n, "delta_hat"),
            float(h),
        )
        return self.x1, self.x2, self.d


# Cached compiled code of this module that calls into changed modules is compiled anew.
refresh(globals())
