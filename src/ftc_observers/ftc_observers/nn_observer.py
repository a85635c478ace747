"""Neural-network uncertainty observer (paper eq. 7-14).

Three-layer network with n_h sigmoid hidden units and a linear output per joint::

    x̄ = [x1 / s_q, x2 / s_v, u / s_u, 1]          (10 inputs: scaled, plus a bias)
    σ = 1 / (1 + exp(-V̂ x̄)),  σ̄ = [σ - ½, 1]      (n_h hidden units plus an output bias)
    U = Ŵ σ̄                                       (eq. 9, rad/s²)

The hidden outputs are centred (σ - ½): the same function class as [σ, 1] (the output
bias absorbs ½ΣŴ), but the features no longer share a large common mode, which made the
gradient follow the current value of Δ through the bias direction instead of learning
its shape (measured: relative RMS error after freezing about 0.9 uncentred against
0.1-0.5 centred, joint 3 / joints 1-2, k = 3, 100 s of learning).

Observer state ω (rad/s), A = -diag(k)::

    ω' = A (ω - x2) + f(x1, ω, u) + U              (eq. 8)

Learning (eq. 10-11), J = ½ ω̃ᵀω̃, ω̃ = x2 - ω, with the static approximation of
Abdollahi, Talebi & Patel (IEEE T-Mech 2006), ∂ω̃/∂U ≈ A⁻¹ (from 0 = Aω̃ + Δ - U), so
∂J/∂U = A⁻ᵀω̃ = -ω̃/k and::

    Ŵ' =  ρ1 (ω̃/k) σ̄ᵀ                     - ρ2 ‖ω̃‖ Ŵ
    V̂' =  ρ3 [σ(1-σ) ⊙ Ŵ_σᵀ (ω̃/k)] x̄ᵀ      - ρ4 ‖ω̃‖ V̂

(Ŵ_σ: Ŵ without its bias column).  ω̃ > 0 means Δ > U, and the update raises U: the
learning reduces ω̃.  After the learning phase the weights are frozen as W0, V0 and
Δ̂ = W0 σ(V0 x̄) (eq. 13-14).  The paper feeds the measured velocity x2; this system
measures positions only, so the pipeline passes the super-twisting estimate x̂2.

All updates are forward Euler over the graph step h.
"""

from __future__ import annotations

import math

import numpy as np

from puma560_model.akb_model import nominal_acceleration

N_INPUTS = 10  # 3 positions, 3 velocities, 3 torques, bias
WEIGHTS_FORMAT = 1  # version of the .npz layout


