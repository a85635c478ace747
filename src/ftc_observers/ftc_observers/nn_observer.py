"""Neural-network uncertainty observer (paper eq. 7-14).

Three-layer network with n_h sigmoid hidden units and a linear output per joint::

    x̄ = [x1 / s_q, x2 / s_v, u / s_u, 1]          (3n + 1 inputs: scaled, plus a bias)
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

All updates are forward Euler over the graph step h.  :func:`nn_output`,
:func:`nn_state_step` and :func:`nn_learn` are compiled (numba) loops over the weight arrays,
summed in index order: the observer node and the headless loop of ``ftc_analysis`` call the
same functions.
"""

from __future__ import annotations

import functools
import math

import numpy as np
from numba import njit

from ftc_observers.state import floats, model_of, model_work, nominal_into
from puma560_model.jit import refresh

#: Version of the .npz layout: 2 records the robot and its joint count (format 1, which
#: did not, was only ever written for the paper preset, robot puma560_3dof, 3 joints).
WEIGHTS_FORMAT = 2
#: What a format-1 file was made for.
LEGACY_ROBOT, LEGACY_JOINTS = "puma560_3dof", 3
#: Rows of the scratch vectors of the compiled functions (``work``: WORK_ROWS x n).
WORK_ROWS = 2


def n_inputs(n: int) -> int:
    """Inputs of the network for n joints: n positions, n velocities, n torques, a bias."""
    return 3 * n + 1


@functools.lru_cache(maxsize=32)
def robot_name(robot: str) -> str:
    """The name of the robot ``robot`` (a shipped name or a path) gives."""
    from arm_model.robot import load_robot

    return load_robot(robot).name


@njit(cache=True, error_model="numpy")
def nn_output(V, W, inv_s, xbar, sig, x1, x2, u, out):
    """Δ̂ = Ŵ σ̄(V̂ x̄) (eq. 9/14, rad/s²) into ``out`` (n), returned; fills ``xbar``
    (3n + 1) and ``sig`` (hidden) for :func:`nn_learn`.  ``inv_s``: the 3n reciprocal
    input scales."""
    n = out.shape[0]
    for i in range(n):
        xbar[i] = x1[i] * inv_s[i]
        xbar[n + i] = x2[i] * inv_s[n + i]
        xbar[2 * n + i] = u[i] * inv_s[2 * n + i]
    xbar[3 * n] = 1.0
    nh, ni = V.shape
    for i in range(n):
        out[i] = 0.0
    for j in range(nh):
        a = 0.0
        for k in range(ni):
            a += V[j, k] * xbar[k]
        sj = 1.0 / (1.0 + math.exp(-a))
        sig[j] = sj
        c = sj - 0.5
        for i in range(n):
            out[i] += W[i, j] * c
    for i in range(n):
        out[i] = out[i] + W[i, nh]
    return out


@njit(cache=True, error_model="numpy")
def nn_state_step(omega, k, x1, x2, u, U, h, model, mw, work):
    """Euler step of eq. 8 over h (s) of ``omega`` (rad/s, in place) with U (rad/s²) held;
    ``k`` the observer gains (1/s); ``model`` the arm of f, ``mw`` (``state.model_work``)
    and ``work`` (WORK_ROWS x n) scratch.  Returns ``omega``."""
    n = omega.shape[0]
    f = work[0]
    nominal_into(f, model, x1, omega, u, mw, work[1])
    for i in range(n):
        w = omega[i]
        omega[i] = w + h * (-k[i] * (w - x2[i]) + f[i] + U[i])
    return omega


