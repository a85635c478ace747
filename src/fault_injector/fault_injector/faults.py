"""Fault shapes phi(q, qd, tau) of Van & Kang eq. 1, and the validated fault description.

The plant takes the fault as an additive joint acceleration (rad/s^2), eq. 1/3::

    qdd = M(q)^-1 [tau - H(q, qd) - Delta'] + beta(t - T_f) phi(q, qd, tau)

Every vector has one value per joint of the arm (n joints; any ``arm_model`` robot, the
paper's PUMA 560 preset ``puma560_3dof`` by default).  Shapes (``FaultSpec.shape``), with
``a`` = ``magnitude``, ``f`` = ``frequency`` (Hz), ``p`` = ``phase`` (rad) per joint and t the
absolute simulation time (s):

* ``constant``:   phi_i = a_i                                  (rad/s^2)
* ``sinusoid``:   phi_i = a_i sin(2 pi f_i t + p_i)            (rad/s^2)
* ``paper``:      phi   = [0, 6, 4 sin(t), 0, ..., 0]          (rad/s^2; the paper's test
  case, sin of t in s read as rad, i.e. 1 rad/s, on joints 1-3 as printed; joints 4..n of a
  longer arm get 0, an arm of fewer than 3 joints refuses it; magnitude/frequency/phase are
  ignored)
* ``torque_bias``: an actuator adds a constant torque b_i = a_i (N*m)::

      fault acceleration = M(q)^-1 (beta * b)

* ``loss_of_effectiveness``: a fraction eta_i = a_i in [0, 1] of the (saturated) commanded
  torque does not reach joint i::

      fault acceleration = -M(q)^-1 (beta * eta * sat(tau))

  M(q) is the robot's (``arm_model.dynamics``: the AKB closed form on the PUMA preset,
  CRBA otherwise, armature included), solved by Cholesky.

For the two actuator faults the profile beta_i acts on actuator i's torque, where the
physical fault is; M(q)^-1 then spreads it over the coupled joints.  For the others it acts
on joint i's acceleration, as eq. 1 writes it.  ``joints`` (1-based) selects the faulty
joints (or actuators); the others get beta_i = 0.

The per-tick evaluation, :func:`fault_acceleration`, is compiled (numba) and takes the spec
as numbers (:meth:`FaultSpec.kernel_args`): the injector node and the headless loop of
``ftc_analysis`` call this one function.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from arm_model import dynamics as dyn
from fault_injector.profiles import INCIPIENT, PROFILES, profile_value
from ftc_common.parameters import ROBOT, robot_joints
from puma560_model.jit import refresh
from puma560_model.limits import MIN_INERTIA_EIGENVALUE

NONE, CONSTANT, SINUSOID, PAPER = "none", "constant", "sinusoid", "paper"
TORQUE_BIAS, LOSS_OF_EFFECTIVENESS = "torque_bias", "loss_of_effectiveness"
SHAPES = (NONE, CONSTANT, SINUSOID, PAPER, TORQUE_BIAS, LOSS_OF_EFFECTIVENESS)
#: Unit of ``magnitude`` per shape (docs, state reports).
MAGNITUDE_UNIT = {
    NONE: "-",
    CONSTANT: "rad/s^2",
    SINUSOID: "rad/s^2",
    PAPER: "(preset)",
    TORQUE_BIAS: "N*m",
    LOSS_OF_EFFECTIVENESS: "fraction of torque",
}
#: The robot a spec is checked against when none is named: the paper's PUMA 560 preset.
DEFAULT_ROBOT = ROBOT.default
#: The paper's phi = [0, 6, 4 sin(t)] is printed for joints 1-3: an arm needs at least this
#: many joints for the ``paper`` shape (joints beyond get 0).
PAPER_JOINTS = 3
ZERO = (0.0,) * PAPER_JOINTS  # the paper preset's zero vector (FaultSpec defaults)
#: Shape codes of the compiled :func:`fault_acceleration` (index in SHAPES).
SHAPE_CODE = {name: i for i, name in enumerate(SHAPES)}
#: Joint positions sampled for the smallest inertia eigenvalue of a generic arm, the seed
#: of the draw, and the share of the sampled minimum taken as the bound (a margin for the
#: positions the sample missed).
EIGENVALUE_SAMPLES, EIGENVALUE_SEED, EIGENVALUE_MARGIN = 4096, 0, 0.9


@njit(cache=True, error_model="numpy")
def _shape_into(out, shape, incipient, on, magnitude, frequency, phase, rates, t, onset):
    """beta_i into ``out``, then the acceleration shapes applied: True when ``out`` is the
    fault, False for the torque-space shapes (``out`` then holds beta)."""
    n = out.shape[0]
    started = False
    for i in range(n):  # beta_i, 0 off the faulty joints
        b = profile_value(t, onset, incipient, rates[i]) if on[i] else 0.0
        out[i] = b
        if b != 0.0:
            started = True
    a = magnitude
    if not started or shape == 0:
        for i in range(n):
            out[i] = 0.0
        return True
    if shape == 1:  # constant
        for i in range(n):
            out[i] = out[i] * a[i]
        return True
    if shape == 2:  # sinusoid
        w = 2.0 * math.pi
        for i in range(n):
            out[i] = out[i] * a[i] * math.sin(w * frequency[i] * t + phase[i])
        return True
    if shape == 3:  # paper: [0, 6, 4 sin(t)] on joints 1-3, 0 beyond
        b1, b2 = out[1], out[2]
        for i in range(n):
            out[i] = out[i] * 0.0
        out[1] = b1 * 6.0
        out[2] = b2 * (4.0 * math.sin(t))
        return True
    return False


@njit(cache=True, error_model="numpy")
def fault_acceleration(
    out, model, shape, incipient, on, magnitude, frequency, phase, rates, t, onset, q, tau,
    torque_limits, mass, factor, rhs,
):  # fmt: skip
    """beta(t - T_f) phi(q, qd, tau) (rad/s^2) of the module docstring at time ``t`` (s),
    into ``out`` (n); returns ``out``.

    ``model``: the arm (``arm_model.dynamics.Dynamics``) whose M(q) maps the torque-space
    faults; ``shape``: SHAPE_CODE; ``incipient``: the eq. 2 profile (else abrupt); ``on``:
    1.0 on the faulty joints (actuators), 0.0 elsewhere; ``magnitude``, ``frequency`` (Hz),
    ``phase`` (rad), ``rates`` (1/s): per joint; ``onset``: resolved T_f (s); ``q``: true
    positions (rad); ``tau``: commanded torque (N*m), clipped to ``torque_limits`` here as
    the plant does.  Work arrays: ``mass``, ``factor`` (n x n), ``rhs`` (n).
    """
    if _shape_into(out, shape, incipient, on, magnitude, frequency, phase, rates, t, onset):
        return out
    n = out.shape[0]
    a = magnitude
    dyn.mass_matrix_into(mass, model, q)
    if shape == 4:  # torque bias
        for i in range(n):
            rhs[i] = out[i] * a[i]
    else:  # loss of effectiveness, of the saturated torque
        for i in range(n):
            s = min(max(tau[i], -torque_limits[i]), torque_limits[i])
            rhs[i] = -out[i] * a[i] * s
    return dyn.solve_into(out, mass, rhs, factor)


@njit(cache=True, error_model="numpy")
def shape_acceleration(out, shape, incipient, on, magnitude, frequency, phase, rates, t, onset):
    """:func:`fault_acceleration` of the shapes that need neither the model nor q, tau
    (none, constant, sinusoid, paper: the same operations), into ``out``; returns ``out``.
    Without the model among the arguments a call from Python costs a fraction (numba
    types every argument at each call)."""
    _shape_into(out, shape, incipient, on, magnitude, frequency, phase, rates, t, onset)
    return out


#: Shapes whose fault goes through M(q)^-1 (need the model, q and tau).
TORQUE_SHAPES = (TORQUE_BIAS, LOSS_OF_EFFECTIVENESS)


def paper_fault(t: float, n: int = PAPER_JOINTS) -> tuple:
    """The paper's phi = [0, 6, 4 sin(t)] (rad/s^2) at simulation time ``t`` (s), for an arm
    of ``n`` >= 3 joints (joints 4..n get 0)."""
    if n < PAPER_JOINTS:
        raise ValueError(f"the paper fault needs at least {PAPER_JOINTS} joints, got {n}")
    return (0.0, 6.0, 4.0 * math.sin(t)) + (0.0,) * (n - PAPER_JOINTS)


@functools.lru_cache(maxsize=32)
def min_inertia_eigenvalue(robot: str = DEFAULT_ROBOT) -> float:
    """A lower bound (kg*m^2) of the smallest eigenvalue of the robot's M(q) over its joint
    range: through it a torque b accelerates any joint by at most |b|_2 / bound.

    The PUMA 560 preset (AKB closed form): ``puma560_model.limits.MIN_INERTIA_EIGENVALUE``
    (1.08, from a grid over q2, q3, the only joints M depends on).  Any other arm:
    :data:`EIGENVALUE_MARGIN` times the smallest eigenvalue of M(q) at
    :data:`EIGENVALUE_SAMPLES` positions drawn uniformly in the joint limits ([-pi, pi] for
    an unlimited joint), seed :data:`EIGENVALUE_SEED` (a sampled estimate, computed once per
    robot and process).
    """
    model = dyn.load(robot)
    if model.closed_form == dyn.AKB:
        return MIN_INERTIA_EIGENVALUE
    from arm_model.robot import load_robot

    r = load_robot(robot)
    lo = np.where(np.isfinite(r.lower), r.lower, -math.pi)
    hi = np.where(np.isfinite(r.upper), r.upper, math.pi)
    rng = np.random.default_rng(EIGENVALUE_SEED)
    qs = lo + (hi - lo) * rng.random((EIGENVALUE_SAMPLES, r.n))
    m = np.empty((r.n, r.n))
    low = math.inf
    for q in qs:
        dyn.mass_matrix_into(m, model, q)
        low = min(low, float(np.linalg.eigvalsh(m)[0]))
    return EIGENVALUE_MARGIN * low


def torque_acceleration_bound(torque, min_eigenvalue: float = MIN_INERTIA_EIGENVALUE) -> float:
    """The largest joint acceleration (rad/s^2) that ``torque`` (N*m per joint) can cause
    through M(q)^-1 at any joint position: |torque|_2 / ``min_eigenvalue`` (kg*m^2, the
    robot's :func:`min_inertia_eigenvalue`)."""
    return sum(float(x) ** 2 for x in torque) ** 0.5 / min_eigenvalue


def _numbers(name: str, value, n: int | None, lo: float | None = None) -> tuple:
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__"):
        count = f"{n} " if n is not None else ""
        raise ValueError(f"fault.{name} must be a list of {count}numbers, got {value!r}")
    if n is not None and len(value) != n:
        raise ValueError(
            f"fault.{name} must have {n} values (one per joint), got {len(value)}: {list(value)!r}"
        )
    if not value:
        raise ValueError(f"fault.{name} must have one value per joint, got none")
    if not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in value):
        raise ValueError(f"fault.{name} must be numbers, got {list(value)!r}")
    out = tuple(float(x) for x in value)
    if not all(math.isfinite(x) for x in out):
        raise ValueError(f"fault.{name} must be finite (no NaN or inf), got {list(out)!r}")
    if lo is not None and min(out) < lo:
        raise ValueError(f"fault.{name} must be >= {lo:g}, got {list(out)!r}")
    return out


