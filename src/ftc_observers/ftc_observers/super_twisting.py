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
array (layout :data:`LAYOUT`: y, x̂1, x̂2, z_eq, z̄, n values each); the
observer node and the headless loop of ``ftc_analysis`` call this one function.
"""

from __future__ import annotations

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

SCHEMES = ("implicit", "explicit")
#: The state array of :func:`sto_step`, n values each: the last measurement y (rad),
#: x̂1 (rad), x̂2 (rad/s), z_eq and z̄ (rad/s²).
LAYOUT = Layout(*VELOCITY_LAYOUT, ("z_eq", PER_JOINT), ("z_bar", PER_JOINT))
Y, X1, X2, Z_EQ, Z_BAR = LAYOUT.offsets("y", "x1", "x2", "z_eq", "z_bar")
#: Rows of the scratch vectors of :func:`sto_step` (``work``: WORK_ROWS x n).
WORK_ROWS = 2


def state_size(n: int) -> int:
    """Length of the state array for n joints (5 n)."""
    return LAYOUT.size_for(n)


@njit(cache=True, error_model="numpy")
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


@njit(cache=True, error_model="numpy")
def _sign(x: float) -> float:
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)


@njit(cache=True, error_model="numpy")
def filter_gain(h: float, a: float) -> float:
    """Gain of the exact discretization of eq. 21 over h (s): 1 - exp(-h/a); 1 for a = 0."""
    return 1.0 if a == 0.0 else -math.expm1(-h / a)


@njit(cache=True, error_model="numpy")
def sto_step(s, model, mw, work, y_new, u, delta_hat, h, alpha, lam, a, implicit):
    """Advance the state ``s`` (offsets Y..Z_BAR) from t_{k-1} to t_k = t_{k-1} + h (s).

    ``model``: the arm (``arm_model.dynamics.Dynamics``) of f(x1, x2, u); ``mw``
    (``state.model_work``) and ``work`` (WORK_ROWS x n) scratch; ``y_new``: measurement at
    t_k (rad); ``u``: torque over the step (N·m); ``delta_hat``: Δ̂ over the step (rad/s²),
    arrays of n; ``alpha``, ``lam``: gains of eq. 15; ``a``: eq. 21's time constant (s);
    ``implicit``: the set-valued scheme (else explicit Euler).
    Returns (x̂1, x̂2, z_eq, z̄) at t_k: views of ``s``.
    """
    n = y_new.shape[0]
    oy, o1, o2, oz, ob = at(Y, n), at(X1, n), at(X2, n), at(Z_EQ, n), at(Z_BAR, n)
    f = work[0]
    nominal_into(f, model, s[oy : oy + n], s[o2 : o2 + n], u, mw, work[1])
    g = filter_gain(h, a)
    for i in range(n):
        fi = f[i] + delta_hat[i]
        x1, x2 = s[o1 + i], s[o2 + i]
        if implicit:
            r = y_new[i] - x1 - h * x2 - h * h * fi
            e, sg = implicit_step(r, h, alpha, lam)
            s[o2 + i] = x2 + h * (fi + alpha * sg)
            s[o1 + i] = y_new[i] - e
        else:
            e = s[oy + i] - x1
            sg = _sign(e)
            s[o1 + i] = x1 + h * (x2 + lam * math.sqrt(abs(e)) * sg)
            s[o2 + i] = x2 + h * (fi + alpha * sg)
        s[oz + i] = alpha * sg
        zb = s[ob + i]
        s[ob + i] = zb + g * (s[oz + i] - zb)
        s[oy + i] = y_new[i]
    return s[o1 : o1 + n], s[o2 : o2 + n], s[oz : oz + n], s[ob : ob + n]


class SuperTwistingObserver(VelocityObserverState):
    """Velocity observer and equivalent output injection for the n joints (eq. 15-21).

    Parameters
    ----------
    alpha, lam : float
        Sliding gains α (rad/s²) and λ (rad^½/s) of eq. 15 (paper: 12 and 8).
    filter_time_constant : float
        a of eq. 21 (s); 0 disables the filter (z̄ = z_eq).
    scheme : {'implicit', 'explicit'}
        Discretization, see the module docstring.
    model : arm_model.dynamics.Dynamics or str or None
        The arm of f(x1, x2, u) (or its robot name); None: the paper preset, puma560_3dof.
    """

    def __init__(
        self,
        alpha: float = 12.0,
        lam: float = 8.0,
        filter_time_constant: float = 0.002,
        scheme: str = "implicit",
        model=None,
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
        self.model, self.n = model_of(model)
        self.state = np.zeros(state_size(self.n))
        self.model_work = model_work(self.n)
        self.work = np.zeros((WORK_ROWS, self.n))
        self.reset(np.zeros(self.n))

    # reset(y0): the initial condition of eq. 15, x̂1 = y0 (rad), x̂2 = 0, EOI and filter 0.
    z_eq = property(lambda self: values(self.state, Z_EQ, self.n), doc="z_eq (rad/s²)")
    z_bar = property(lambda self: values(self.state, Z_BAR, self.n), doc="z̄ (rad/s²)")

    def step(self, y_new, u, delta_hat, h: float):
        """Advance from t_{k-1} to t_k = t_{k-1} + h (s).

        ``y_new`` is the measurement at t_k (rad), ``u`` the torque applied over the step
        (N·m), ``delta_hat`` the uncertainty estimate Δ̂ used over the step (rad/s²), n
        values each.  Returns (x̂1, x̂2, z_eq, z̄) at t_k as tuples of n.
        """
        n = self.n
        sto_step(
            self.state,
            self.model,
            self.model_work,
            self.work,
            floats(y_new, n, "y_new"),
            floats(u, n, "u"),
            floats(delta_hat, n, "delta_hat"),
            float(h),
            self.alpha,
            self.lam,
            self.a,
            self._implicit,
        )
        return self.x1, self.x2, self.z_eq, self.z_bar


# Cached compiled code of this module that calls into changed modules is compiled anew.
refresh(globals())
