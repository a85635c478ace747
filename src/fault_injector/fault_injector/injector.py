"""The fault injector's core: idle -> armed -> active -> cleared, and the fault of each tick.

ROS-free, so the headless run uses it exactly as the node does (docs/graph_contract.md)::

    fault = injector.acceleration(t, plant.q, plant.qd, tau)   # rad/s^2, held over [t, t+tick]

States: ``idle`` (nothing requested), ``armed`` (onset T_f in the future), ``active``
(t >= T_f: the fault of eq. 1-2 is applied), ``cleared`` (a fault was removed).  A new
request replaces the armed or active fault only if it is valid; a refused one changes
nothing.
"""

from __future__ import annotations

import math

import numpy as np

from arm_model import dynamics as dyn
from fault_injector.faults import (
    DEFAULT_ROBOT,
    LOSS_OF_EFFECTIVENESS,
    MAGNITUDE_UNIT,
    SHAPES,
    TORQUE_SHAPES,
    FaultSpec,
    fault_acceleration,
    min_inertia_eigenvalue,
    shape_acceleration,
)
from fault_injector.profiles import ONSET_TOLERANCE, PROFILES, has_started
from ftc_common.lockstep import WAIT_REPORT_AFTER
from ftc_common.parameters import JOINTS, NODE_ONLY, ROBOT, Param, build, joint_default
from puma560_model.jit import entry
from puma560_model.limits import PUMA560_TORQUE_LIMITS

IDLE, ARMED, ACTIVE, CLEARED = "idle", "armed", "active", "cleared"