class NNUncertaintyObserver:
    """Eq. 8-14 for the 3 joints.

    Parameters
    ----------
    hidden : int
        Number of sigmoid hidden units (paper: 20).
    k : 3 floats
        Observer gains k_i > 0 of A = -diag(k) (1/s).
    rho : 4 floats
        ρ1..ρ4 of eq. 10-11 (paper: 5, 0.03, 5, 0.03).
    input_scale : 3 floats
        s_q (rad), s_v (rad/s), s_u (N·m) dividing the inputs.
    init_scale : float
        V̂(0) entries are uniform in [-init_scale, init_scale]; Ŵ(0) = 0 (Δ̂ = 0 at start).
    seed : int
        Seed of the V̂(0) generator.
    """

    def __init__(
        self,
        hidden: int = 20,
        k=(3.0, 3.0, 3.0),
        rho=(5.0, 0.03, 5.0, 0.03),
        input_scale=(0.5, 0.5, 50.0),
        init_scale: float = 3.0,
        seed: int = 0,
    ):
        if hidden < 1:
            raise ValueError("hidden must be >= 1")
        if len(k) != 3 or min(k) <= 0.0:
            raise ValueError("k must be 3 gains > 0")
        if len(rho) != 4 or min(rho) < 0.0:
            raise ValueError("rho must be 4 numbers >= 0")
        if len(input_scale) != 3 or min(input_scale) <= 0.0:
            raise ValueError("input_scale must be 3 numbers > 0")
        self.hidden = int(hidden)
        self.k = tuple(float(v) for v in k)
        self.rho = tuple(float(v) for v in rho)
        self.input_scale = tuple(float(v) for v in input_scale)
        self.init_scale = float(init_scale)
        self.seed = int(seed)
        self._inv_k = np.array([1.0 / v for v in self.k])
        self._inv_s = np.repeat(1.0 / np.array(self.input_scale), 3)
        self.init_weights()
        self.reset((0.0, 0.0, 0.0))

    def init_weights(self) -> None:
        rng = np.random.default_rng(self.seed)
        self.V = rng.uniform(-self.init_scale, self.init_scale, (self.hidden, N_INPUTS))
        self.W = np.zeros((3, self.hidden + 1))

    def reset(self, omega0) -> None:
        """ω(0) (rad/s); the weights are kept."""
        self.omega = tuple(float(v) for v in omega0)
        self._xbar = np.empty(N_INPUTS)
        self._xbar[9] = 1.0
        self._sbar = np.ones(self.hidden + 1)
        self._sig = np.full(self.hidden, 0.5)

    def output(self, x1, x2, u):
        """Δ̂ = Ŵ σ̄(V̂ x̄) (eq. 9/14, rad/s²) as a 3-tuple; keeps x̄ and σ for :meth:`learn`."""
        xb = self._xbar
        xb[0:3], xb[3:6], xb[6:9] = x1, x2, u
        xb[0:9] *= self._inv_s
        sig = self._sig
        np.negative(self.V @ xb, out=sig)
        np.exp(sig, out=sig)
        sig += 1.0
        np.reciprocal(sig, out=sig)
        s = self._sbar
        np.subtract(sig, 0.5, out=s[:-1])
        return tuple((self.W @ s).tolist())

    def step_state(self, x1, x2, u, U, h: float):
        """Euler step of eq. 8 over h (s) with the output U used over the step; returns ω⁺."""
        w = self.omega
        f = nominal_acceleration(x1, w, u)
        k = self.k
        self.omega = tuple(w[i] + h * (-k[i] * (w[i] - x2[i]) + f[i] + U[i]) for i in range(3))
        return self.omega

    def learn(self, omega_err, h: float) -> None:
        """Euler step of eq. 10-11 over h (s), ω̃ = x2 - ω (rad/s), at the x̄ of :meth:`output`."""
        g = np.array(omega_err) * self._inv_k  # -∂J/∂U
        norm = math.sqrt(sum(e * e for e in omega_err))
        r1, r2, r3, r4 = self.rho
        s, sig = self._sbar, self._sig
        back = sig * (1.0 - sig) * (self.W[:, :-1].T @ g)  # -∂J/∂(V̂ x̄)
        self.W *= 1.0 - h * r2 * norm
        self.W += (h * r1) * np.outer(g, s)
        self.V *= 1.0 - h * r4 * norm
        self.V += (h * r3) * np.outer(back, self._xbar)

    # --- persistence ------------------------------------------------------------------
    def save(self, path) -> None:
        """Write W, V and the layout they belong to as a numpy .npz file."""
        np.savez(
            path,
            format=WEIGHTS_FORMAT,
            W=self.W,
            V=self.V,
            input_scale=np.array(self.input_scale),
            hidden=self.hidden,
        )

    def load(self, path) -> None:
        """Read weights written by :meth:`save`; refuse a file of another layout or scaling."""
        with np.load(path) as d:
            if int(d["format"]) != WEIGHTS_FORMAT:
                raise ValueError(
                    f"{path}: weights format {int(d['format'])}, expected {WEIGHTS_FORMAT}"
                )
            W, V = np.array(d["W"], dtype=float), np.array(d["V"], dtype=float)
            scale = tuple(float(v) for v in d["input_scale"])
        if W.shape != self.W.shape or V.shape != self.V.shape:
            raise ValueError(
                f"{path}: weights of shape W{W.shape} V{V.shape}, this network "
                f"needs W{self.W.shape} V{self.V.shape}"
            )
        if not np.allclose(scale, self.input_scale, rtol=1e-12):
            raise ValueError(
                f"{path}: trained with input_scale {list(scale)}, this network "
                f"uses {list(self.input_scale)}"
            )
        if not (np.all(np.isfinite(W)) and np.all(np.isfinite(V))):
            raise ValueError(f"{path}: weights are not finite")
        self.W, self.V = W, V
