"""Super-twisting (second-order sliding mode) velocity observer and its EOI (paper eq. 15-21).

Per joint i, with the estimation error e = x1 - x̂1 (rad)::

    x̂1' = x̂2 + λ |e|^½ sign(e)                          (eq. 15, rad/s)
    x̂2' = f(x1, x̂2, u) + Δ̂ + α sign(e)                  (eq. 15, rad/s²)
    z_eq = α sign(e)                                     (eq. 20, rad/s²)
    a z̄' + z̄ = z_eq                                      (eq. 21, rad/s²)

Two discretizations over one step h (s) from t_{k-1} to t_k:

``explicit``
    Forward Euler with sign(), as the paper's equations read: the error and the drift are
    those at t_{k-1}.  At h = 1 ms and a = 2 ms, z_eq switches between ±α and the filtered
    EOI keeps a ripple of the order of α.

``implicit``
    The set-valued (implicit Euler) discretization of Acary & Brogliato (2010) and
    Brogliato, Polyakov & Efimov (IEEE TAC 2020): the sign is taken at the new error e⁺,
    sign(0) being the whole interval [-1, 1].  With F = f(y, x̂2, u) + Δ̂ at t_{k-1} and the
    new measurement y⁺, the step must satisfy::

        e⁺ + h λ |e⁺|^½ s + h² α s = r,   r = y⁺ - x̂1 - h x̂2 - h² F,   s ∈ Sign(e⁺)

    If |r| ≤ h²α the unique solution is e⁺ = 0, s = r / (h²α) ∈ [-1, 1] (the discrete
    sliding mode, reached exactly); otherwise s = sign(r) and z = |e⁺|^½ is the positive root
    of z² + hλ z + h²α - |r| = 0.  Then x̂2⁺ = x̂2 + h (F + α s), x̂1⁺ = y⁺ - e⁺ and
    z_eq = α s: the EOI is a continuous, chattering-free function of the data.

The low-pass filter of eq. 21 is discretized exactly for a piecewise-constant input:
z̄⁺ = z̄ + (1 - exp(-h/a)) (z_eq - z̄).

The step, :func:`sto_step`, is compiled (numba) and keeps the observer's state in one
array (layout: ``Y``, ``X1``, ``X2``, ``Z_EQ``, ``Z_BAR`` offsets, 3 values each); the
observer node and the headless loop of ``ftc_analysis`` call this one function.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ftc_observers.state import X1, X2, VelocityObserverState, Y, floats3, triple
from puma560_model.akb_model import nominal_acceleration
from puma560_model.jit import refresh

SCHEMES = ("implicit", "explicit")
#: Offsets in the state array of :func:`sto_step`: the last measurement y (rad), x̂1 (rad),
#: x̂2 (rad/s), z_eq and z̄ (rad/s²).
Z_EQ, Z_BAR = 9, 12
STATE_SIZE = 15


@njit(cache=True)
def implicit_step(r: float, h: float, alpha: float, lam: float):
    """Solve e + hλ|e|^½ s + h²α s = r, s ∈ Sign(e) for (e, s) (one joint, rad and 1).

    >>> implicit_step(1e-6, 1e-3, 12.0, 8.0)       # inside the sliding set: e = 0
    (0.0, 0.08333333333333333)
    """
    h2a = h * h * alpha
    ar = abs(r)
    if ar <= h2a:
        return 0.0, r / h2a
    hl = h * lam
    z = 0.5 * (-hl + math.sqrt(hl * hl + 4.0 * (ar - h2a)))
    s = 1.0 if r > 0.0 else -1.0
    return s * z * z, s


@njit(cache=True)
def _sign(x: float) -> float:
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)


@njit(cache=True)
def filter_gain(h: float, a: float) -> float:
    """Gain of the exact discretization of eq. 21 over h (s): 1 - exp(-h/a); 1 for a = 0."""
    return 1.0 if a == 0.0 else -math.expm1(-h / a)


@njit(cache=True)
def sto_step(s, y_new, u, delta_hat, h, alpha, lam, a, implicit):
    """Advance the state ``s`` (offsets Y..Z_BAR) from t_{k-1} to t_k = t_{k-1} + h (s).

    ``y_new``: measurement at t_k (rad); ``u``: torque over the step (N·m); ``delta_hat``:
    Δ̂ over the step (rad/s²); ``alpha``, ``lam``: gains of eq. 15; ``a``: eq. 21's time
    constant (s); ``implicit``: the set-valued scheme (else explicit Euler).
    Returns (x̂1, x̂2, z_eq, z̄) at t_k as 3-tuples.
    """
    f = nominal_acceleration((s[Y], s[Y + 1], s[Y + 2]), (s[X2], s[X2 + 1], s[X2 + 2]), u)
    g = filter_gain(h, a)
    for i in range(3):
        fi = f[i] + delta_hat[i]
        x1, x2 = s[X1 + i], s[X2 + i]
        if implicit:
            r = y_new[i] - x1 - h * x2 - h * h * fi
            e, sg = implicit_step(r, h, alpha, lam)
            s[X2 + i] = x2 + h * (fi + alpha * sg)
            s[X1 + i] = y_new[i] - e
        else:
            e = s[Y + i] - x1
            sg = _sign(e)
            s[X1 + i] = x1 + h * (x2 + lam * math.sqrt(abs(e)) * sg)
            s[X2 + i] = x2 + h * (fi + alpha * sg)
        s[Z_EQ + i] = alpha * sg
        zb = s[Z_BAR + i]
        s[Z_BAR + i] = zb + g * (s[Z_EQ + i] - zb)
        s[Y + i] = y_new[i]
    return (
        (s[X1], s[X1 + 1], s[X1 + 2]),
        (s[X2], s[X2 + 1], s[X2 + 2]),
        (s[Z_EQ], s[Z_EQ + 1], s[Z_EQ + 2]),
        (s[Z_BAR], s[Z_BAR + 1], s[Z_BAR + 2]),
    )


class SuperTwistingObserver(VelocityObserverState):
    """Velocity observer and equivalent output injection for the 3 joints (eq. 15-21).

    Parameters
    ----------
    alpha, lam : float
        Sliding gains α (rad/s²) and λ (rad^½/s) of eq. 15 (paper: 12 and 8).
    filter_time_constant : float
        a of eq. 21 (s); 0 disables the filter (z̄ = z_eq).
    scheme : {'implicit', 'explicit'}
        Discretization, see the module docstring.
    """

    def __init__(
        self,
        alpha: float = 12.0,
        lam: float = 8.0,
        filter_time_constant: float = 0.002,
        scheme: str = "implicit",
    ):
        if scheme not in SCHEMES:
            raise ValueError(f"scheme must be one of {SCHEMES}, got {scheme!r}")
        if not (alpha > 0.0 and lam > 0.0):
            raise ValueError("alpha and lambda must be > 0")
        if not filter_time_constant >= 0.0:
            raise ValueError("filter_time_constant must be >= 0")
        self.alpha, self.lam, self.a = float(alpha), float(lam), float(filter_time_constant)
        self.scheme = scheme
        self._implicit = scheme == "implicit"
        self.state = np.zeros(STATE_SIZE)
        self.reset((0.0, 0.0, 0.0))

    # reset(y0): the initial condition of eq. 15, x̂1 = y0 (rad), x̂2 = 0, EOI and filter 0.
    z_eq = property(lambda self: triple(self.state, Z_EQ), doc="z_eq (rad/s²)")
    z_bar = property(lambda self: triple(self.state, Z_BAR), doc="z̄ (rad/s²)")

    def step(self, y_new, u, delta_hat, h: float):
        """Advance from t_{k-1} to t_k = t_{k-1} + h (s).

        ``y_new`` is the measurement at t_k (rad), ``u`` the torque applied over the step
        (N·m), ``delta_hat`` the uncertainty estimate Δ̂ used over the step (rad/s²).
        Returns (x̂1, x̂2, z_eq, z̄) at t_k as 3-tuples.
        """
        return sto_step(
            self.state,
            floats3(y_new),
            floats3(u),
            floats3(delta_hat),
            float(h),
            self.alpha,
            self.lam,
            self.a,
            self._implicit,
        )


# Cached compiled code of this module that calls into changed modules is compiled anew.
refresh(globals())
