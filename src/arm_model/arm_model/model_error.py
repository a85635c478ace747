"""Model error of a simulated arm: the plant's TRUE dynamics differ from the nominal model.

The controller and the observers use the nominal model of a robot (``arm_model.dynamics``
``load(robot)``).  A model-error preset makes the simulated plant another arm: each link's
mass, centre of mass and inertia off by a drawn amount, reflected rotor inertia (armature)
off or added, joint friction, and a payload at the last link.  :func:`true_dynamics` gives
the plant's model for (robot, preset, seed): a :class:`arm_model.dynamics.ChainDynamics` of
a perturbed :class:`arm_model.kernels.Chain` and the friction terms, per joint::

    tau_friction_i = Fv_i qd_i + Fc_i tanh(qd_i / v_s)      (N m; N for a prismatic joint)

``v_s`` smooths the Coulomb step so that the plant's fixed-step RK4 can integrate it: near
rest the term acts as a damping Fc / v_s, and an RK4 step h stays stable while
h (Fv + Fc / v_s) / M_ii < 2.78 (the RK4 stability bound on the real axis).  v_s is
:data:`SMOOTHING_SPEED` (0.01 rad/s), raised per joint to Fc_i h_ref / M_ii (M_ii of the
true model at the reference pose, h_ref = :data:`REFERENCE_STEP` = 1 ms, the coarsest RK4
step of the shipped scenarios) where that is larger, so that the Coulomb part of the ratio
is at most 1 at a 1 ms step.  At 0.01 rad/s the ratio at the presets' upper bounds would
reach 12 on the Panda's joint 7 at 1 ms (``hard``; 1.2 at 0.1 ms).  Over the seeds 0-49 of
both presets on the shipped arms the ratio at 1 ms is then at most 1.08 (Panda, ``hard``),
v_s at most 0.073 rad/s (UR5, ``hard``), and the PUMA's joints keep 0.01 rad/s (ratio at
most 0.29 for ``puma560_3dof`` at 1 ms, 0.03 at 0.1 ms).  :func:`stiffness` gives the
ratio of a drawn plant for a step, and the plant refuses a draw whose ratio reaches 2.
The friction is dissipative for any draw: qd_i tau_friction_i >= 0.

Presets (``PRESETS``; each number a bound, each draw uniform within it, seeded):

========================  ========  ==========  =========================================
quantity                  typical   hard        what the number is
========================  ========  ==========  =========================================
mass                      ±5 %      ±15 %       relative, per link
centre of mass            ±0.01 m   ±0.03 m     per axis, per link (link frame)
inertia (about the COM)   ±10 %     ±30 %       relative, one factor per link
armature                  ±10 %     ±25 %       relative, of the robot's own armature
armature added            0-10 %    0-30 %      of M_ii at the reference pose (nominal)
viscous friction Fv       0-2 %     0-5 %       of the effort limit, at 1 rad/s
Coulomb friction Fc       0-2 %     0-5 %       of the effort limit
payload mass              0-5 %     0-15 %      of the arm's total mass (its URDF links)
payload COM offset        ±0.05 m   ±0.10 m     per axis, from the tip link's frame
========================  ========  ==========  =========================================

``ideal``: no error (the nominal model itself: for ``puma560_3dof`` the AKB closed form,
every float as without this module).

Where the numbers come from.  They are chosen here, as fractions of the arm's own
quantities (so one preset fits every arm), not taken from a measurement of any arm; what
they are set against is the repository's own data:

* friction: the paper's eq. 27 on the PUMA (``puma560_3dof.yaml``, ``uncertainty``) has a
  viscous 1.0, 1.1, 0.8 N m s/rad, that is 1.0, 0.6, 0.9 % of the effort limits 97.6,
  186.4, 89.4 N m at 1 rad/s; ``typical`` allows up to twice that on top of eq. 27,
  ``hard`` five times, and a Coulomb friction of the same size.
* armature: the PUMA's motor inertias of Armstrong, Khatib & Burdick 1986 (Im1-Im3 =
  1.14, 4.71, 0.827 kg m^2, the armature of ``puma560_3dof.yaml`` and of the AKB closed
  form) are 29, 70 and 71 % of M_ii(0) (3.93, 6.77, 1.16 kg m^2 with them): a geared
  arm's reflected rotor inertia is of the order of its link inertia.  The Panda's and the
  UR5's sidecars have none (not published with the URDFs): the ``added`` term gives them
  up to 10 % (``typical``) or 30 % (``hard``) of M_ii, and ``armature`` is the error of a
  known one (the PUMA's).
* mass, COM, inertia, payload: a few % and 1 cm for a CAD or identified model
  (``typical``), three times that (``hard``); the payload is unknown to the controller.

The reference pose of ``armature added`` is the middle of each joint's limits (0 for a
continuous joint): ``reference_pose``.  Payload: a point mass at the tip link's frame origin
(the sidecar's ``tip_link``) plus the drawn offset, merged into the last moving body (its
mass, first moment and inertia about the body frame's origin).  A link's inertia is
perturbed about its centre of mass and moved back to the body frame with the perturbed
mass and COM, so it stays physical (positive definite, triangle inequality) for any draw.

The PUMA preset ``puma560_3dof`` with an error other than ``ideal`` takes the generic chain
of its URDF: that chain gives the AKB closed form's M(q) to 6e-15 kg m^2 and its velocity
terms to 5e-14 N m, its g(q) to 0.0135 N m (AKB's rounded constants admit no rigid-body
parameters matching g exactly; ``robots/puma560_3dof/puma560_3dof.urdf``), which is then a
part of the model error, small beside the drawn ones.

Draws: ``numpy.random.default_rng(seed)``, in a fixed order (masses, COM offsets, inertia
factors, armature errors, armature additions, viscous, Coulomb, payload mass, payload
offset), all of them for every preset, so the same (robot, preset, seed) gives the same
plant in every run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

#: Smoothing speed of the Coulomb friction, Fc tanh(qd / v_s) (rad/s; m/s for a prismatic
#: joint), the least; raised per joint for the RK4 step (:data:`REFERENCE_STEP`).
SMOOTHING_SPEED = 0.01
#: The RK4 step the smoothing is sized for (s): v_s_i >= Fc_i REFERENCE_STEP / M_ii.
REFERENCE_STEP = 1e-3
#: Largest seed (the plant node's integer parameter range).
MAX_SEED = 2**31 - 1


@dataclass(frozen=True)
class ModelErrorPreset:
    """Bounds of a model error (see the module docstring for units and meaning); signed
    quantities are drawn in [-b, b], the others in [0, b]."""

    name: str
    mass: float = 0.0  # relative, ±
    com: float = 0.0  # m, ± per axis
    inertia: float = 0.0  # relative, ±
    armature: float = 0.0  # relative, ±, of the robot's armature
    armature_added: float = 0.0  # [0, b] x M_ii(reference pose)
    viscous: float = 0.0  # [0, b] x effort limit, per rad/s
    coulomb: float = 0.0  # [0, b] x effort limit
    payload: float = 0.0  # [0, b] x the arm's total mass
    payload_com: float = 0.0  # m, ± per axis

    def check(self) -> None:
        """ValueError naming the first bound out of range."""
        for f in fields(self):
            if f.name == "name":
                continue
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f"model error {self.name!r}: {f.name} must be a finite number")
            if v < 0.0:
                raise ValueError(f"model error {self.name!r}: {f.name} must be >= 0, got {v}")
        for name in ("mass", "inertia", "armature"):
            if getattr(self, name) >= 1.0:
                raise ValueError(
                    f"model error {self.name!r}: {name} must be < 1 (a relative error), "
                    f"got {getattr(self, name)}"
                )

    @property
    def is_ideal(self) -> bool:
        return all(getattr(self, f.name) == 0.0 for f in fields(self) if f.name != "name")


#: The named presets (``PlantParams.model_error``).
PRESETS = {
    "ideal": ModelErrorPreset("ideal"),
    "typical": ModelErrorPreset(
        "typical",
        mass=0.05,
        com=0.01,
        inertia=0.10,
        armature=0.10,
        armature_added=0.10,
        viscous=0.02,
        coulomb=0.02,
        payload=0.05,
        payload_com=0.05,
    ),  # fmt: skip
    "hard": ModelErrorPreset(
        "hard",
        mass=0.15,
        com=0.03,
        inertia=0.30,
        armature=0.25,
        armature_added=0.30,
        viscous=0.05,
        coulomb=0.05,
        payload=0.15,
        payload_com=0.10,
    ),  # fmt: skip
}
PRESET_NAMES = tuple(PRESETS)


@dataclass(frozen=True)
class TrueDynamics:
    """The plant's true dynamics: ``model`` (an ``arm_model.dynamics`` Dynamics) and
    ``friction`` (3 x n: Fv (N m s/rad), Fc (N m), v_s (rad/s) per joint; None for no
    friction, the ``ideal`` preset), with the draws that made them (``draws``: name ->
    array, the values as applied: relative errors, offsets in m, added kg m^2, N m s/rad,
    N m, payload kg and m)."""

    robot: str
    preset: str
    seed: int
    model: object
    friction: np.ndarray | None
    draws: dict

    @property
    def ideal(self) -> bool:
        return self.friction is None


def preset(name) -> ModelErrorPreset:
    """The preset named ``name`` (a :class:`ModelErrorPreset` passes through, checked);
    ValueError listing the known names otherwise."""
    if isinstance(name, ModelErrorPreset):
        name.check()
        return name
    if not isinstance(name, str) or name not in PRESETS:
        raise ValueError(f"model_error must be one of {', '.join(PRESET_NAMES)}, got {name!r}")
    return PRESETS[name]


def check_seed(seed) -> int:
    """``seed`` as an int in [0, MAX_SEED]; ValueError naming ``model_error_seed``."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise ValueError(f"model_error_seed must be an integer, got {seed!r}")
    if not 0 <= int(seed) <= MAX_SEED:
        raise ValueError(f"model_error_seed must be in [0, {MAX_SEED}], got {seed}")
    return int(seed)


