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

:class:`SafeHold` is what the node does when estimates stop (see its docstring).
The arithmetic of a tick, :func:`computed_torque`, is compiled (numba) on 3-tuples: the
controller node and the headless loop of ``ftc_analysis`` call this one function.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from numba import njit

from ftc_common.lockstep import WAIT_REPORT_AFTER
from ftc_common.parameters import NODE_ONLY, Param, build
from ftc_controller.joint_trajectory import Limits, ReferenceSource
from ftc_controller.trajectory import (
    DEFAULT_AMPLITUDE,
    DEFAULT_FREQUENCY,
    ResumeBlend,
    Trajectory,
    TrajectoryParams,
)
from puma560_model.akb_model import N_JOINTS, bias_torque, mass_and_bias, mass_times
from puma560_model.jit import refresh
from puma560_model.joints import JOINT_NAMES
from puma560_model.limits import PUMA560_TORQUE_LIMITS, saturate

MODES = ("ctc", "ctc_nn", "ftc")
#: Trajectory limits: the URDF's (src/puma560_description/urdf: +-pi rad, 3 rad/s); the
#: acceleration bound is this package's (the cosine of the paper scenario peaks at 1.07 rad/s^2).
DEFAULT_POSITION_MIN = (-math.pi,) * 3
DEFAULT_POSITION_MAX = (math.pi,) * 3
DEFAULT_MAX_VELOCITY = (3.0,) * 3
DEFAULT_MAX_ACCELERATION = (10.0,) * 3
ZERO = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class ControllerParams:
    """Parameters of :class:`FTCController` and :class:`SafeHold` (units in the table below)."""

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

    def validate(self) -> None:
        """Raise ``ValueError`` naming the first parameter that is out of range."""
        if self.mode not in MODES:
            raise ValueError(f"mode must be one of {', '.join(MODES)}, got {self.mode!r}")
        for name in ("kp", "kv", "torque_limits", "safe_kp", "safe_kd"):
            v = getattr(self, name)
            if len(v) != N_JOINTS or not all(math.isfinite(x) and x > 0.0 for x in v):
                raise ValueError(f"{name} must be {N_JOINTS} finite numbers > 0, got {list(v)!r}")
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
        length=N_JOINTS,
        units="1/s²",
    ),
    Param(
        "kv",
        [20.0, 20.0, 20.0],
        "Velocity gain K_V per joint (2 omega_n: critically damped).",
        1e-6,
        1e4,
        length=N_JOINTS,
        units="1/s",
    ),
    Param(
        "torque_limits",
        list(PUMA560_TORQUE_LIMITS),
        "Symmetric torque limits per joint; the command is saturated and reported.",
        1e-3,
        1e6,
        length=N_JOINTS,
        units="N·m",
    ),
    Param(
        "q0",
        [0.0, 0.0, 0.0],
        "Start of the reference; set equal to the plant's q0.",
        -10.0,
        10.0,
        length=N_JOINTS,
        units="rad",
        field="trajectory.q0",
    ),
    Param(
        "traj_amplitude",
        list(DEFAULT_AMPLITUDE),
        "Reference amplitude A per joint: q_d = q0 + A (1 - cos(2 pi f t)).",
        -5.0,
        5.0,
        length=N_JOINTS,
        units="rad",
        field="trajectory.amplitude",
    ),
    Param(
        "traj_frequency",
        list(DEFAULT_FREQUENCY),
        "Reference frequency f per joint; 0.1/0.2/0.3 repeat every 10 s.",
        0.0,
        10.0,
        length=N_JOINTS,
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
        length=N_JOINTS,
        units="rad",
        field="position_min",
    ),
    Param(
        "joint_position_max",
        list(DEFAULT_POSITION_MAX),
        "Highest joint position a trajectory may reach; the URDF's.",
        -100.0,
        100.0,
        length=N_JOINTS,
        units="rad",
        field="position_max",
    ),
    Param(
        "max_velocity",
        list(DEFAULT_MAX_VELOCITY),
        "Largest |velocity| a trajectory may give or its interpolation create; the URDF's.",
        1e-6,
        1e3,
        length=N_JOINTS,
        units="rad/s",
    ),
    Param(
        "max_acceleration",
        list(DEFAULT_MAX_ACCELERATION),
        "Largest |acceleration| a trajectory may give or its interpolation create.",
        1e-6,
        1e5,
        length=N_JOINTS,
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
        length=N_JOINTS,
        units="N·m/rad",
    ),
    Param(
        "safe_kd",
        [80.0, 140.0, 24.0],
        "Safe hold: PD damping per joint.",
        1e-6,
        1e6,
        length=N_JOINTS,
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


def _floats(v):
    return float(v[0]), float(v[1]), float(v[2])


def unpack_estimate(est):
    """(x2_hat, delta_hat, fault_hat) of an ``Estimate``-like object or a 3-tuple of 3-tuples."""
    try:
        return est.x2_hat, est.delta_hat, est.fault_hat
    except AttributeError:
        x2, d, f = est
        return x2, d, f


@njit(cache=True)
def computed_torque(use_nn, use_fault, kp, kv, limits, ref, y, x2, dh, fh):
    """Eq. 24-26 at one tick: (tau saturated, raw tau, per-joint clipped flags), N*m.

    ``ref`` = (q_d, qd_d, qdd_d); ``y`` (rad), ``x2`` (rad/s), ``dh`` = Delta_hat and
    ``fh`` = phi_hat (rad/s^2) as 3-tuples; ``use_nn``/``use_fault`` select eq. 25/26.
    """
    qd_, vd, ad = ref
    # Commanded acceleration of eq. 24 minus the compensated disturbance (eq. 25, 26).
    v0 = ad[0] + kv[0] * (vd[0] - x2[0]) + kp[0] * (qd_[0] - y[0])
    v1 = ad[1] + kv[1] * (vd[1] - x2[1]) + kp[1] * (qd_[1] - y[1])
    v2 = ad[2] + kv[2] * (vd[2] - x2[2]) + kp[2] * (qd_[2] - y[2])
    if use_nn:
        v0, v1, v2 = v0 - dh[0], v1 - dh[1], v2 - dh[2]
    if use_fault:
        v0, v1, v2 = v0 - fh[0], v1 - fh[1], v2 - fh[2]
    m, h = mass_and_bias(y, x2)
    mv = mass_times(m, (v0, v1, v2))
    raw = (mv[0] + h[0], mv[1] + h[1], mv[2] + h[2])
    tau, sat = saturate(raw, limits)
    return (tau[0], tau[1], tau[2]), raw, (sat[0], sat[1], sat[2])


class FTCController:
    """Eq. 24-26 on the reference of :mod:`ftc_controller.trajectory`.

    After each :meth:`torque` call, ``reference`` holds (q_d, qd_d, qdd_d) used,
    ``saturated`` the per-joint clip flags, ``raw_torque`` the unclipped command and
    ``saturation_counts`` the number of clipped ticks per joint.
    """

    def __init__(self, params: ControllerParams | None = None):
        self.params = params or ControllerParams()
        self.params.validate()
        p = self.params
        self.trajectory = Trajectory(p.trajectory)
        initial = initial_trajectory(p)
        if isinstance(initial, TrajectoryParams):
            self.trajectory = Trajectory(initial)
            initial = None
        #: The reference: the cosine until a trajectory takes effect (``submit``).
        self.source = ReferenceSource(self.trajectory, JOINT_NAMES, p.limits)
        if initial is not None:
            traj, start = initial
            self.source.submit(traj, "initial", start)
        self._kp = tuple(float(x) for x in p.kp)
        self._kv = tuple(float(x) for x in p.kv)
        self._limits = tuple(float(x) for x in p.torque_limits)
        self._use_nn = p.mode in ("ctc_nn", "ftc")
        self._use_fault = p.mode == "ftc"
        self._blend: ResumeBlend | None = None
        self.reference = self.trajectory.sample(0.0)
        self.raw_torque = ZERO
        self.saturated = (False, False, False)
        self.saturation_counts = [0, 0, 0]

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
        """Torque command tau (N*m, 3-tuple, saturated) at time t (s) for measurement y (rad)."""
        x2, dh, fh = unpack_estimate(estimate)
        ref = self.reference_at(t)
        self.reference = ref
        tau, self.raw_torque, self.saturated = computed_torque(
            self._use_nn,
            self._use_fault,
            self._kp,
            self._kv,
            self._limits,
            ref,
            _floats(y),
            _floats(x2),
            _floats(dh),
            _floats(fh),
        )
        for i in range(3):
            self.saturation_counts[i] += self.saturated[i]
        return tau


def initial_trajectory(p: ControllerParams):
    """What the parameters ``trajectory`` / ``trajectory_file`` give: None (the cosine of
    ``traj_amplitude``/``traj_frequency``), the cosine's :class:`TrajectoryParams` (family
    ``cosine``), or (checked trajectory, start s or None).  ValueError names the parameter."""
    import yaml

    from ftc_controller import families
    from ftc_controller import joint_trajectory as jt

    if p.trajectory_spec and p.trajectory_file:
        raise ValueError("give trajectory or trajectory_file, not both")
    try:
        if p.trajectory_file:
            traj, start = jt.load_file(p.trajectory_file, JOINT_NAMES)
            return jt.check(traj, JOINT_NAMES, p.limits), start
        if not p.trajectory_spec:
            return None
        spec = yaml.safe_load(p.trajectory_spec)
        if isinstance(spec, dict) and "family" in spec:
            got = families.generate(spec, p.trajectory.q0, JOINT_NAMES, p.limits)
            if isinstance(got, dict):
                return TrajectoryParams(p.trajectory.q0, tuple(got["amplitude"]),
                                        tuple(got["frequency"]))  # fmt: skip
            return got, None
        traj, start = jt.from_mapping(spec, JOINT_NAMES)
        return jt.check(traj, JOINT_NAMES, p.limits), start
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
        self._kp = tuple(float(x) for x in p.safe_kp)
        self._kd = tuple(float(x) for x in p.safe_kd)
        self._tf = float(p.safe_velocity_filter)
        self._limits = tuple(float(x) for x in p.torque_limits)
        self.velocity = ZERO  # low-passed finite difference of y (rad/s)
        self.q_hold = None
        self._y, self._t = None, None
        self.saturated = (False, False, False)

    def update(self, t: float, y) -> None:
        """Feed every measurement y (rad) at t (s), so the velocity is current when needed."""
        if self._y is not None and t > self._t:
            dt = t - self._t
            raw = [(y[i] - self._y[i]) / dt for i in range(3)]
            g = dt / (self._tf + dt)
            self.velocity = tuple(
                self.velocity[i] + g * (raw[i] - self.velocity[i]) for i in range(3)
            )
        self._y, self._t = tuple(y), t

    def engage(self, y) -> None:
        """Start holding at the measured position y (rad)."""
        self.q_hold = tuple(y)

    def release(self) -> None:
        self.q_hold = None

    @property
    def engaged(self) -> bool:
        return self.q_hold is not None

    def torque(self, y):
        """Hold torque (N*m, 3-tuple, saturated) at measurement y; engages at y if not held."""
        if self.q_hold is None:
            self.engage(y)
        g = bias_torque(y, ZERO)  # H(y, 0) = G(y)
        raw = tuple(
            float(g[i] + self._kp[i] * (self.q_hold[i] - y[i]) - self._kd[i] * self.velocity[i])
            for i in range(3)
        )
        tau, sat = saturate(raw, self._limits)
        self.saturated = tuple(bool(x) for x in sat)
        return tuple(float(x) for x in tau)


def warm_up(params: ControllerParams | None = None) -> None:
    """Load the compiled law and reference (numba cache) with one throwaway tick, so that a
    node's first tick does not pay it."""
    FTCController(params).torque(0.0, ZERO, (ZERO, ZERO, ZERO))
    SafeHold(params).torque(ZERO)
    ResumeBlend(0.0, ZERO, 1.0).apply(0.5, Trajectory().sample(0.0))
    from ftc_controller.joint_trajectory import warm_up as trajectory_warm_up

    trajectory_warm_up()


# Cached compiled code of this module that calls into changed modules is compiled anew.
refresh(globals())
