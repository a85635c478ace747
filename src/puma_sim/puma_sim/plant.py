"""The paper's plant: a serial arm of n joints with uncertainty and an additive fault.

Van & Kang (ICIC 2013), eq. 1 and 3::

    qdd = M(q)^-1 [tau - V_m(q, qd) qd - G(q) - Delta'(q, qd)] + beta(t - T_f) phi

``Delta'`` is the uncertainty of eq. 27 (friction and backlash, N*m), here a named
term that can be scaled or switched off; ``beta phi`` arrives as one fault
acceleration per joint (rad/s^2), computed by the fault injector.  Torque and
fault are held constant over a graph tick (zero-order hold) and the state is
integrated with fixed-step RK4 at an internal step finer than the tick.

The arm is the ``robot`` parameter's (``arm_model.dynamics.load``): the paper's PUMA 560
joints 1-3 (``puma560_3dof``, the AKB closed form) by default, any arm_model robot
otherwise (CRBA/RNEA); every compiled function here takes that model and numpy arrays of
length n, and writes into work arrays (:func:`plant_work`) allocated once.

Eq. 27 as printed lost the dots of its derivatives.  Friction is a velocity term,
so this implementation reads it as::

    Delta'(q, qd) = [qd1 + sin(3 q1), 1.1 qd2 + 0.8 sin(2 q2), 0.8 qd3 + 1.1 sin(q3)]  (N*m)

viscous friction plus a position-dependent disturbance (for another robot: the same form
with its sidecar's ``uncertainty`` block).  ``uncertainty_scale`` multiplies it (1 = the
paper, 0 = the nominal model).

Model error (``model_error``, ``model_error_seed``; :mod:`arm_model.model_error`): with a
preset other than ``ideal`` the plant integrates another arm than the nominal model the
controller and the observers use: the robot's chain with perturbed masses, centres of mass,
inertias and armature, a payload at the last link (for ``puma560_3dof`` the generic chain of
its URDF instead of the AKB closed form), and joint friction added to Delta'::

    Delta'_i + Fv_i qd_i + Fc_i tanh(qd_i / v_s)      (v_s = 0.01 rad/s)

The friction is not scaled by ``uncertainty_scale``.  ``ideal`` (the default) is the
nominal model and no friction: the compiled tick is the same code and gives the same floats
as without the option (the friction argument is None, a branch numba compiles out).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit, types
from numba.extending import overload

from arm_model import dynamics as dyn
from arm_model import model_error as me
from arm_model.dynamics import (
    acceleration_into,
    mass_matrix_into,
    solve_into,
    uncertainty_torque_into,
)
from ftc_common.lockstep import WAIT_REPORT_AFTER
from ftc_common.parameters import JOINTS, NODE_ONLY, ROBOT, Param, build, period
from puma560_model.jit import entry, refresh
from puma560_model.limits import PUMA560_TORQUE_LIMITS, saturate_into
from puma560_model.sensors import SENSOR_PRESET_NAMES, resolve_sensor

# Rows of the plant's vector work array (plant_work): RK4 stage accelerations and
# velocities, the stage position, the bias and uncertainty torques, the right-hand side of
# the solve, and the state at the tick's start (kept for a diverged step).
_A1, _A2, _A3, _A4, _B1, _B2, _B3, _QS, _H, _D, _RHS, _Q0, _V0 = range(13)
_ROWS = 13


def plant_work(n: int):
    """The work arrays of the compiled functions below for n joints: (vector rows, n) and
    (2, n, n) (the mass matrix and its Cholesky factor)."""
    return np.zeros((_ROWS, n)), np.zeros((2, n, n))


def joints_of(model) -> int:
    """n, the joint count of an ``arm_model.dynamics`` model."""
    return int(model.chain.mass.shape[0])


def uncertainty_torque(q, qd, scale: float = 1.0, model=None) -> np.ndarray:
    """Delta'(q, qd) of eq. 27 (N*m) times ``scale``, per joint (``model``: the arm's
    ``arm_model.dynamics`` model, default the paper's puma560_3dof)."""
    model = dyn.load() if model is None else model
    q, qd = np.asarray(q, dtype=float), np.asarray(qd, dtype=float)
    return uncertainty_torque_into(np.empty(q.shape[0]), model, q, qd, float(scale))