def reference_pose(robot) -> np.ndarray:
    """The middle of each joint's limits (0 where a limit is infinite), rad (m)."""
    lo, hi = np.asarray(robot.lower, float), np.asarray(robot.upper, float)
    mid = 0.5 * (lo + hi)
    return np.where(np.isfinite(lo) & np.isfinite(hi), mid, 0.0)


def _point_inertia(m, p) -> np.ndarray:
    """Inertia of a point mass m at p about the origin (kg m^2)."""
    return m * (float(p @ p) * np.eye(3) - np.outer(p, p))


def _robot(robot):
    from arm_model.robot import Robot, load_robot

    return robot if isinstance(robot, Robot) else load_robot(robot)


def perturbed_chain(robot, bounds: ModelErrorPreset, seed: int):
    """(the perturbed kernels.Chain of ``robot``, friction 3 x n, draws): see
    :func:`true_dynamics`."""
    from arm_model import kernels as kn

    robot = _robot(robot)
    chain = robot.model
    n = robot.n
    rng = np.random.default_rng(seed)
    u = rng.uniform
    d_mass = bounds.mass * u(-1.0, 1.0, n)
    d_com = bounds.com * u(-1.0, 1.0, (n, 3))
    d_inertia = bounds.inertia * u(-1.0, 1.0, n)
    d_armature = bounds.armature * u(-1.0, 1.0, n)
    f_added = bounds.armature_added * u(0.0, 1.0, n)
    f_viscous = bounds.viscous * u(0.0, 1.0, n)
    f_coulomb = bounds.coulomb * u(0.0, 1.0, n)
    f_payload = bounds.payload * u(0.0, 1.0)
    d_payload = bounds.payload_com * u(-1.0, 1.0, 3)

    mass = np.empty(n)
    mc = np.empty((n, 3))
    inertia = np.empty((n, 3, 3))
    for i in range(n):
        m = float(chain.mass[i])
        c = chain.mc[i] / m if m > 0.0 else np.zeros(3)
        ic = chain.inertia[i] - _point_inertia(m, c)  # about the COM
        m2 = m * (1.0 + d_mass[i])
        c2 = c + d_com[i]
        mass[i] = m2
        mc[i] = m2 * c2
        inertia[i] = (1.0 + d_inertia[i]) * ic + _point_inertia(m2, c2)
    # The armature: the robot's, off by its relative error, plus a share of M_ii at the
    # reference pose (the nominal chain's, armature included).
    m_ref = kn.crba(chain, reference_pose(robot))
    added = f_added * np.diag(m_ref)
    armature = chain.armature * (1.0 + d_armature) + added
    # The payload: a point mass at the tip frame's origin plus the offset, in the last
    # body's frame.
    payload_mass = f_payload * float(np.sum(chain.mass))
    tip = chain.frame_body.shape[0] - 1
    last = n - 1
    if int(chain.frame_body[tip]) == last:
        p = chain.frame_pos[tip] + chain.frame_rot[tip] @ d_payload
    else:  # the tip frame is not on the last moving body: at its origin plus the offset
        p = d_payload.copy()
    mass[last] += payload_mass
    mc[last] += payload_mass * p
    inertia[last] += _point_inertia(payload_mass, p)
    effort = np.asarray(robot.effort_limit, float)
    true_chain = chain._replace(
        mass=mass,
        mc=np.ascontiguousarray(mc),
        inertia=np.ascontiguousarray(inertia),
        armature=armature,
    )
    fc = f_coulomb * effort
    m_true = np.diag(kn.crba(true_chain, reference_pose(robot)))
    v_s = np.maximum(SMOOTHING_SPEED, fc * REFERENCE_STEP / m_true)
    friction = np.vstack([f_viscous * effort, fc, v_s])
    draws = {
        "mass": d_mass,
        "com": d_com,
        "inertia": d_inertia,
        "armature": d_armature,
        "armature_added": added,
        "viscous": friction[0].copy(),
        "coulomb": friction[1].copy(),
        "payload_mass": payload_mass,
        "payload_com": d_payload,
        "payload_position": p,
    }
    return true_chain, np.ascontiguousarray(friction), draws