@njit(cache=True, error_model="numpy")
def nn_learn(V, W, xbar, sig, inv_k, rho, err, h, g):
    """Euler step of eq. 10-11 over h (s), ω̃ = ``err`` (rad/s), at the x̄ and σ of the last
    :func:`nn_output`; ``inv_k`` = 1/k, ``rho`` = ρ1..ρ4; ``g`` (n) scratch."""
    n = err.shape[0]
    for i in range(n):
        g[i] = err[i] * inv_k[i]  # -∂J/∂U
    sq = err[0] * err[0]
    for i in range(1, n):
        sq += err[i] * err[i]
    norm = math.sqrt(sq)
    cw = 1.0 - h * rho[1] * norm
    cv = 1.0 - h * rho[3] * norm
    a1, a3 = h * rho[0], h * rho[2]
    nh, ni = V.shape
    for j in range(nh):
        sj = sig[j]
        wg = W[0, j] * g[0]
        for i in range(1, n):
            wg += W[i, j] * g[i]
        back = sj * (1.0 - sj) * wg  # -∂J/∂(V̂x̄)_j
        for k in range(ni):
            V[j, k] = V[j, k] * cv + a3 * (back * xbar[k])
        c = sj - 0.5
        for i in range(n):
            W[i, j] = W[i, j] * cw + a1 * (g[i] * c)
    for i in range(n):
        W[i, nh] = W[i, nh] * cw + a1 * g[i]