@njit(cache=True, error_model="numpy")
def uncertainty_acceleration_into(out, model, q, qd, scale, work, mwork):
    """Delta(q, qd) = -M(q)^-1 Delta'(q, qd) in rad/s^2 (paper eq. 3) into ``out``."""
    m = mwork[0]
    d = work[_D]
    mass_matrix_into(m, model, q)
    uncertainty_torque_into(d, model, q, qd, scale)
    solve_into(out, m, d, mwork[1])
    for i in range(q.shape[0]):
        out[i] = -out[i]
    return out


def uncertainty_acceleration(q, qd, scale: float = 1.0, model=None) -> np.ndarray:
    """Delta(q, qd) = -M(q)^-1 Delta'(q, qd) in rad/s^2 (paper eq. 3): what the NN learns."""
    model = dyn.load() if model is None else model
    q, qd = np.asarray(q, dtype=float), np.asarray(qd, dtype=float)
    n = q.shape[0]
    return uncertainty_acceleration_into(np.empty(n), model, q, qd, float(scale), *plant_work(n))


def add_friction(d, qd, friction):
    """d_i += Fv_i qd_i + Fc_i tanh(qd_i / v_s) (N m; ``friction`` rows Fv, Fc, v_s: the
    model error's, 3 x n), nothing for ``friction`` None.  In compiled code the function is
    chosen by the argument's type, so that the ``ideal`` plant's code (``friction`` None or
    omitted) has no friction term at all."""
    if friction is not None:
        for i in range(qd.shape[0]):
            v = qd[i]
            d[i] = d[i] + (friction[0, i] * v + friction[1, i] * math.tanh(v / friction[2, i]))
    return d


@overload(add_friction, inline="always")
def _add_friction(d, qd, friction):
    if friction is None or isinstance(friction, (types.NoneType, types.Omitted)):

        def none(d, qd, friction):
            return d

        return none

    def viscous_and_coulomb(d, qd, friction):
        for i in range(qd.shape[0]):
            v = qd[i]
            d[i] = d[i] + (friction[0, i] * v + friction[1, i] * math.tanh(v / friction[2, i]))
        return d

    return viscous_and_coulomb


@njit(cache=True, error_model="numpy", inline="always")
def _acceleration(out, model, q, qd, tau, fault, scale, d, h, m, factor, friction):
    """:func:`true_acceleration` on the rows it uses (``d``, ``h``: n; ``m``, ``factor``:
    n x n), taken by the caller once per tick rather than per RK4 stage."""
    uncertainty_torque_into(d, model, q, qd, scale)
    add_friction(d, qd, friction)
    acceleration_into(out, model, q, qd, tau, d, m, h, factor)
    for i in range(q.shape[0]):
        out[i] = out[i] + fault[i]
    return out


@njit(cache=True, error_model="numpy")
def true_acceleration(out, model, q, qd, tau, fault, scale, work, mwork, friction=None):
    """Joint acceleration of eq. 1/3 (rad/s^2) under ``tau`` (N*m) and ``fault`` (rad/s^2)
    into ``out`` (not a row of ``work`` other than the RK4 stages'); ``friction``: the
    model error's (3 x n, :func:`arm_model.model_error.true_dynamics`) or None."""
    return _acceleration(out, model, q, qd, tau, fault, scale, work[_D], work[_H], mwork[0],
                         mwork[1], friction)  # fmt: skip


@njit(cache=True, error_model="numpy")
def rk4_tick(model, q, qd, tau, fault, h, substeps, scale, work, mwork, friction=None):
    """``substeps`` fixed RK4 steps of ``h`` s with ``tau`` and ``fault`` held: ``q`` and
    ``qd`` (arrays of n) advanced in place to the state one tick later.  The textbook RK4,
    per joint in the order of the operations of the paper preset's unrolled code.
    ``friction``: the model error's friction (3 x n) or None (none)."""
    n = q.shape[0]
    a1, a2, a3, a4 = work[_A1], work[_A2], work[_A3], work[_A4]
    b1, b2, b3, qs = work[_B1], work[_B2], work[_B3], work[_QS]
    d, bias, m, factor = work[_D], work[_H], mwork[0], mwork[1]
    hh, h6 = 0.5 * h, h / 6.0
    for _ in range(substeps):
        _acceleration(a1, model, q, qd, tau, fault, scale, d, bias, m, factor, friction)
        for i in range(n):
            b1[i] = qd[i] + hh * a1[i]
            qs[i] = q[i] + hh * qd[i]
        _acceleration(a2, model, qs, b1, tau, fault, scale, d, bias, m, factor, friction)
        for i in range(n):
            b2[i] = qd[i] + hh * a2[i]
            qs[i] = q[i] + hh * b1[i]
        _acceleration(a3, model, qs, b2, tau, fault, scale, d, bias, m, factor, friction)
        for i in range(n):
            b3[i] = qd[i] + h * a3[i]
            qs[i] = q[i] + h * b2[i]
        _acceleration(a4, model, qs, b3, tau, fault, scale, d, bias, m, factor, friction)
        for i in range(n):
            q[i] += h6 * (qd[i] + 2.0 * (b1[i] + b2[i]) + b3[i])
            qd[i] += h6 * (a1[i] + 2.0 * (a2[i] + a3[i]) + a4[i])
    return q, qd


