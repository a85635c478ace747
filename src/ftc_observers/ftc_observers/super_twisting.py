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

The observer is pure Python on 3-tuples (a numpy call costs about as much as the whole
per-joint update).
"""

from __future__ import annotations

import math

from puma560_model.akb_model import nominal_acceleration

SCHEMES = ("implicit", "explicit")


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


def _sign(x: float) -> float:
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)


class SuperTwistingObserver:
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
        self._gain_h = None
        self.reset((0.0, 0.0, 0.0))

    def reset(self, y0) -> None:
        """Initial condition of eq. 15: x̂1 = y0 (rad), x̂2 = 0, EOI and its filter at zero."""
        self.y = tuple(float(v) for v in y0)
        self.x1 = self.y
        self.x2 = (0.0, 0.0, 0.0)
        self.z_eq = (0.0, 0.0, 0.0)
        self.z_bar = (0.0, 0.0, 0.0)

    def _filter_gain(self, h: float) -> float:
        if self._gain_h != h:
            self._gain_h = h
            self._gain = 1.0 if self.a == 0.0 else -math.expm1(-h / self.a)
        return self._gain

    def step(self, y_new, u, delta_hat, h: float):
        """Advance from t_{k-1} to t_k = t_{k-1} + h (s).

        ``y_new`` is the measurement at t_k (rad), ``u`` the torque applied over the step
        (N·m), ``delta_hat`` the uncertainty estimate Δ̂ used over the step (rad/s²).
        Returns (x̂1, x̂2, z_eq, z̄) at t_k as 3-tuples.
        """
        y, x1, x2 = self.y, self.x1, self.x2
        f = nominal_acceleration(y, x2, u)
        alpha, lam = self.alpha, self.lam
        n1, n2, zq = [0.0] * 3, [0.0] * 3, [0.0] * 3
        for i in range(3):
            fi = f[i] + delta_hat[i]
            if self._implicit:
                r = y_new[i] - x1[i] - h * x2[i] - h * h * fi
                e, s = implicit_step(r, h, alpha, lam)
                n2[i] = x2[i] + h * (fi + alpha * s)
                n1[i] = y_new[i] - e
            else:
                e = y[i] - x1[i]
                s = _sign(e)
                n1[i] = x1[i] + h * (x2[i] + lam * math.sqrt(abs(e)) * s)
                n2[i] = x2[i] + h * (fi + alpha * s)
            zq[i] = alpha * s
        g = self._filter_gain(h)
        zb = self.z_bar
        self.z_bar = (
            zb[0] + g * (zq[0] - zb[0]),
            zb[1] + g * (zq[1] - zb[1]),
            zb[2] + g * (zq[2] - zb[2]),
        )
        self.y = (float(y_new[0]), float(y_new[1]), float(y_new[2]))
        self.x1, self.x2, self.z_eq = tuple(n1), tuple(n2), tuple(zq)
        return self.x1, self.x2, self.z_eq, self.z_bar
