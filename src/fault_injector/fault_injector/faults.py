"""Fault shapes phi(q, qd, tau) of Van & Kang eq. 1, and the validated fault description.

The plant takes the fault as an additive joint acceleration (rad/s^2), eq. 1/3::

    qdd = M(q)^-1 [tau - H(q, qd) - Delta'] + beta(t - T_f) phi(q, qd, tau)

Shapes (``FaultSpec.shape``), with ``a`` = ``magnitude``, ``f`` = ``frequency`` (Hz),
``p`` = ``phase`` (rad) per joint and t the absolute simulation time (s):

* ``constant``:   phi_i = a_i                                  (rad/s^2)
* ``sinusoid``:   phi_i = a_i sin(2 pi f_i t + p_i)            (rad/s^2)
* ``paper``:      phi   = [0, 6, 4 sin(t)]                     (rad/s^2; the paper's test
  case, sin of t in s read as rad, i.e. 1 rad/s; magnitude/frequency/phase are ignored)
* ``torque_bias``: an actuator adds a constant torque b_i = a_i (N*m)::

      fault acceleration = M(q)^-1 (beta * b)

* ``loss_of_effectiveness``: a fraction eta_i = a_i in [0, 1] of the (saturated) commanded
  torque does not reach joint i::

      fault acceleration = -M(q)^-1 (beta * eta * sat(tau))

For the two actuator faults the profile beta_i acts on actuator i's torque, where the
physical fault is; M(q)^-1 then spreads it over the coupled joints.  For the others it acts
on joint i's acceleration, as eq. 1 writes it.  ``joints`` (1-based) selects the faulty
joints (or actuators); the others get beta_i = 0.

The per-tick evaluation, :func:`fault_acceleration`, is compiled (numba) and takes the spec
as numbers (:meth:`FaultSpec.kernel_args`): the injector node and the headless loop of
``ftc_analysis`` call this one function.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from numba import njit

from fault_injector.profiles import INCIPIENT, PROFILES, profile_value
from puma560_model.akb_model import N_JOINTS, inertia_terms, solve_inertia
from puma560_model.jit import refresh
from puma560_model.limits import MIN_INERTIA_EIGENVALUE, saturate, torque_acceleration_bound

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
ZERO = (0.0, 0.0, 0.0)
#: Shape codes of the compiled :func:`fault_acceleration` (index in SHAPES).
SHAPE_CODE = {name: i for i, name in enumerate(SHAPES)}


@njit(cache=True)
def fault_acceleration(
    shape, incipient, on, magnitude, frequency, phase, rates, t, onset, q, tau, torque_limits
):
    """beta(t - T_f) phi(q, qd, tau) (rad/s^2) of the module docstring at time ``t`` (s).

    ``shape``: SHAPE_CODE; ``incipient``: the eq. 2 profile (else abrupt); ``on``: 1.0 on the
    faulty joints (actuators), 0.0 elsewhere; ``magnitude``, ``frequency`` (Hz), ``phase``
    (rad), ``rates`` (1/s): per joint; ``onset``: resolved T_f (s); ``q``: true positions
    (rad); ``tau``: commanded torque (N*m), clipped to ``torque_limits`` here as the plant does.
    """
    b0 = profile_value(t, onset, incipient, rates[0]) if on[0] else 0.0
    b1 = profile_value(t, onset, incipient, rates[1]) if on[1] else 0.0
    b2 = profile_value(t, onset, incipient, rates[2]) if on[2] else 0.0
    a = magnitude
    if (b0 == 0.0 and b1 == 0.0 and b2 == 0.0) or shape == 0:
        return 0.0, 0.0, 0.0
    if shape == 1:  # constant
        return b0 * a[0], b1 * a[1], b2 * a[2]
    if shape == 2:  # sinusoid
        w = 2.0 * math.pi
        return (
            b0 * a[0] * math.sin(w * frequency[0] * t + phase[0]),
            b1 * a[1] * math.sin(w * frequency[1] * t + phase[1]),
            b2 * a[2] * math.sin(w * frequency[2] * t + phase[2]),
        )
    if shape == 3:  # paper
        return b0 * 0.0, b1 * 6.0, b2 * (4.0 * math.sin(t))
    m = inertia_terms(q)
    if shape == 4:  # torque bias
        return solve_inertia(m, (b0 * a[0], b1 * a[1], b2 * a[2]))
    s, _ = saturate(tau, torque_limits)
    return solve_inertia(m, (-b0 * a[0] * s[0], -b1 * a[1] * s[1], -b2 * a[2] * s[2]))


def paper_fault(t: float) -> tuple:
    """The paper's phi = [0, 6, 4 sin(t)] (rad/s^2) at simulation time ``t`` (s)."""
    return 0.0, 6.0, 4.0 * math.sin(t)