@njit(cache=True, error_model="numpy")
def plant_tick(
    model, q, qd, tau, fault, h, substeps, scale, torque_limits, max_speed, applied, sat,
    work, mwork, friction=None,
):  # fmt: skip
    """One graph tick of :class:`PumaPlant`: the command clipped to ``torque_limits`` (N*m)
    into ``applied`` (clipped flags into ``sat``), :func:`rk4_tick` on ``q``, ``qd`` in
    place, and the divergence check over all n joints (a non-finite state or a speed above
    ``max_speed`` rad/s).  Returns True if the step diverged; it then leaves the state it
    started from.  ``friction``: as :func:`rk4_tick`'s."""
    n = q.shape[0]
    saturate_into(applied, sat, tau, torque_limits)
    q0, v0 = work[_Q0], work[_V0]
    for i in range(n):
        q0[i], v0[i] = q[i], qd[i]
    rk4_tick(model, q, qd, applied, fault, h, substeps, scale, work, mwork, friction)
    ok = True
    for i in range(n):
        if not (math.isfinite(q[i]) and math.isfinite(qd[i])):
            ok = False
    if ok:
        for i in range(n):
            if abs(qd[i]) > max_speed:
                ok = False
    if ok:
        return False
    for i in range(n):
        q[i], qd[i] = q0[i], v0[i]
    return True


@njit(cache=True, error_model="numpy")
def measurement(y, q, noise_std, draws, resolution):
    """y = r round((q + sigma n) / r) per joint (rad) into ``y``: noise ``noise_std`` times
    the standard normal ``draws`` n, then the encoder ``resolution`` r (none where r = 0;
    ties to even)."""
    for i in range(q.shape[0]):
        v = q[i]
        if noise_std > 0.0:
            v = v + noise_std * draws[i]
        r = resolution[i]
        if r > 0.0:
            v = np.rint(v / r) * r
        y[i] = v
    return y


def warm_up(robot: str = "puma560_3dof") -> None:
    """The model's and the plant's compiled step (numba's cache) for ``robot``, before
    tick 0."""
    model = dyn.load(robot)
    dyn.warm_up(model)
    n = joints_of(model)
    z, one = np.zeros(n), np.ones(n)
    work = plant_work(n)
    true_acceleration(np.empty(n), model, z, z, z, z, 1.0, *work)
    rk4_tick(model, z.copy(), z.copy(), z, z, 1e-4, 1, 1.0, *work)
    plant_tick(
        model, z.copy(), z.copy(), z, z, 1e-4, 1, 1.0, one, 1.0, np.empty(n),
        np.empty(n, dtype=np.bool_), *work,
    )  # fmt: skip
    measurement(np.empty(n), z, 1.0, z, one)
    uncertainty_acceleration_into(np.empty(n), model, z, z, 1.0, *work)