class FaultInjector:
    """Holds at most one fault and evaluates it per tick, for the arm ``robot`` (an
    ``arm_model`` robot name or path, default the paper's PUMA 560 preset) of ``n`` joints:
    ``torque_limits`` (N*m, default the robot's effort limits) and every vector have n
    values, fault joint indices lie in 1..n.

    >>> inj = FaultInjector()
    >>> spec = FaultSpec(shape="constant", joints=(2,), magnitude=(0.0, 6.0, 0.0), onset=1.0)
    >>> inj.arm(spec, now=0.0)
    'armed: constant on joints [2], abrupt, onset 1 s'
    >>> inj.acceleration(0.5, (0, 0, 0), (0, 0, 0), (0, 0, 0)), inj.state
    ((0.0, 0.0, 0.0), 'armed')
    >>> inj.acceleration(1.0, (0, 0, 0), (0, 0, 0), (0, 0, 0)), inj.state
    ((0.0, 6.0, 0.0), 'active')
    """

    def __init__(
        self, torque_limits=None, max_fault: float = math.inf, robot: str = DEFAULT_ROBOT
    ):
        self.robot = robot
        self.model = dyn.load(robot)
        self.n = n = int(self.model.chain.mass.shape[0])
        if torque_limits is None:
            from arm_model.robot import load_robot

            torque_limits = load_robot(robot).effort_limit
        if len(torque_limits) != n or not all(math.isfinite(x) and x > 0.0 for x in torque_limits):
            raise ValueError(
                f"torque_limits must be {n} finite numbers > 0 (one per joint of {robot}), "
                f"got {list(torque_limits)!r}"
            )
        if not max_fault > 0.0:
            raise ValueError(f"max_fault must be > 0, got {max_fault!r}")
        self.torque_limits = np.array([float(x) for x in torque_limits])
        self.max_fault = max_fault
        if math.isfinite(max_fault):
            min_inertia_eigenvalue(robot)  # computed once per robot, not on the first arm
        self.state = IDLE
        self.spec: FaultSpec | None = None
        self.onset: float | None = None  # resolved T_f (s)
        self.cleared_at: float | None = None  # s
        # Per-tick work arrays: the fault, q, tau, M(q), its factor, the torque.
        self.zero = (0.0,) * n
        self._out, self._q, self._tau, self._rhs = (np.zeros(n) for _ in range(4))
        self._mass, self._factor = np.zeros((n, n)), np.zeros((n, n))

    def arm(self, spec: FaultSpec, now: float) -> str:
        """Request ``spec`` at simulation time ``now`` (s); return a one-line summary.

        Onset < 0 means ``now``; an onset in the future arms the fault, one at ``now``
        activates it (it shows from the next tick).  Raises ValueError naming the field,
        with the current fault left exactly as it was.
        """
        spec = spec.validate(self.max_fault, self.torque_limits, self.robot)
        if spec.onset < 0.0:
            onset = now
        elif spec.onset < now - ONSET_TOLERANCE:
            raise ValueError(
                f"fault.onset = {spec.onset:g} s is in the past (simulation time "
                f"is {now:g} s): give a later time, or a negative onset for now"
            )
        else:
            onset = spec.onset
        replaced = self.state in (ARMED, ACTIVE)
        self.spec, self.onset, self.cleared_at = spec, onset, None
        self._kernel_args = spec.kernel_args()
        self._torque_shape = spec.shape in TORQUE_SHAPES
        # The compiled entry of this shape's evaluation for its arguments' types: a per-tick
        # call without numba's typing of every argument (puma560_model.jit.entry).
        if self._torque_shape:
            self._eval = entry(fault_acceleration, *self._torque_args(0.0))
        else:
            self._eval = entry(shape_acceleration, *self._shape_args(0.0))
        self.state = ACTIVE if has_started(now, onset) else ARMED
        return ("replaced the previous fault; " if replaced else "") + self.summary()

    def clear(self, now: float) -> str:
        """Remove the armed or active fault at ``now`` (s); ValueError if there is none."""
        if self.state not in (ARMED, ACTIVE):
            raise ValueError(f"nothing to clear: no fault armed or active (state {self.state})")
        self.state, self.cleared_at = CLEARED, now
        return f"cleared {self.spec.shape} at t = {now:g} s"

    def needs_torque(self) -> bool:
        """Whether the armed or active fault depends on the commanded torque (loss of
        effectiveness).  Only then must a tick wait for the torque command; every other fault
        is known from the time and the true state, off the loop's critical path."""
        return self.state in (ARMED, ACTIVE) and self.spec.shape == LOSS_OF_EFFECTIVENESS

    def acceleration(self, t: float, q, qd, tau) -> tuple:
        """The fault acceleration beta(t - T_f) phi(q, qd, tau) (rad/s^2) for the tick at ``t``.

        ``q`` (rad), ``qd`` (rad/s): the true state at t; ``tau``: the commanded torque at t
        (N*m); n values each (any sequence), and n floats out (a tuple).  An armed fault
        becomes active on the first tick with t >= T_f.
        """
        if self.state == ARMED and has_started(t, self.onset):
            self.state = ACTIVE
        if self.state != ACTIVE:
            return self.zero
        if not self._torque_shape:
            self._eval(*self._shape_args(float(t)))
            return tuple(self._out.tolist())
        self._q[:] = q
        self._tau[:] = tau
        self._eval(*self._torque_args(float(t)))
        return tuple(self._out.tolist())

    def _shape_args(self, t: float) -> tuple:
        """The arguments of :func:`shape_acceleration` at ``t`` (s)."""
        return (self._out, *self._kernel_args, t, float(self.onset))

    def _torque_args(self, t: float) -> tuple:
        """The arguments of :func:`fault_acceleration` at ``t`` (s), with the injector's q
        and tau arrays."""
        return (
            self._out, self.model, *self._kernel_args, t, float(self.onset), self._q,
            self._tau, self.torque_limits, self._mass, self._factor, self._rhs,
        )  # fmt: skip

    def summary(self) -> str:
        if self.spec is None:
            return self.state
        s = self.spec
        text = (
            f"{self.state}: {s.shape} on joints {list(s.joints)}, {s.profile}, "
            f"onset {self.onset:g} s"
        )
        if self.state == CLEARED:
            text += f", cleared at {self.cleared_at:g} s"
        return text

    def report(self) -> dict:
        """The state as strings (keys and values of a diagnostic_msgs/KeyValue list)."""
        out = {"state": self.state}
        if self.spec is not None:
            s = self.spec
            out.update(
                shape=s.shape,
                joints=str(list(s.joints)),
                magnitude=str(list(s.magnitude)),
                magnitude_unit=MAGNITUDE_UNIT[s.shape],
                frequency_hz=str(list(s.frequency)),
                phase_rad=str(list(s.phase)),
                profile=s.profile,
                evolution_rate_per_s=str(list(s.evolution_rate)),
                onset_s=f"{self.onset:.9f}",
            )
        if self.cleared_at is not None:
            out["cleared_s"] = f"{self.cleared_at:.9f}"
        return out