def check_field(name: str, value, robot: str = DEFAULT_ROBOT):
    """One field of a fault description, normalised; ValueError naming ``fault.<name>``.

    Per-joint lists must have one value per joint of ``robot`` (an ``arm_model`` robot
    name or path), joint indices lie in 1..n.  These checks need no other field, so they
    also guard each ``fault.*`` parameter as it is set; :meth:`FaultSpec.validate` adds the
    checks that combine fields.
    """
    if name in ("shape", "profile"):
        choices = SHAPES if name == "shape" else PROFILES
        if not isinstance(value, str) or value not in choices:
            raise ValueError(f"fault.{name} = {value!r}: must be one of {', '.join(choices)}")
        return value
    n = robot_joints(robot)
    if name == "joints":
        if isinstance(value, (str, bytes)) or not hasattr(value, "__len__"):
            raise ValueError(f"fault.joints must be a list of joint indices, got {value!r}")
        if not all(isinstance(j, int) and not isinstance(j, bool) for j in value):
            raise ValueError(
                f"fault.joints must be integers (1-based joint indices), got {list(value)!r}"
            )
        bad = [j for j in value if not 1 <= j <= n]
        if bad:
            raise ValueError(
                f"fault.joints: joint index {bad[0]} out of range 1..{n} "
                f"(the {n} joints of {robot})"
            )
        if not value:
            raise ValueError("fault.joints must name at least one joint")
        if len(set(value)) != len(value):
            raise ValueError(f"fault.joints lists a joint twice: {list(value)!r}")
        return tuple(sorted(value))
    if name in ("magnitude", "phase"):
        return _numbers(name, value, n)
    if name in ("frequency", "evolution_rate"):
        return _numbers(name, value, n, lo=0.0)
    if name == "onset":
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f"fault.onset must be a number of seconds, got {value!r}")
        if not math.isfinite(value):
            raise ValueError(f"fault.onset must be finite, got {value!r}")
        return float(value)
    raise ValueError(f"unknown fault field {name!r}")