@dataclass
class PlantParams:
    """Parameters of :class:`PumaPlant` (units in the names' docs; per-joint tuples have one
    value per joint of ``robot``)."""

    #: The arm (an arm_model robot name or path; puma560_3dof = the paper's PUMA 560 joints 1-3).
    robot: str = "puma560_3dof"
    #: Graph tick, the zero-order-hold period of torque and fault (s).
    tick: float = 1e-3
    #: Internal RK4 step (s); ``tick`` must be an integer multiple of it.
    internal_step: float = 1e-4
    #: Scale of the eq. 27 uncertainty (1 = paper, 0 = off).
    uncertainty_scale: float = 1.0
    #: Model error of the built-in plant (arm_model.model_error.PRESETS: ideal = the
    #: nominal model, typical, hard) and the seed of its draws.
    model_error: str = "ideal"
    model_error_seed: int = 0
    #: Symmetric torque limits per joint (N*m); commands beyond are saturated.
    torque_limits: tuple = PUMA560_TORQUE_LIMITS
    #: Initial joint positions (rad) and velocities (rad/s).
    q0: tuple = (0.0, 0.0, 0.0)
    qd0: tuple = (0.0, 0.0, 0.0)
    #: Measurement noise, standard deviation of white Gaussian noise on q (rad); 0 = off.
    noise_std: float = 0.0
    #: Encoder resolution (rad per count, all joints); 0 = no quantization.
    quantization: float = 0.0
    #: Encoder counts per motor revolution (lines x 4 in quadrature); > 0 quantizes joint i
    #: to 2 pi / (counts * encoder_gear_ratio[i]) rad instead of ``quantization``.
    encoder_counts_per_rev: float = 0.0
    #: Gear ratio motor/joint per joint (for ``encoder_counts_per_rev``).
    encoder_gear_ratio: tuple = (1.0, 1.0, 1.0)
    #: Named sensor (puma560_model.sensors.SENSOR_PRESETS); other than 'none' it fixes the
    #: resolution and noise, and the three settings above are ignored.
    sensor_preset: str = "none"
    #: Seed of the measurement-noise generator (runs repeat bit for bit).
    noise_seed: int = 0
    #: A joint speed beyond this (rad/s) counts as divergence: the plant stops integrating.
    max_speed: float = 100.0
    #: The physics: ``builtin`` (this module's model of ``robot`` and RK4) or ``mujoco``
    #: (:mod:`puma_sim.mujoco_plant`, MuJoCo on the URDF of ``robot``).
    plant: str = "builtin"
    #: MuJoCo plant only, per joint: extra armature (kg*m^2, added to the robot's),
    #: viscous damping (N*m*s/rad), Coulomb friction as frictionloss (N*m); 0 = off.
    mujoco_armature: tuple = (0.0, 0.0, 0.0)
    mujoco_damping: tuple = (0.0, 0.0, 0.0)
    mujoco_frictionloss: tuple = (0.0, 0.0, 0.0)
    #: MuJoCo plant only: the URDF's joint position limits as limit constraints.
    mujoco_joint_limits: bool = False

    @property
    def substeps(self) -> int:
        return int(round(self.tick / self.internal_step))

    def model(self):
        """The ``arm_model.dynamics`` model of ``robot`` (ValueError naming ``robot`` if it
        cannot be loaded)."""
        from arm_model.urdf import RobotDescriptionError

        if not isinstance(self.robot, str) or not self.robot:
            raise ValueError(f"robot must be a robot name or path, got {self.robot!r}")
        try:
            return dyn.load(self.robot)
        except RobotDescriptionError as err:
            raise ValueError(f"robot {self.robot!r}: {err}") from None

    def validate(self) -> None:
        """Raise ``ValueError`` naming the first parameter that is out of range."""

        def finite_pos(name, v):
            if not (math.isfinite(v) and v > 0.0):
                raise ValueError(f"{name} must be a finite number > 0, got {v!r}")

        n = joints_of(self.model())
        finite_pos("tick", self.tick)
        finite_pos("internal_step", self.internal_step)
        if self.internal_step > self.tick:
            raise ValueError("internal_step must not exceed tick")
        if abs(self.substeps * self.internal_step - self.tick) > 1e-9 * self.tick:
            raise ValueError(
                f"tick ({self.tick} s) must be an integer multiple of "
                f"internal_step ({self.internal_step} s)"
            )
        if not (math.isfinite(self.uncertainty_scale) and self.uncertainty_scale >= 0.0):
            raise ValueError("uncertainty_scale must be finite and >= 0")
        for name in ("torque_limits", "q0", "qd0"):
            v = getattr(self, name)
            if len(v) != n or not all(math.isfinite(x) for x in v):
                raise ValueError(
                    f"{name} must be {n} finite numbers (one per joint of {self.robot}), "
                    f"got {list(v)!r}"
                )
        if not all(x > 0.0 for x in self.torque_limits):
            raise ValueError("torque_limits must all be > 0")
        for name in ("noise_std", "quantization"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f"{name} must be finite and >= 0, got {v!r}")
        finite_pos("max_speed", self.max_speed)
        if self.sensor_preset not in SENSOR_PRESET_NAMES:
            raise ValueError(
                f"sensor_preset must be one of {', '.join(SENSOR_PRESET_NAMES)}, "
                f"got {self.sensor_preset!r}"
            )
        if not (math.isfinite(self.encoder_counts_per_rev) and self.encoder_counts_per_rev >= 0):
            raise ValueError("encoder_counts_per_rev must be finite and >= 0")
        g = self.encoder_gear_ratio
        if len(g) != n or not all(math.isfinite(x) and x > 0.0 for x in g):
            raise ValueError(f"encoder_gear_ratio must be {n} numbers > 0, got {list(g)!r}")
        if self.plant not in PLANTS:
            raise ValueError(f"plant must be one of {', '.join(PLANTS)}, got {self.plant!r}")
        for name in ("mujoco_armature", "mujoco_damping", "mujoco_frictionloss"):
            v = getattr(self, name)
            if len(v) != n or not all(math.isfinite(x) and x >= 0.0 for x in v):
                raise ValueError(f"{name} must be {n} finite numbers >= 0, got {list(v)!r}")
        self.sensor()  # a preset made for another arm is refused
        me.preset(self.model_error)  # one line naming model_error and the known presets
        me.check_seed(self.model_error_seed)
        if self.model_error != "ideal":
            if self.plant != "builtin":
                raise ValueError(
                    f"model_error {self.model_error!r} needs plant builtin, got {self.plant!r} "
                    "(the MuJoCo plant has its mujoco_* terms)"
                )
            true = self.true_dynamics()
            r = me.stiffness(true, self.robot, self.internal_step)
            if not r < 2.0:
                raise ValueError(
                    f"model_error {self.model_error!r}: the friction is too stiff for "
                    f"internal_step {self.internal_step} s (h (Fv + Fc / v_s) / M_ii = {r:.3g}, "
                    "must be < 2): take a smaller internal_step"
                )

    def true_dynamics(self):
        """The plant's true dynamics (:func:`arm_model.model_error.true_dynamics` of
        ``robot``, ``model_error``, ``model_error_seed``): the model it integrates and the
        friction (None for ``ideal``)."""
        key = (self.robot, self.model_error, self.model_error_seed)
        if key not in _TRUE:
            _TRUE[key] = me.true_dynamics(self.robot, self.model_error, self.model_error_seed)
        return _TRUE[key]

    def sensor(self):
        """(resolution per joint (rad), noise std (rad)) of the position sensor."""
        return resolve_sensor(
            self.sensor_preset,
            self.quantization,
            self.encoder_counts_per_rev,
            self.encoder_gear_ratio,
            self.noise_std,
            joints=joints_of(self.model()),
        )


