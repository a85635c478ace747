"""The fault tolerant control law of Van & Kang (ICIC 2013), eq. 24-26, and its safe fallback.

With y = x1 the measured position (rad) and the observers' estimates x2_hat (velocity,
rad/s), Delta_hat (NN uncertainty, rad/s^2) and phi_hat (filtered EOI fault estimate
z_eq_bar, rad/s^2)::

    tau   = tau0 + tau_u + tau_f                                           (eq. 24)
    tau0  = M(y) (qdd_d + K_V (qd_d - x2_hat) + K_P (q_d - y)) + H(y, x2_hat)
    tau_u = -M(y) Delta_hat                                                (eq. 25)
    tau_f = -M(y) phi_hat                                                  (eq. 26)

Modes: ``ctc`` = tau0, ``ctc_nn`` = tau0 + tau_u (the paper's Fig. 3), ``ftc`` =
tau0 + tau_u + tau_f (Fig. 5).  With exact estimates and eq. 3, the tracking error
e = q_d - q obeys e'' + K_V e' + K_P e = -(uncompensated part of Delta + beta phi), so
``ftc`` leaves only the estimation errors.  The command is saturated to the torque
limits (N*m); which joints were clipped is reported.

The law knows nothing of the observer package: an estimate is any object with
attributes ``x2_hat``, ``delta_hat``, ``fault_hat`` (e.g. ``ftc_observers``'
``Estimate``), or a plain tuple ``(x2_hat, delta_hat, fault_hat)``.

Any serial arm of n joints (parameter ``robot``, :mod:`arm_model.dynamics`): M and H are the
robot's model, every per-joint list has n values.  The defaults are the PUMA 560 preset's
(``puma560_3dof``, the paper's three joints); for another arm the joint and torque limits
default to its URDF's, and other non-uniform defaults must be given.

:class:`SafeHold` is what the node does when estimates stop (see its docstring).
The arithmetic of a tick, :func:`computed_torque`, is compiled (numba) on arrays of length
n: the controller node and the headless loop of ``ftc_analysis`` call this one function.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from arm_model import dynamics as dyn
from ftc_common.lockstep import WAIT_REPORT_AFTER
from ftc_common.parameters import JOINTS, NODE_ONLY, ROBOT, Param, build, robot_joints
from ftc_controller.joint_trajectory import Limits, ReferenceSource
from ftc_controller.trajectory import (
    DEFAULT_AMPLITUDE,
    DEFAULT_FREQUENCY,
    ResumeBlend,
    Trajectory,
    TrajectoryParams,
)
from puma560_model.jit import entry, refresh
from puma560_model.limits import PUMA560_TORQUE_LIMITS, saturate, saturate_into

MODES = ("ctc", "ctc_nn", "ftc")
#: The PUMA preset's number of joints (the defaults below are its values).
PRESET_JOINTS = 3
#: Trajectory limits of the PUMA preset: its URDF's (src/puma560_description/urdf: +-pi rad,
#: 3 rad/s; another robot's default to its URDF's); the acceleration bound is this
#: package's (the cosine of the paper scenario peaks at 1.07 rad/s^2).
DEFAULT_POSITION_MIN = (-math.pi,) * PRESET_JOINTS
DEFAULT_POSITION_MAX = (math.pi,) * PRESET_JOINTS
DEFAULT_MAX_VELOCITY = (3.0,) * PRESET_JOINTS
DEFAULT_MAX_ACCELERATION = (10.0,) * PRESET_JOINTS


@dataclass(frozen=True)
class ControllerParams:
    """Parameters of :class:`FTCController` and :class:`SafeHold` (units in the table below).
    Per-joint values have one entry per joint of ``robot`` (defaults: the PUMA preset's)."""

    robot: str = "puma560_3dof"
    mode: str = "ftc"
    #: Position and velocity gains (1/s^2, 1/s).  Defaults: critically damped,
    #: omega_n = 10 rad/s per joint (K_P = omega_n^2, K_V = 2 omega_n).
    kp: tuple = (100.0, 100.0, 100.0)
    kv: tuple = (20.0, 20.0, 20.0)
    torque_limits: tuple = PUMA560_TORQUE_LIMITS
    trajectory: TrajectoryParams = TrajectoryParams()
    #: Safe behaviour: PD gains in torque units (N*m/rad, N*m*s/rad) and the time
    #: constant (s) of the low-pass on the finite-difference velocity.
    safe_kp: tuple = (400.0, 700.0, 120.0)
    safe_kd: tuple = (80.0, 140.0, 24.0)
    safe_velocity_filter: float = 0.005
    #: Duration (s) of the blend from the held position back to q_d(t) on resuming.
    resume_blend: float = 1.0
    #: Limits a trajectory is checked against (:mod:`ftc_controller.joint_trajectory`):
    #: joint positions (rad), |velocity| (rad/s), |acceleration| (rad/s^2).
    position_min: tuple = DEFAULT_POSITION_MIN
    position_max: tuple = DEFAULT_POSITION_MAX
    max_velocity: tuple = DEFAULT_MAX_VELOCITY
    max_acceleration: tuple = DEFAULT_MAX_ACCELERATION
    #: A trajectory to follow from the start instead of the cosine: a YAML mapping (a
    #: family of :mod:`ftc_controller.families`, or ``points``), or a trajectory file.
    trajectory_spec: str = ""
    trajectory_file: str = ""

    @property
    def limits(self) -> Limits:
        return Limits(self.position_min, self.position_max, self.max_velocity,
                      self.max_acceleration)  # fmt: skip

    @property
    def joints(self) -> int:
        """n, the joint count of ``robot``."""
        return robot_joints(self.robot)

    @property
    def joint_names(self) -> tuple:
        """The joint names of ``robot``, in chain order."""
        from arm_model.robot import load_robot

        return tuple(load_robot(self.robot).joint_names)

    def validate(self) -> None:
        """Raise ``ValueError`` naming the first parameter that is out of range."""
        if self.mode not in MODES:
            raise ValueError(f"mode must be one of {', '.join(MODES)}, got {self.mode!r}")
        n = self.joints
        for name in ("kp", "kv", "torque_limits", "safe_kp", "safe_kd"):
            v = getattr(self, name)
            if len(v) != n or not all(math.isfinite(x) and x > 0.0 for x in v):
                raise ValueError(f"{name} must be {n} finite numbers > 0, got {list(v)!r}")
        for name, what in (
            ("position_min", "joint_position_min"),
            ("position_max", "joint_position_max"),
            ("max_velocity", "max_velocity"),
            ("max_acceleration", "max_acceleration"),
        ):
            v = getattr(self, name)
            if len(v) != n:
                raise ValueError(f"{what} must have {n} values (one per joint), got {list(v)!r}")
        if any(lo >= hi for lo, hi in zip(self.position_min, self.position_max, strict=True)):
            raise ValueError("joint_position_min must be below joint_position_max per joint")
        for name in ("safe_velocity_filter", "resume_blend"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f"{name} must be finite and >= 0, got {v!r}")


#: Parameters of the ``ftc_controller`` node (``ros2 param describe /ftc_controller <name>``):
#: the one source of :class:`ControllerParams` (:func:`params_from_values`), of the README's
#: table, and of the headless run's reading of the scenario YAML.
NODE_PARAMETERS = (
    ROBOT,
    Param(
        "mode",
        "ftc",
        "Control law: ctc = tau0 (eq. 24 without compensation); ctc_nn = "
        "tau0 + tau_u (eq. 25, paper Fig. 3); ftc = tau0 + tau_u + tau_f (eq. 26, Fig. 5).",
        choices=MODES,
    ),
    Param(
        "kp",
        [100.0, 100.0, 100.0],
        "Position gain K_P per joint (omega_n^2, omega_n = 10 rad/s).",
        1e-6,
        1e6,
        length=JOINTS,
        units="1/s²",
    ),
    Param(
        "kv",
        [20.0, 20.0, 20.0],
        "Velocity gain K_V per joint (2 omega_n: critically damped).",
        1e-6,
        1e4,
        length=JOINTS,
        units="1/s",
    ),
    Param(
        "torque_limits",
        list(PUMA560_TORQUE_LIMITS),
        "Symmetric torque limits per joint; the command is saturated and reported.  "
        "Default: the URDF's effort limits.",
        1e-3,
        1e6,
        length=JOINTS,
        units="N·m",
        robot_default="effort_limit",
    ),
    Param(
        "q0",
        [0.0, 0.0, 0.0],
        "Start of the reference; set equal to the plant's q0.",
        -10.0,
        10.0,
        length=JOINTS,
        units="rad",
        field="trajectory.q0",
    ),
    Param(
        "traj_amplitude",
        list(DEFAULT_AMPLITUDE),
        "Reference amplitude A per joint: q_d = q0 + A (1 - cos(2 pi f t)).",
        -5.0,
        5.0,
        length=JOINTS,
        units="rad",
        field="trajectory.amplitude",
    ),
    Param(
        "traj_frequency",
        list(DEFAULT_FREQUENCY),
        "Reference frequency f per joint; 0.1/0.2/0.3 repeat every 10 s.",
        0.0,
        10.0,
        length=JOINTS,
        units="Hz",
        field="trajectory.frequency",
    ),
    Param(
        "trajectory",
        "",
        "A trajectory to follow from the start instead of the cosine, as a YAML mapping: a "
        "family ({family: point_to_point, seed: 1, moves: 4, ...}, ftc_controller.families) "
        "or points ({joint_names: [...], points: [{time_from_start: 2.0, positions: [...]}], "
        "start: 0.0}); empty = the cosine.",
        field="trajectory_spec",
    ),
    Param(
        "trajectory_file",
        "",
        "A trajectory file (YAML as for trajectory, or CSV) to follow from the start; empty = "
        "none.  Relative paths are relative to the working directory.",
    ),
    Param(
        "joint_position_min",
        list(DEFAULT_POSITION_MIN),
        "Lowest joint position a trajectory may reach (checked on the points and sampled "
        "interpolation); the URDF's.",
        -100.0,
        100.0,
        length=JOINTS,
        units="rad",
        field="position_min",
        robot_default="lower",
    ),
    Param(
        "joint_position_max",
        list(DEFAULT_POSITION_MAX),
        "Highest joint position a trajectory may reach; the URDF's.",
        -100.0,
        100.0,
        length=JOINTS,
        units="rad",
        field="position_max",
        robot_default="upper",
    ),
    Param(
        "max_velocity",
        list(DEFAULT_MAX_VELOCITY),
        "Largest |velocity| a trajectory may give or its interpolation create; the URDF's.",
        1e-6,
        1e3,
        length=JOINTS,
        units="rad/s",
        robot_default="velocity_limit",
    ),
    Param(
        "max_acceleration",
        list(DEFAULT_MAX_ACCELERATION),
        "Largest |acceleration| a trajectory may give or its interpolation create.",
        1e-6,
        1e5,
        length=JOINTS,
        units="rad/s²",
    ),
    Param(
        "stale_ticks",
        5,
        "Consecutive ticks without fresh estimates after which the "
        "controller switches to the safe hold (until then it uses the newest estimates).",
        1,
        100000,
        units="ticks",
        field=NODE_ONLY,
    ),
    Param(
        "stale_timeout",
        0.5,
        "Wall-clock time a measurement may wait for its estimates "
        "before it counts as a missed tick and is answered anyway (lockstep: the plant waits "
        "for the torque); 0 = never (pure lockstep).",
        0.0,
        3600.0,
        units="s",
        field=NODE_ONLY,
    ),
    Param(
        "gap_limit",
        0.0,
        "Real time: a measurement that comes more than this wall time later than its stamp "
        "says (after the one before) is a gap of the graph (the plant's timer or the "
        "transport did not run); the ticks it spans count as missed ticks (safe hold from "
        "stale_ticks on); 0 = off (lockstep, where wall time says nothing).",
        0.0,
        3600.0,
        units="s",
        field=NODE_ONLY,
    ),
    Param(
        "safe_kp",
        [400.0, 700.0, 120.0],
        "Safe hold: PD position gain per joint.",
        1e-6,
        1e6,
        length=JOINTS,
        units="N·m/rad",
    ),
    Param(
        "safe_kd",
        [80.0, 140.0, 24.0],
        "Safe hold: PD damping per joint.",
        1e-6,
        1e6,
        length=JOINTS,
        units="N·m·s/rad",
    ),
    Param(
        "safe_velocity_filter",
        0.005,
        "Safe hold: time constant of the low-pass on the "
        "finite-difference velocity of y; 0 = raw difference.",
        0.0,
        10.0,
        units="s",
    ),
    Param(
        "resume_blend",
        1.0,
        "After a safe hold: time to blend the reference from the "
        "held position back to q_d(t); 0 = jump.",
        0.0,
        100.0,
        units="s",
    ),
    Param(
        "max_estimate",
        1000.0,
        "Estimates beyond this magnitude are refused.",
        1e-3,
        1e9,
        units="rad/s, rad/s²",
        field=NODE_ONLY,
    ),
    Param(
        "diagnostics_period",
        0.1,
        "Period of the /diagnostics status in simulation time; "
        "mode changes are published at once.",
        1e-3,
        3600.0,
        units="s",
        field=NODE_ONLY,
    ),
    WAIT_REPORT_AFTER,
)


def params_from_values(values: dict | None = None) -> ControllerParams:
    """ControllerParams from node parameter values (see :data:`NODE_PARAMETERS`; defaults for
    what is missing, each value checked)."""
    return build(ControllerParams, NODE_PARAMETERS, values)


def unpack_estimate(est):
    """(x2_hat, delta_hat, fault_hat) of an ``Estimate``-like object or a tuple of three
    per-joint sequences."""
    try:
        return est.x2_hat, est.delta_hat, est.fault_hat
    except AttributeError:
        x2, d, f = est
        return x2, d, f


@njit(cache=True, error_model="numpy")
def computed_torque(
    tau, raw, sat, m, h, v, model, use_nn, use_fault, kp, kv, limits, ref, y, x2, dh, fh
):
    """Eq. 24-26 at one tick: the saturated torque into ``tau`` (N*m), the unclipped one
    into ``raw`` and the per-joint clipped flags into ``sat`` (bool); returns ``tau``.

    ``model``: the robot's :class:`arm_model.dynamics.Dynamics`; ``ref`` (3 x n) the rows
    q_d, qd_d, qdd_d; ``y`` (rad), ``x2`` (rad/s), ``dh`` = Delta_hat and ``fh`` = phi_hat
    (rad/s^2), ``kp``, ``kv``, ``limits``: arrays of length n; ``use_nn``/``use_fault``
    select eq. 25/26.  ``m`` (n x n), ``h`` and ``v`` (n) are work arrays (M(y),
    H(y, x2_hat), the commanded acceleration).
    """
    n = tau.shape[0]
    # Commanded acceleration of eq. 24 minus the compensated disturbance (eq. 25, 26).
    for i in range(n):
        v[i] = ref[2, i] + kv[i] * (ref[1, i] - x2[i]) + kp[i] * (ref[0, i] - y[i])
    if use_nn:
        for i in range(n):
            v[i] = v[i] - dh[i]
    if use_fault:
        for i in range(n):
            v[i] = v[i] - fh[i]
    dyn.mass_and_bias_into(m, h, model, y, x2)
    dyn.mass_times_into(raw, m, v)
    for i in range(n):
        raw[i] = raw[i] + h[i]
    saturate_into(tau, sat, raw, limits)
    return tau


def _into(out, values, what: str):
    """Copy the sequence ``values`` into the array ``out`` (ValueError naming ``what`` if its
    length is not the robot's joint count)."""
    if len(values) != out.shape[0]:
        raise ValueError(
            f"{what} must have {out.shape[0]} values (one per joint), got {len(values)}"
        )
    out[:] = values
    return out


class FTCController:
    """Eq. 24-26 on the reference of :mod:`ftc_controller.trajectory`.

    After each :meth:`torque` call, ``reference`` holds (q_d, qd_d, qdd_d) used,
    ``saturated`` the per-joint clip flags, ``raw_torque`` the unclipped command and
    ``saturation_counts`` the number of clipped ticks per joint (n-tuples and a list).
    """

    def __init__(self, params: ControllerParams | None = None):
        self.params = params or ControllerParams()
        self.params.validate()
        p = self.params
        #: The robot's model (:mod:`arm_model.dynamics`), its joint count and names.
        self.model = dyn.load(p.robot)
        n = self.n = p.joints
        self.names = p.joint_names
        self.trajectory = Trajectory(p.trajectory, n)
        initial = initial_trajectory(p)
        if isinstance(initial, TrajectoryParams):
            self.trajectory = Trajectory(initial, n)
            initial = None
        #: The reference: the cosine until a trajectory takes effect (``submit``).
        self.source = ReferenceSource(self.trajectory, self.names, p.limits)
        if initial is not None:
            traj, start = initial
            self.source.submit(traj, "initial", start)
        self._kp = np.array([float(x) for x in p.kp])
        self._kv = np.array([float(x) for x in p.kv])
        self._limits = np.array([float(x) for x in p.torque_limits])
        self._use_nn = p.mode in ("ctc_nn", "ftc")
        self._use_fault = p.mode == "ftc"
        self._blend: ResumeBlend | None = None
        # Work arrays of a tick (computed_torque's arguments).
        self._tau, self._raw = np.zeros(n), np.zeros(n)
        self._sat = np.zeros(n, dtype=np.bool_)
        self._m, self._h, self._v = np.empty((n, n)), np.empty(n), np.empty(n)
        self._ref = np.empty((3, n))
        self._y, self._x2, self._dh, self._fh = (np.empty(n) for _ in range(4))
        # computed_torque's compiled entry for these arguments' types: a per-tick call
        # without numba's typing of the model's arrays (puma560_model.jit.entry).
        self._law = entry(computed_torque, *self._law_args())
        self.reference = self.trajectory.sample(0.0)
        self.raw_torque = (0.0,) * n
        self.saturated = (False,) * n
        self.saturation_counts = [0] * n

    def _law_args(self) -> tuple:
        """The arguments of :func:`computed_torque` (the controller's own arrays; the
        measurement and the estimates copied into ``_y``, ``_x2``, ``_dh``, ``_fh``)."""
        return (
            self._tau, self._raw, self._sat, self._m, self._h, self._v, self.model,
            bool(self._use_nn), bool(self._use_fault), self._kp, self._kv, self._limits,
            self._ref, self._y, self._x2, self._dh, self._fh,
        )  # fmt: skip

    def reference_at(self, t: float):
        """(q_d, qd_d, qdd_d) at t (s), including a resume blend if one is running."""
        ref = self.source.sample(t)
        if self._blend is not None:
            if self._blend.done(t):
                self._blend = None
            else:
                ref = self._blend.apply(t, ref)
        return ref

    def resume_from(self, t: float, q_hold) -> None:
        """Blend the reference from ``q_hold`` (rad) back to q_d(t) over ``resume_blend`` s."""
        blend = ResumeBlend(t, q_hold, self.params.resume_blend)
        self._blend = None if blend.done(t) else blend

    def torque(self, t: float, y, estimate):
        """Torque command tau (N*m, n-tuple, saturated) at time t (s) for measurement y (rad)."""
        x2, dh, fh = unpack_estimate(estimate)
        ref = self.reference_at(t)
        self.reference = ref
        for k in range(3):
            self._ref[k] = ref[k]
        _into(self._y, y, "the measurement")
        _into(self._x2, x2, "x2_hat")
        _into(self._dh, dh, "delta_hat")
        _into(self._fh, fh, "fault_hat")
        self._law(*self._law_args())
        self.raw_torque = tuple(self._raw.tolist())
        self.saturated = tuple(self._sat.tolist())
        for i in range(self.n):
            self.saturation_counts[i] += self.saturated[i]
        return tuple(self._tau.tolist())


def initial_trajectory(p: ControllerParams):
    """What the parameters ``trajectory`` / ``trajectory_file`` give: None (the cosine of
    ``traj_amplitude``/``traj_frequency``), the cosine's :class:`TrajectoryParams` (family
    ``cosine``), or (checked trajectory, start s or None).  ValueError names the parameter."""
    import yaml

    from ftc_controller import families
    from ftc_controller import joint_trajectory as jt

    if p.trajectory_spec and p.trajectory_file:
        raise ValueError("give trajectory or trajectory_file, not both")
    names = p.joint_names
    try:
        if p.trajectory_file:
            traj, start = jt.load_file(p.trajectory_file, names)
            return jt.check(traj, names, p.limits), start
        if not p.trajectory_spec:
            return None
        spec = yaml.safe_load(p.trajectory_spec)
        if isinstance(spec, dict) and "family" in spec:
            got = families.generate(spec, p.trajectory.q0, names, p.limits)
            if isinstance(got, dict):
                return TrajectoryParams(p.trajectory.q0, tuple(got["amplitude"]),
                                        tuple(got["frequency"]))  # fmt: skip
            return got, None
        traj, start = jt.from_mapping(spec, names)
        return jt.check(traj, names, p.limits), start
    except (jt.Refused, OSError, yaml.YAMLError) as err:
        which = "trajectory_file" if p.trajectory_file else "trajectory"
        raise ValueError(f"{which}: {err}") from None


class SafeHold:
    """What the controller does without fresh estimates: brake and hold where the arm is.

    ``tau = G(y) + K_s (q_hold - y) - D_s v_fd``, clipped to the torque limits, where
    q_hold is the measured position when the hold engaged and v_fd a low-passed finite
    difference of y (the observers' x2_hat is exactly what is missing).

    Why this is safe: it needs neither estimates nor the reference, and PD plus gravity
    compensation with positive diagonal gains makes the set point q_hold globally
    asymptotically stable for any inertia (Takegaki & Arimoto 1981: the energy
    0.5 qd'M qd + 0.5 e'K_s e decreases at rate -qd'D_s qd); the friction of eq. 27 only
    adds dissipation, and a bounded fault or position disturbance leaves a bounded offset
    ~ K_s^-1 M phi.  Freezing the moving reference instead would keep the computed-torque
    law, which is the part that needs the missing velocity estimate.  The defaults are
    about M_ii(0) x (100, 20): the same stiffness as the tracking gains.
    """

    def __init__(self, params: ControllerParams | None = None):
        p = params or ControllerParams()
        p.validate()
        self.model = dyn.load(p.robot)
        n = self.n = p.joints
        self._kp = np.array([float(x) for x in p.safe_kp])
        self._kd = np.array([float(x) for x in p.safe_kd])
        self._tf = float(p.safe_velocity_filter)
        self._limits = np.array([float(x) for x in p.torque_limits])
        self._vel = np.zeros(n)
        self._g, self._raw = np.empty(n), np.empty(n)
        self._yb = np.empty(n)
        self._gravity = entry(dyn.gravity_into, self._g, self.model, self._yb)
        self.velocity = (0.0,) * n  # low-passed finite difference of y (rad/s)
        self.q_hold = None
        self._y, self._t = None, None
        self.saturated = (False,) * n

    def update(self, t: float, y) -> None:
        """Feed every measurement y (rad) at t (s), so the velocity is current when needed."""
        y = tuple(float(x) for x in y)
        if len(y) != self.n:
            raise ValueError(f"the measurement must have {self.n} values, got {len(y)}")
        if self._y is not None and t > self._t:
            dt = t - self._t
            g = dt / (self._tf + dt)
            v = self._vel
            for i in range(self.n):
                raw = (y[i] - self._y[i]) / dt
                v[i] = v[i] + g * (raw - v[i])
            self.velocity = tuple(v.tolist())
        self._y, self._t = y, t

    def engage(self, y) -> None:
        """Start holding at the measured position y (rad)."""
        if len(y) != self.n:
            raise ValueError(f"the hold position must have {self.n} values, got {len(y)}")
        self.q_hold = tuple(y)

    def release(self) -> None:
        self.q_hold = None

    @property
    def engaged(self) -> bool:
        return self.q_hold is not None

    def torque(self, y):
        """Hold torque (N*m, n-tuple, saturated) at measurement y; engages at y if not held."""
        if self.q_hold is None:
            self.engage(y)
        yb = _into(self._yb, y, "the measurement")
        g = self._gravity(self._g, self.model, yb)  # H(y, 0) = G(y)
        raw, v = self._raw, self._vel
        for i in range(self.n):
            raw[i] = g[i] + self._kp[i] * (self.q_hold[i] - yb[i]) - self._kd[i] * v[i]
        tau, sat = saturate(raw, self._limits)
        self.saturated = tuple(sat.tolist())
        return tuple(tau.tolist())


def warm_up(params: ControllerParams | None = None) -> None:
    """Load the compiled law and reference (numba cache) with one throwaway tick, so that a
    node's first tick does not pay it."""
    p = params or ControllerParams()
    zero = (0.0,) * p.joints
    FTCController(p).torque(0.0, zero, (zero, zero, zero))
    SafeHold(p).torque(zero)
    ResumeBlend(0.0, zero, 1.0).apply(0.5, Trajectory(p.trajectory, p.joints).sample(0.0))
    from ftc_controller.joint_trajectory import warm_up as trajectory_warm_up

    trajectory_warm_up()


# Cached compiled code of this module that calls into changed modules is compiled anew.
refresh(globals())