class NNUncertaintyObserver:
    """Eq. 8-14 for the n joints of ``robot``.

    Parameters
    ----------
    hidden : int
        Number of sigmoid hidden units (paper: 20).
    k : float or n floats
        Observer gains k_i > 0 of A = -diag(k) (1/s); one number applies to every joint.
    rho : 4 floats
        ρ1..ρ4 of eq. 10-11 (paper: 5, 0.03, 5, 0.03).
    input_scale : 3 floats
        s_q (rad), s_v (rad/s), s_u (N·m) dividing the inputs (the same for every joint).
    init_scale : float
        V̂(0) entries are uniform in [-init_scale, init_scale]; Ŵ(0) = 0 (Δ̂ = 0 at start).
    seed : int
        Seed of the V̂(0) generator.
    torque_input : bool
        The torque is an input (the paper's x̄ = [x1, x2, u]); False feeds 0 in its place
        (x̄ = [x1, x2, 0]): Δ of eq. 3 depends on the state only, and a network that reads
        τ changes its Δ̂ when the fault compensation changes τ.  A weights file says which
        it was trained with, and loading it sets this.
    robot : str or None
        The arm (an ``arm_model`` robot name or path) of f in eq. 8 and of the weights
        files; None: the paper preset, puma560_3dof.
    """

    def __init__(
        self,
        hidden: int = 20,
        k=3.0,
        rho=(5.0, 0.03, 5.0, 0.03),
        input_scale=(0.5, 0.5, 50.0),
        init_scale: float = 3.0,
        seed: int = 0,
        torque_input: bool = True,
        robot: str | None = None,
    ):
        from ftc_common.parameters import ROBOT

        self.robot = robot_name(robot or ROBOT.default)
        self.model, n = model_of(robot or ROBOT.default)
        self.n = n
        if np.ndim(k) == 0:
            k = (k,) * n
        if hidden < 1:
            raise ValueError("hidden must be >= 1")
        if len(k) != n or min(k) <= 0.0:
            raise ValueError(f"k must be {n} gains > 0 (one per joint), got {list(k)}")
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
        self.inv_k = np.array([1.0 / v for v in self.k])
        self.inv_s = np.repeat(1.0 / np.array(self.input_scale), n)
        self.set_torque_input(torque_input)
        self.rho_array = np.array(self.rho)
        self.k_array = np.array(self.k)
        self.xbar = np.zeros(n_inputs(n))
        self.sig = np.full(self.hidden, 0.5)
        self.omega_state = np.zeros(n)
        self.model_work = model_work(n)
        self.work = np.zeros((WORK_ROWS, n))
        self.init_weights()
        self.reset(np.zeros(n))

    def init_weights(self) -> None:
        rng = np.random.default_rng(self.seed)
        self.V = rng.uniform(-self.init_scale, self.init_scale, (self.hidden, n_inputs(self.n)))
        self.W = np.zeros((self.n, self.hidden + 1))

    def reset(self, omega0) -> None:
        """ω(0) (rad/s); the weights are kept."""
        self.omega_state[:] = floats(omega0, self.n, "omega0")

    @property
    def omega(self) -> tuple:
        """ω (rad/s)."""
        return tuple(float(v) for v in self.omega_state)

    def output(self, x1, x2, u):
        """Δ̂ = Ŵ σ̄(V̂ x̄) (eq. 9/14, rad/s²) as a tuple of n; keeps x̄ and σ for :meth:`learn`."""
        n = self.n
        out = nn_output(
            self.V, self.W, self.inv_s, self.xbar, self.sig, floats(x1, n, "x1"),
            floats(x2, n, "x2"), floats(u, n, "u"), np.empty(n),
        )  # fmt: skip
        return tuple(float(v) for v in out)

    def step_state(self, x1, x2, u, U, h: float):
        """Euler step of eq. 8 over h (s) with the output U used over the step; returns ω⁺."""
        n = self.n
        nn_state_step(
            self.omega_state, self.k_array, floats(x1, n, "x1"), floats(x2, n, "x2"),
            floats(u, n, "u"), floats(U, n, "U"), float(h), self.model, self.model_work,
            self.work,
        )  # fmt: skip
        return self.omega

    def learn(self, omega_err, h: float) -> None:
        """Euler step of eq. 10-11 over h (s), ω̃ = x2 - ω (rad/s), at the x̄ of :meth:`output`."""
        nn_learn(
            self.V, self.W, self.xbar, self.sig, self.inv_k, self.rho_array,
            floats(omega_err, self.n, "omega_err"), float(h), self.work[0],
        )  # fmt: skip

    def set_torque_input(self, on: bool) -> None:
        """Read the torque (the paper's input) or feed 0 in its place (scale factor 0)."""
        self.torque_input = bool(on)
        n = self.n
        self.inv_s[2 * n : 3 * n] = 1.0 / self.input_scale[2] if on else 0.0

    # --- persistence ------------------------------------------------------------------
    def save(self, path) -> None:
        """Write W, V, the robot and joint count and the layout they belong to as a numpy
        .npz file."""
        np.savez(
            path,
            format=WEIGHTS_FORMAT,
            robot=self.robot,
            joints=self.n,
            W=self.W,
            V=self.V,
            input_scale=np.array(self.input_scale),
            hidden=self.hidden,
            torque_input=self.torque_input,
        )

    def load(self, path) -> None:
        """Read weights written by :meth:`save`; refuse a file of another robot, joint count,
        layout or scaling."""
        with np.load(path) as d:
            fmt = int(d["format"])
            if fmt not in (1, WEIGHTS_FORMAT):
                raise ValueError(f"{path}: weights format {fmt}, expected {WEIGHTS_FORMAT}")
            if fmt == 1:
                robot, joints = LEGACY_ROBOT, LEGACY_JOINTS
            else:
                robot, joints = str(d["robot"]), int(d["joints"])
            W, V = np.array(d["W"], dtype=float), np.array(d["V"], dtype=float)
            scale = tuple(float(v) for v in d["input_scale"])
            # files written before the flag existed were trained with the torque input
            torque_input = bool(d["torque_input"]) if "torque_input" in d else True
        if robot != self.robot or joints != self.n:
            raise ValueError(
                f"{path}: weights made for robot {robot} ({joints} joints), this network is "
                f"for robot {self.robot} ({self.n} joints); train weights for this robot "
                "(a run with weights_file empty and a learning phase, then save_weights)"
            )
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
        self.W[...], self.V[...] = W, V
        self.set_torque_input(torque_input)


# Cached compiled code of this module that calls into changed modules is compiled anew.
refresh(globals())