#: Choices of ``PlantParams.plant``.
PLANTS = ("builtin", "mujoco")
#: The true dynamics per (robot, model_error, seed), drawn once per process.
_TRUE: dict = {}


def mujoco_engine(p: PlantParams):
    """The :class:`puma_sim.mujoco_plant.MujocoPlant` of ``p`` (``plant: mujoco``): the URDF
    of ``p.robot``, the uncertainty (its sidecar block) times ``uncertainty_scale``,
    ``torque_limits``, the start state and the extra terms.  Imports MuJoCo (only here)."""
    from puma_sim.mujoco_plant import MujocoPlant

    return MujocoPlant(
        p.robot,
        internal_step=p.internal_step,
        substeps=p.substeps,
        torque_limits=p.torque_limits,
        q0=p.q0,
        qd0=p.qd0,
        armature=p.mujoco_armature,
        damping=p.mujoco_damping,
        frictionloss=p.mujoco_frictionloss,
        joint_limits=p.mujoco_joint_limits,
        uncertainty_scale=p.uncertainty_scale,
        max_speed=p.max_speed,
    )


class PumaPlant:
    """Fixed-step simulation of the paper's plant, advanced one graph tick at a time.

    The state lives in numpy arrays of n (the robot's joints); ``q``, ``qd``,
    ``applied_torque``, ``saturated`` and :meth:`measure` give tuples of n.

    >>> plant = PumaPlant(PlantParams(uncertainty_scale=0.0))
    >>> plant.step((0.0, 0.0, 0.0))          # torque in N*m; fault defaults to zero
    >>> round(plant.time, 6)
    0.001
    """

    def __init__(self, params: PlantParams | None = None):
        self.params = params or PlantParams()
        self.params.validate()
        p = self.params
        # The model the plant integrates: the nominal one for model_error ideal, else the
        # perturbed chain, with its friction (None: none).
        self.true = p.true_dynamics()
        self.model = self.true.model
        self.friction = self.true.friction
        n = self.n = joints_of(self.model)
        self._h = float(p.internal_step)
        self._n = int(p.substeps)
        self._scale = float(p.uncertainty_scale)
        self._limits = np.array(p.torque_limits, dtype=float)
        self._q = np.array(p.q0, dtype=float)
        self._qd = np.array(p.qd0, dtype=float)
        self._tau, self._fault = np.zeros(n), np.zeros(n)
        self._applied = np.zeros(n)
        self._sat = np.zeros(n, dtype=np.bool_)
        self._y = np.zeros(n)
        self._work = plant_work(n)
        self._no_noise = np.zeros(n)
        self.k = 0  # graph ticks taken
        self.diverged = False
        # plant_tick's compiled entry for these arguments' types: a per-tick call without
        # numba's typing of the model's arrays (puma560_model.jit.entry).
        self._tick = entry(plant_tick, *self._tick_args(self._tau, self._fault))
        self._rng = np.random.default_rng(p.noise_seed)
        res, sd = p.sensor()
        self.resolution, self.noise_std = tuple(float(r) for r in res), float(sd)
        self._res = np.array(self.resolution)
        # plant: mujoco: MuJoCo integrates (step), the rest (measurement, state) is this class's.
        self.engine = mujoco_engine(p) if p.plant == "mujoco" else None

    def _per_joint(self, name, v, out):
        if len(v) != self.n:
            raise ValueError(f"{name} must have {self.n} values (one per joint), got {len(v)}")
        out[:] = v
        return out

    @property
    def q(self) -> tuple:
        """Joint positions (rad)."""
        return tuple(self._q.tolist())

    @q.setter
    def q(self, v) -> None:
        self._per_joint("q", v, self._q)

    @property
    def qd(self) -> tuple:
        """Joint velocities (rad/s)."""
        return tuple(self._qd.tolist())

    @qd.setter
    def qd(self, v) -> None:
        self._per_joint("qd", v, self._qd)

    @property
    def applied_torque(self) -> tuple:
        """The torque of the last tick after the limits (N*m)."""
        return tuple(self._applied.tolist())

    @property
    def saturated(self) -> tuple:
        """Per joint: the last tick's command was clipped."""
        return tuple(bool(x) for x in self._sat)

    @property
    def time(self) -> float:
        """Simulation time t_k = k * tick (s)."""
        return self.k * self.params.tick

    def saturate(self, tau):
        """Clip a torque command to the limits; return (clipped, which joints were clipped)."""
        t = self._per_joint("tau", tau, np.empty(self.n))
        out, sat = np.empty(self.n), np.empty(self.n, dtype=np.bool_)
        saturate_into(out, sat, t, self._limits)
        return tuple(out.tolist()), tuple(bool(x) for x in sat)

    def acceleration(self, q, qd, tau, fault):
        """True joint acceleration (rad/s^2) at (q, qd) under torque ``tau`` and ``fault``
        (the built-in model's, whichever plant integrates)."""
        n = self.n
        args = [
            self._per_joint(name, v, np.empty(n))
            for name, v in (("q", q), ("qd", qd), ("tau", tau), ("fault", fault))
        ]
        out = true_acceleration(
            np.empty(n), self.model, *args, self._scale, *self._work, self.friction
        )
        return tuple(out.tolist())

    def step(self, tau, fault=None) -> None:
        """Advance one graph tick with torque ``tau`` (N*m) and fault acceleration (rad/s^2),
        n values each (fault None: zero)."""
        tau = self._per_joint("tau", tau, self._tau)
        if fault is None:
            self._fault[:] = 0.0
        else:
            self._per_joint("fault", fault, self._fault)
        fault = self._fault
        if self.diverged or self.engine is not None:
            saturate_into(self._applied, self._sat, tau, self._limits)
            if self.engine is not None and not self.diverged:
                e = self.engine
                e.step(tau, fault)
                self.q, self.qd, self.diverged = e.q, e.qd, e.diverged
            self.k += 1
            return
        # A diverged step keeps the last finite state rather than integrate garbage; the
        # node reports it.
        self.diverged = bool(self._tick(*self._tick_args(tau, fault)))
        self.k += 1

    def _tick_args(self, tau, fault) -> tuple:
        """The arguments of :func:`plant_tick` for one tick (the plant's own arrays)."""
        return (
            self.model, self._q, self._qd, tau, fault, self._h, self._n, self._scale,
            self._limits, float(self.params.max_speed), self._applied, self._sat, *self._work,
            self.friction,
        )  # fmt: skip

    def measure(self):
        """The measurement y = x1 (rad): positions, with the sensor's noise, then quantization.

        y_i = r_i round((q_i + sigma n_i) / r_i), n_i ~ N(0, 1) seeded, r_i the resolution of
        joint i (no rounding where r_i = 0).  Only /joint_states carries it; the ground
        truth is the exact state.
        """
        z = self._rng.standard_normal(self.n) if self.noise_std > 0.0 else self._no_noise
        return tuple(measurement(self._y, self._q, self.noise_std, z, self._res).tolist())

    def noise_draws(self, count: int) -> np.ndarray:
        """The standard normal draws of the next ``count`` :meth:`measure` calls (count x n;
        zeros for a noise-free sensor), taken from the plant's generator as those calls
        would take them: for a loop that measures without calling :meth:`measure`."""
        if self.noise_std > 0.0:
            return self._rng.standard_normal((count, self.n))
        return np.zeros((count, self.n))