@dataclass(frozen=True)
class FaultSpec:
    """A fault as requested: shape, faulty joints, magnitudes, profile of eq. 2, onset.

    The per-joint fields have one value per joint of the robot the spec is validated for
    (:meth:`validate`); the defaults are the paper preset's (3 joints).
    """

    shape: str = PAPER
    #: Faulty joints (actuators for the actuator faults), 1-based.
    joints: tuple = (1, 2, 3)
    #: Per joint: rad/s^2 (constant, sinusoid), N*m (torque_bias), fraction
    #: (loss_of_effectiveness).
    magnitude: tuple = ZERO
    #: Sinusoid frequency per joint (Hz).
    frequency: tuple = ZERO
    #: Sinusoid phase per joint (rad).
    phase: tuple = ZERO
    #: "abrupt" (step) or "incipient" (eq. 2 with rate evolution_rate).
    profile: str = "abrupt"
    #: phi_i of eq. 2 per joint (1/s); > 0 on the faulty joints of an incipient fault.
    evolution_rate: tuple = (1.0,) * PAPER_JOINTS
    #: Onset T_f in s of simulation time; negative = when the fault is injected.
    onset: float = -1.0

    FIELDS = (
        "shape",
        "joints",
        "magnitude",
        "frequency",
        "phase",
        "profile",
        "evolution_rate",
        "onset",
    )

    @classmethod
    def from_values(cls, values: dict, robot: str = DEFAULT_ROBOT) -> "FaultSpec":
        """A FaultSpec from ``{field: value}`` (missing fields take the defaults), validated
        for ``robot``."""
        unknown = sorted(set(values) - set(cls.FIELDS))
        if unknown:
            raise ValueError(f"unknown fault field(s) {', '.join(unknown)}")
        spec = cls(**{k: check_field(k, v, robot) for k, v in values.items()})
        return spec.validate(robot=robot)

    def validate(
        self, max_fault: float = math.inf, torque_limits=None, robot: str = DEFAULT_ROBOT
    ) -> "FaultSpec":
        """Return the spec normalised, or raise ValueError naming the first bad field.

        Per-joint fields and joint indices are checked against ``robot``'s joints.
        ``max_fault`` (rad/s^2) bounds every fault acceleration the spec can produce (the
        plant refuses larger fault messages, so a fault the injector accepts is one the
        plant applies): the magnitudes of the acceleration shapes, and for the torque-space
        shapes the bound through the inertia, |torque|_2 / :func:`min_inertia_eigenvalue`
        of ``robot``, of the bias or of the lost share of ``torque_limits`` (N*m; not
        checked when None).
        """
        s = FaultSpec(**{k: check_field(k, getattr(self, k), robot) for k in self.FIELDS})
        faulty = [j - 1 for j in s.joints]
        if s.shape == NONE:
            raise ValueError(
                "fault.shape = 'none': nothing to inject; choose one of " + ", ".join(SHAPES[1:])
            )
        if s.shape == PAPER and len(s.magnitude) < PAPER_JOINTS:
            raise ValueError(
                f"fault.shape = 'paper' is the paper's phi on joints 1-{PAPER_JOINTS}: "
                f"{robot} has {len(s.magnitude)} joints"
            )
        if s.shape in (CONSTANT, SINUSOID):
            big = [s.magnitude[i] for i in faulty if abs(s.magnitude[i]) > max_fault]
            if big:
                raise ValueError(
                    f"fault.magnitude {big[0]:g} rad/s^2 exceeds max_fault {max_fault:g} rad/s^2"
                )
        if s.shape == TORQUE_BIAS:
            bias = [s.magnitude[i] for i in faulty]
            low = min_inertia_eigenvalue(robot) if math.isfinite(max_fault) else math.inf
            bound = torque_acceleration_bound(bias, low)
            if bound > max_fault:
                raise ValueError(
                    f"fault.magnitude: a torque bias of |b| = {math.hypot(*bias):g} N*m can "
                    f"accelerate a joint by up to {bound:g} rad/s^2 (|b| / "
                    f"{low:g} kg*m^2, the smallest inertia eigenvalue), above "
                    f"max_fault {max_fault:g} rad/s^2 that the plant accepts"
                )
        if s.shape == LOSS_OF_EFFECTIVENESS:
            bad = [s.magnitude[i] for i in faulty if not 0.0 <= s.magnitude[i] <= 1.0]
            if bad:
                raise ValueError(
                    f"fault.magnitude {bad[0]:g}: a loss of effectiveness is a fraction in [0, 1]"
                )
            if torque_limits is not None:
                if len(torque_limits) != len(s.magnitude):
                    raise ValueError(
                        f"torque_limits must have {len(s.magnitude)} values (one per joint "
                        f"of {robot}), got {len(torque_limits)}"
                    )
                lost = [s.magnitude[i] * torque_limits[i] for i in faulty]
                low = min_inertia_eigenvalue(robot) if math.isfinite(max_fault) else math.inf
                bound = torque_acceleration_bound(lost, low)
                if bound > max_fault:
                    raise ValueError(
                        f"fault.magnitude: losing {list(s.magnitude)} of the torque limits "
                        f"can accelerate a joint by up to {bound:g} rad/s^2, above max_fault "
                        f"{max_fault:g} rad/s^2 that the plant accepts"
                    )
        if s.profile == INCIPIENT:
            zero = [i + 1 for i in faulty if s.evolution_rate[i] <= 0.0]
            if zero:
                raise ValueError(
                    f"fault.evolution_rate of joint {zero[0]} must be > 0 for an "
                    "incipient fault (eq. 2: phi_i > 0)"
                )
        return s

    def kernel_args(self) -> tuple:
        """The spec as the numbers :func:`fault_acceleration` takes (shape code, incipient,
        per-joint on flags, magnitude, frequency, phase, rates: arrays of one value per
        joint, as many as ``magnitude`` has, i.e. the joints of the robot the spec was
        validated for)."""
        n = len(self.magnitude)
        on = np.array([1.0 if (i + 1) in self.joints else 0.0 for i in range(n)])
        return (
            SHAPE_CODE[self.shape],
            self.profile == INCIPIENT,
            on,
            np.array(self.magnitude, dtype=float),
            np.array(self.frequency, dtype=float),
            np.array(self.phase, dtype=float),
            np.array(self.evolution_rate, dtype=float),
        )

    def acceleration(
        self, t: float, onset: float, q, tau, torque_limits, robot: str = DEFAULT_ROBOT
    ) -> tuple:
        """beta(t - T_f) phi(q, qd, tau) in rad/s^2 at simulation time ``t`` (s), on
        ``robot`` (allocating; the injector's per-tick path is
        :meth:`fault_injector.injector.FaultInjector.acceleration`).

        ``onset`` is the resolved T_f (s); ``q`` the true joint positions (rad), ``tau`` the
        commanded torque (N*m), clipped to ``torque_limits`` (N*m) as the plant does.
        """
        n = len(self.magnitude)
        out = fault_acceleration(
            np.empty(n),
            dyn.load(robot),
            *self.kernel_args(),
            float(t),
            float(onset),
            np.asarray(q, dtype=float),
            np.asarray(tau, dtype=float),
            np.asarray(torque_limits, dtype=float),
            np.empty((n, n)),
            np.empty((n, n)),
            np.empty(n),
        )
        return tuple(out.tolist())


def idle_kernel_args(n: int) -> tuple:
    """:meth:`FaultSpec.kernel_args` of no fault on an arm of ``n`` joints (shape none)."""
    z = np.zeros(n)
    return (SHAPE_CODE[NONE], False, z, z.copy(), z.copy(), z.copy(), z.copy())


def warm_up(robot: str = DEFAULT_ROBOT) -> None:
    """Load the compiled fault evaluation (numba cache) for ``robot`` before the first tick."""
    n = robot_joints(robot)
    spec = FaultSpec(
        shape=TORQUE_BIAS,
        joints=(1,),
        magnitude=(1.0,) + (0.0,) * (n - 1),
        frequency=(0.0,) * n,
        phase=(0.0,) * n,
        evolution_rate=(1.0,) * n,
        onset=0.0,
    )
    spec.acceleration(1.0, 0.0, np.zeros(n), np.zeros(n), np.ones(n), robot)


# Cached compiled code of this module that calls into changed modules is compiled anew.
refresh(globals())