def _numbers(name: str, value, lo: float | None = None) -> tuple:
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__"):
        raise ValueError(f"fault.{name} must be a list of {N_JOINTS} numbers, got {value!r}")
    if len(value) != N_JOINTS:
        raise ValueError(
            f"fault.{name} must have {N_JOINTS} values (one per joint), "
            f"got {len(value)}: {list(value)!r}"
        )
    if not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in value):
        raise ValueError(f"fault.{name} must be numbers, got {list(value)!r}")
    out = tuple(float(x) for x in value)
    if not all(math.isfinite(x) for x in out):
        raise ValueError(f"fault.{name} must be finite (no NaN or inf), got {list(out)!r}")
    if lo is not None and min(out) < lo:
        raise ValueError(f"fault.{name} must be >= {lo:g}, got {list(out)!r}")
    return out


def check_field(name: str, value):
    """One field of a fault description, normalised; ValueError naming ``fault.<name>``.

    These checks need no other field, so they also guard each ``fault.*`` parameter as it
    is set; :meth:`FaultSpec.validate` adds the checks that combine fields.
    """
    if name in ("shape", "profile"):
        choices = SHAPES if name == "shape" else PROFILES
        if not isinstance(value, str) or value not in choices:
            raise ValueError(f"fault.{name} = {value!r}: must be one of {', '.join(choices)}")
        return value
    if name == "joints":
        if isinstance(value, (str, bytes)) or not hasattr(value, "__len__"):
            raise ValueError(f"fault.joints must be a list of joint indices, got {value!r}")
        if not all(isinstance(j, int) and not isinstance(j, bool) for j in value):
            raise ValueError(
                f"fault.joints must be integers (1-based joint indices), got {list(value)!r}"
            )
        bad = [j for j in value if not 1 <= j <= N_JOINTS]
        if bad:
            raise ValueError(f"fault.joints: joint index {bad[0]} out of range 1..{N_JOINTS}")
        if not value:
            raise ValueError("fault.joints must name at least one joint")
        if len(set(value)) != len(value):
            raise ValueError(f"fault.joints lists a joint twice: {list(value)!r}")
        return tuple(sorted(value))
    if name in ("magnitude", "phase"):
        return _numbers(name, value)
    if name in ("frequency", "evolution_rate"):
        return _numbers(name, value, lo=0.0)
    if name == "onset":
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f"fault.onset must be a number of seconds, got {value!r}")
        if not math.isfinite(value):
            raise ValueError(f"fault.onset must be finite, got {value!r}")
        return float(value)
    raise ValueError(f"unknown fault field {name!r}")