#: Parameters of the ``plant`` node (``ros2 param describe /puma_sim <name>``): the one
#: source of :class:`PlantParams` (:func:`params_from_values`) and of the README's table.
NODE_PARAMETERS = (
    ROBOT,
    Param(
        "rate",
        1000.0,
        "Graph rate: one measurement, one command per tick (PlantParams.tick = 1 / rate).",
        1.0,
        10000.0,
        units="Hz",
        field="tick",
        convert=period,
    ),
    Param(
        "timing",
        "lockstep",
        "lockstep: advance when the command for the current step has "
        "arrived (deterministic); realtime: wall-clock timer, newest inputs.",
        choices=("lockstep", "realtime"),
        field=NODE_ONLY,
    ),
    Param("internal_step", 1e-4, "RK4 step inside a tick.", 1e-6, 0.1, units="s"),
    Param(
        "uncertainty_scale",
        1.0,
        "Scale of the eq. 27 uncertainty (1 = paper, 0 = off).",
        0.0,
        100.0,
        units="1",
    ),
    Param(
        "model_error",
        "ideal",
        "Model error of the builtin plant (arm_model.model_error): ideal (the nominal model "
        "the controller and observers use), typical (±5 % mass, ±1 cm COM, ±10 % inertia "
        "and armature, armature added 0-10 % of M_ii, viscous and Coulomb friction 0-2 % of "
        "the effort limit, payload 0-5 % of the arm's mass) or hard (±15 %, ±3 cm, ±30 %, "
        "±25 %, 0-30 %, 0-5 %, 0-15 %); drawn with model_error_seed.",
        choices=me.PRESET_NAMES,
    ),
    Param(
        "model_error_seed",
        0,
        "Seed of the model error's draws (the same seed, the same plant).",
        0,
        me.MAX_SEED,
        units="1",
    ),
    Param(
        "torque_limits",
        list(PUMA560_TORQUE_LIMITS),
        "Symmetric torque limits per joint; commands beyond are saturated (the PUMA 560's "
        "joints 1-3 by default: give them for another robot, e.g. its URDF effort limits).",
        1e-3,
        1e6,
        length=JOINTS,
        units="N·m",
    ),
    Param(
        "q0",
        [0.0, 0.0, 0.0],
        "Initial joint positions.",
        -10.0,
        10.0,
        length=JOINTS,
        units="rad",
    ),
    Param(
        "qd0",
        [0.0, 0.0, 0.0],
        "Initial joint velocities.",
        -100.0,
        100.0,
        length=JOINTS,
        units="rad/s",
    ),
    Param(
        "noise_std",
        0.0,
        "Standard deviation of white Gaussian noise on measured q; 0 = off.",
        0.0,
        1.0,
        units="rad",
    ),
    Param(
        "encoder_counts_per_rev",
        0.0,
        "Encoder counts per motor revolution (lines x 4); > 0 quantizes joint i to "
        "2 pi / (counts * encoder_gear_ratio[i]) rad instead of quantization; 0 = off.",
        0.0,
        1e9,
        units="1",
    ),
    Param(
        "encoder_gear_ratio",
        [1.0, 1.0, 1.0],
        "Motor-to-joint gear ratio per joint, for encoder_counts_per_rev.",
        1e-3,
        1e6,
        length=JOINTS,
        units="1",
    ),
    Param(
        "sensor_preset",
        "none",
        "Named position sensor: none (noise_std, quantization, encoder_* apply) or "
        "puma560_encoder (4000 counts/motor rev, gears 62.61/107.82/53.71: "
        "2.51e-5/1.46e-5/2.93e-5 rad per count, no noise; overrides those four).",
        choices=SENSOR_PRESET_NAMES,
    ),
    Param(
        "quantization",
        0.0,
        "Encoder resolution (per count); 0 = off.",
        0.0,
        1.0,
        units="rad",
    ),
    Param(
        "noise_seed",
        0,
        "Seed of the measurement noise (runs repeat bit for bit).",
        0,
        2**31 - 1,
        units="1",
    ),
    Param(
        "max_speed",
        100.0,
        "A joint speed beyond this is divergence: integration stops.",
        1e-3,
        1e6,
        units="rad/s",
    ),
    Param(
        "plant",
        "builtin",
        "The physics: builtin (the robot's model, the AKB closed form for puma560_3dof, RK4 "
        "here) or mujoco (MuJoCo on the robot's URDF: RK4 at internal_step, the mujoco_* "
        "terms; the headless compiled loop is not available, headless runs take the "
        "per-tick loop).",
        choices=PLANTS,
    ),
    Param(
        "mujoco_armature",
        [0.0, 0.0, 0.0],
        "MuJoCo plant: extra armature per joint, added to the robot's (AKB's motor inertias "
        "for the PUMA); 0 = off.",
        0.0,
        1e3,
        length=JOINTS,
        units="kg·m²",
    ),
    Param(
        "mujoco_damping",
        [0.0, 0.0, 0.0],
        "MuJoCo plant: viscous joint damping (on top of the uncertainty's); 0 = off.",
        0.0,
        1e4,
        length=JOINTS,
        units="N·m·s/rad",
    ),
    Param(
        "mujoco_frictionloss",
        [0.0, 0.0, 0.0],
        "MuJoCo plant: Coulomb friction per joint as MuJoCo frictionloss (a constraint); 0 = off.",
        0.0,
        1e3,
        length=JOINTS,
        units="N·m",
    ),
    Param(
        "mujoco_joint_limits",
        False,
        "MuJoCo plant: the URDF's joint position limits (±π rad for the PUMA) as limit "
        "constraints.",
    ),
    Param(
        "max_fault",
        1000.0,
        "Fault accelerations beyond this are refused.",
        0.0,
        1e9,
        units="rad/s²",
        field=NODE_ONLY,
    ),
    Param(
        "duration",
        0.0,
        "Stop advancing at this simulation time; 0 = until shut down.",
        0.0,
        1e7,
        units="s",
        field=NODE_ONLY,
    ),
    Param(
        "wait_for_fault",
        False,
        "Integrate a step only once one fault message has come "
        "after it was published (set when a fault injector is in the graph; in real time "
        "the next tick integrates without it).",
        field=NODE_ONLY,
    ),
    Param(
        "timer_gap_limit",
        0.01,
        "Real time: a gap in the plant's own timer (wall time between two ticks beyond one "
        "period) longer than this is reported on /diagnostics with its length (status "
        "'puma_sim: timer gap'): the graph did not run for that long.",
        1e-4,
        3600.0,
        units="s",
        field=NODE_ONLY,
    ),
    Param(
        "autostart",
        True,
        "Start by itself once /joint_states has start_subscribers matched "
        "subscriptions (else on the ~/start service).",
        field=NODE_ONLY,
    ),
    Param(
        "start_subscribers",
        1,
        "Autostart: matched /joint_states subscriptions to wait for before publishing step 0.",
        0,
        100,
        units="1",
        field=NODE_ONLY,
    ),
    Param(
        "start_nodes",
        "ftc_observers,ftc_controller",
        "Nodes (comma-separated names) the tick needs: before step 0 each must subscribe to "
        "the plant and report every subscription of its publishers matched (with "
        "wait_for_fault, fault_injector too); empty or 'none' = none.",
        field=NODE_ONLY,
    ),
    WAIT_REPORT_AFTER,
)


def params_from_values(values: dict | None = None) -> PlantParams:
    """PlantParams from node parameter values (see :data:`NODE_PARAMETERS`; defaults for what
    is missing, each value checked)."""
    return build(PlantParams, NODE_PARAMETERS, values)


# Cached compiled code of this module that calls into changed modules is compiled anew.
refresh(globals())