def true_dynamics(robot, name="ideal", seed=0) -> TrueDynamics:
    """The plant's true dynamics for ``robot`` (a name, path or Robot) under the model error
    ``name`` (a preset name or a :class:`ModelErrorPreset`) drawn with ``seed``.

    ``ideal``: the nominal model itself (``arm_model.dynamics.load(robot)``, the AKB closed
    form for puma560_3dof) and no friction.  Otherwise a ChainDynamics of the perturbed
    chain, the robot's eq. 27 uncertainty unchanged, and the friction (3 x n)."""
    from arm_model import dynamics as dyn

    bounds = preset(name)
    seed = check_seed(seed)
    key = robot.name if not isinstance(robot, str) else robot
    if bounds.is_ideal and bounds.name == "ideal":
        model = dyn.load(robot) if isinstance(robot, str) else dyn.of(robot)
        return TrueDynamics(str(key), "ideal", seed, model, None, {})
    r = _robot(robot)
    chain, friction, draws = perturbed_chain(r, bounds, seed)
    model = dyn.ChainDynamics(np.int64(dyn.GENERIC), chain, r.uncertainty)
    return TrueDynamics(str(key), bounds.name, seed, model, friction, draws)


def stiffness(true: TrueDynamics, robot, step: float) -> float:
    """The largest h (Fv_i + Fc_i / v_s) / M_ii of the true model at the reference pose
    (``step`` = h, s): the friction's stiffness per RK4 step (stable below 2.78; 0 without
    friction)."""
    if true.friction is None:
        return 0.0
    from arm_model import kernels as kn

    r = _robot(robot)
    m = np.diag(kn.crba(true.model.chain, reference_pose(r)))
    fv, fc, vs = true.friction
    return float(np.max(step * (fv + fc / vs) / m))