@dataclass(frozen=True)
class FaultSpec:
    """A fault as requested: shape, faulty joints, magnitudes, profile of eq. 2, onset."""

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
    evolution_rate: tuple = (1.0, 1.0, 1.0)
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
    def from_values(cls, values: dict) -> "FaultSpec":
        """A FaultSpec from ``{field: value}`` (missing fields take the defaults), validated."""
        unknown = sorted(set(values) - set(cls.FIELDS))
        if unknown:
            raise ValueError(f"unknown fault field(s) {', '.join(unknown)}")
        spec = cls(**{k: check_field(k, v) for k, v in values.items()})
        return spec.validate()

    def validate(self, max_fault: float = math.inf, torque_limits=None) -> "FaultSpec":
        """Return the spec normalised, or raise ValueError naming the first bad field.

        ``max_fault`` (rad/s^2) bounds every fault acceleration the spec can produce (the
        plant refuses larger fault messages, so a fault the injector accepts is one the
        plant applies): the magnitudes of the acceleration shapes, and for the torque-space
        shapes the bound through the inertia, |torque|_2 / MIN_INERTIA_EIGENVALUE
        (puma560_model.limits), of the bias or of the lost share of ``torque_limits``
        (N*m; not checked when None).
        """
        s = FaultSpec(**{k: check_field(k, getattr(self, k)) for k in self.FIELDS})
        faulty = [j - 1 for j in s.joints]
        if s.shape == NONE:
            raise ValueError(
                "fault.shape = 'none': nothing to inject; choose one of " + ", ".join(SHAPES[1:])
            )
        if s.shape in (CONSTANT, SINUSOID):
            big = [s.magnitude[i] for i in faulty if abs(s.magnitude[i]) > max_fault]
            if big:
                raise ValueError(
                    f"fault.magnitude {big[0]:g} rad/s^2 exceeds max_fault {max_fault:g} rad/s^2"
                )
        if s.shape == TORQUE_BIAS:
            bias = [s.magnitude[i] for i in faulty]
            bound = torque_acceleration_bound(bias)
            if bound > max_fault:
                raise ValueError(
                    f"fault.magnitude: a torque bias of |b| = {math.hypot(*bias):g} N*m can "
                    f"accelerate a joint by up to {bound:g} rad/s^2 (|b| / "
                    f"{MIN_INERTIA_EIGENVALUE:g} kg*m^2, the smallest inertia eigenvalue), above "
                    f"max_fault {max_fault:g} rad/s^2 that the plant accepts"
                )
        if s.shape == LOSS_OF_EFFECTIVENESS:
            bad = [s.magnitude[i] for i in faulty if not 0.0 <= s.magnitude[i] <= 1.0]
            if bad:
                raise ValueError(
                    f"fault.magnitude {bad[0]:g}: a loss of effectiveness is a fraction in [0, 1]"
                )
            if torque_limits is not None:
                lost = [s.magnitude[i] * torque_limits[i] for i in faulty]
                bound = torque_acceleration_bound(lost)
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
        per-joint on flags, magnitude, frequency, phase, rates)."""
        on = tuple(1.0 if (i + 1) in self.joints else 0.0 for i in range(N_JOINTS))
        return (
            SHAPE_CODE[self.shape],
            self.profile == INCIPIENT,
            on,
            tuple(map(float, self.magnitude)),
            tuple(map(float, self.frequency)),
            tuple(map(float, self.phase)),
            tuple(map(float, self.evolution_rate)),
        )

    def acceleration(self, t: float, onset: float, q, tau, torque_limits) -> tuple:
        """beta(t - T_f) phi(q, qd, tau) in rad/s^2 at simulation time ``t`` (s).

        ``onset`` is the resolved T_f (s); ``q`` the true joint positions (rad), ``tau`` the
        commanded torque (N*m), clipped to ``torque_limits`` (N*m) as the plant does.
        """
        return fault_acceleration(
            *self.kernel_args(),
            float(t),
            float(onset),
            tuple(map(float, q)),
            tuple(map(float, tau)),
            tuple(map(float, torque_limits)),
        )


def warm_up() -> None:
    """Load the compiled fault evaluation (numba cache) before the first tick."""
    spec = FaultSpec(shape=CONSTANT, joints=(1,), magnitude=(1.0, 0.0, 0.0), onset=0.0)
    spec.acceleration(1.0, 0.0, ZERO, ZERO, (1.0, 1.0, 1.0))


# Cached compiled code of this module that calls into changed modules is compiled anew.
refresh(globals())