#: Start-up parameters of the ``fault_injector`` node (read-only): the arguments of
#: :class:`FaultInjector` and the start-up switch.
NODE_PARAMETERS = (
    ROBOT,
    Param(
        "torque_limits",
        list(PUMA560_TORQUE_LIMITS),
        "Torque limits per joint that "
        "the loss of effectiveness applies to; must match the plant's torque_limits.",
        1e-3,
        1e6,
        length=JOINTS,
        units="N·m",
        field=NODE_ONLY,
    ),
    Param(
        "max_fault",
        1000.0,
        "Largest constant/sinusoid magnitude accepted; "
        "the plant refuses larger fault messages (its max_fault).",
        1e-6,
        1e9,
        units="rad/s²",
        field=NODE_ONLY,
    ),
    Param(
        "arm_on_start",
        False,
        "Arm the fault described by the fault.* parameters at "
        "start-up (unattended runs: the paper's fault at 10 s).",
        field=NODE_ONLY,
    ),
    WAIT_REPORT_AFTER,
)

_D = FaultSpec()
#: Fault description, settable at run time; takes effect on the next ~/inject call.  The one
#: source of :class:`~fault_injector.faults.FaultSpec`'s fields (:func:`spec_from_values`).
FAULT_PARAMETERS = (
    Param("fault.shape", _D.shape, "Fault shape phi.", choices=SHAPES, field="shape"),
    Param(
        "fault.joints",
        list(_D.joints),
        "Faulty joints (actuators), 1-based indices, each in 1..n (the robot's joints).",
        1,
        units="1",
        field="joints",
    ),
    Param(
        "fault.magnitude",
        list(_D.magnitude),
        "Per joint: rad/s² (constant, sinusoid), "
        "N·m (torque_bias), fraction in [0, 1] (loss_of_effectiveness); unused by paper.",
        length=JOINTS,
        units="by shape",
        field="magnitude",
    ),
    Param(
        "fault.frequency",
        list(_D.frequency),
        "Sinusoid frequency per joint.",
        0.0,
        length=JOINTS,
        units="Hz",
        field="frequency",
    ),
    Param(
        "fault.phase",
        list(_D.phase),
        "Sinusoid phase per joint.",
        length=JOINTS,
        units="rad",
        field="phase",
    ),
    Param(
        "fault.profile",
        _D.profile,
        "Time profile beta of eq. 2.",
        choices=PROFILES,
        field="profile",
    ),
    Param(
        "fault.evolution_rate",
        list(_D.evolution_rate),
        "Evolution rate phi_i of eq. 2 per joint, > 0 for incipient faults.",
        0.0,
        length=JOINTS,
        units="1/s",
        field="evolution_rate",
    ),
    Param(
        "fault.onset",
        _D.onset,
        "Onset T_f in simulation time; negative = when injected.",
        units="s",
        field="onset",
    ),
)


def spec_from_values(values: dict, n: int | None = None) -> FaultSpec:
    """A FaultSpec from ``fault.*`` parameter values (other names are ignored; defaults for
    what is missing, per-joint ones sized for an arm of ``n`` joints), each value checked
    against :data:`FAULT_PARAMETERS`; the checks that combine fields, and those against the
    robot, are :meth:`FaultSpec.validate`'s."""
    fault = {name: v for name, v in values.items() if name.startswith("fault.")}
    for p in FAULT_PARAMETERS:
        if p.name not in fault and p.length == JOINTS and n is not None:
            fault[p.name] = joint_default(p, n)
    return build(FaultSpec, FAULT_PARAMETERS, fault)
