"""MuJoCo as the physics plant: a serial arm from its URDF, not the controller's model.

ROS-free and dimension-generic (n joints from the robot).  :func:`build_model` compiles the
robot's URDF with MuJoCo (``MjSpec.from_string``) and edits it: fixed base (the URDF root is
MuJoCo's world), gravity from the sidecar, contacts off (the shipped URDFs carry no geoms),
the RK4 integrator at the plant's internal step, the robot's own armature (the sidecar's, part
of its rigid-body model as :mod:`arm_model` computes it) and, per joint, the extra terms of a
real arm, each switchable and all off by default (= the ideal rigid body of
``arm_model.forward_dynamics``):

* ``armature``: extra reflected rotor inertia, kg m^2, added to the robot's;
* ``damping``: viscous damping, N m s/rad (``dof_damping``, explicit in RK4);
* ``frictionloss``: Coulomb friction, N m, MuJoCo's ``frictionloss`` (a constraint solved at
  every RK4 stage: soft, so a held joint creeps at a small speed set by MuJoCo's solref);
* ``joint_limits``: the URDF's position limits as MuJoCo limit constraints.

One tick (:meth:`MujocoPlant.step`) = ``substeps`` ``mj_step`` calls with the torque held:
the command clipped to the torque limits, plus the fault, applied as a generalized force
(``qfrc_applied``).  A fault acceleration a_f (rad/s^2, eq. 1) becomes the joint torque
M(q_k) a_f with MuJoCo's own mass matrix (``mj_fullM``) at the tick's start; a torque fault
(N m; the injector's actuator faults as a torque) is added as it is.

The uncertainty Delta'_i = scale (viscous_i qd_i + amplitude_i sin(frequency_i q_i)) (paper
eq. 27, or the sidecar's ``uncertainty`` block) is subtracted as a generalized force: its
viscous part joins ``dof_damping`` (so it is evaluated at every RK4 stage, exactly as the
built-in plant does), its position part amplitude_i sin(frequency_i q_i) is evaluated once
per substep, at the substep's midpoint predicted from its start (q + h qd / 2, h = internal
step), and held over the substep's four RK4 stages: a second-order rule for that term, where
RK4 evaluates it at every stage (measured: :func:`main`).  It costs one numpy expression per
substep, about 5 µs from Python (``bench/mujoco_costs.py``).

The measurement is the built-in plant's (:func:`puma_sim.plant.measurement`, per joint).
``PumaPlant`` with ``plant: mujoco`` builds this plant on the URDF of its ``robot``.
``import mujoco`` happens in :func:`mujoco_module`, on the first model built; a version
other than :data:`MUJOCO_VERSION` is refused there with one line.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from arm_model import forward_dynamics, load_robot
from ftc_common.exit_codes import EXIT_OK
from puma_sim.plant import measurement

#: The MuJoCo release this plant is written and checked against (requirements.txt).
MUJOCO_VERSION = "4.0.0"


class MujocoPlantError(ValueError):
    """A model MuJoCo does not compile, or a MuJoCo other than :data:`MUJOCO_VERSION`."""


def mujoco_module():
    """``import mujoco``, refused with one line unless it is :data:`MUJOCO_VERSION`."""
    try:
        import mujoco
    except ImportError as e:
        raise MujocoPlantError(
            f"plant 'mujoco' needs the Python package mujoco=={MUJOCO_VERSION} "
            f"(requirements.txt): {e}"
        ) from None
    if mujoco.__version__ != MUJOCO_VERSION:
        raise MujocoPlantError(
            f"plant 'mujoco' needs mujoco=={MUJOCO_VERSION} (requirements.txt), "
            f"found {mujoco.__version__}"
        )
    return mujoco


def _per_joint(name, value, n, default=0.0) -> np.ndarray:
    v = np.full(n, default, dtype=float) if value is None else np.asarray(value, dtype=float)
    if v.shape != (n,) or not np.all(np.isfinite(v)) or np.any(v < 0.0):
        raise ValueError(f"{name} must be {n} finite numbers >= 0, got {np.asarray(value)!r}")
    return v


def build_model(
    robot,
    internal_step: float,
    armature=None,
    damping=None,
    frictionloss=None,
    joint_limits: bool = False,
    extra_damping=None,
):
    """The compiled ``mujoco.MjModel`` of ``robot`` (an ``arm_model.Robot``) as the module
    docstring says.  ``armature`` (kg m^2), ``damping`` (N m s/rad), ``frictionloss`` (N m):
    per joint, None = zeros; ``extra_damping``: more damping (the uncertainty's viscous part).
    Raises :class:`MujocoPlantError` with MuJoCo's own message in one line."""
    mj = mujoco_module()
    n = robot.n
    arm = _per_joint("armature", armature, n)
    damp = _per_joint("damping", damping, n) + _per_joint("extra_damping", extra_damping, n)
    fric = _per_joint("frictionloss", frictionloss, n)
    label = f"{robot.name} ({robot.urdf_path})"
    try:
        spec = mj.MjSpec.from_string(robot.urdf_xml)
        spec.option.integrator = mj.mjtIntegrator.mjINT_RK4
        spec.option.timestep = float(internal_step)
        spec.option.gravity = [float(x) for x in robot.gravity]
        spec.option.disableflags |= int(mj.mjtDisableBit.mjDSBL_CONTACT)
        joints = {j.name: j for j in spec.joints}
        missing = [name for name in robot.joint_names if name not in joints]
        if missing or len(joints) != n:
            raise MujocoPlantError(
                f"{label}: MuJoCo's joints {sorted(joints)} are not the chain's "
                f"{list(robot.joint_names)}"
            )
        on, off = mj.mjtLimited.mjLIMITED_TRUE, mj.mjtLimited.mjLIMITED_FALSE
        for i, name in enumerate(robot.joint_names):
            j = joints[name]
            j.armature = float(robot.armature[i] + arm[i])
            j.damping = [float(damp[i]), 0.0, 0.0]
            j.frictionloss = float(fric[i])
            j.stiffness = [0.0, 0.0, 0.0]
            # The plant clips the torque itself (torque_limits): no second clip here.
            j.actfrclimited = off
            finite = math.isfinite(robot.lower[i]) and math.isfinite(robot.upper[i])
            if joint_limits and finite:
                j.limited = on
                j.range = [float(robot.lower[i]), float(robot.upper[i])]
            else:
                j.limited = off
        model = spec.compile()
    except MujocoPlantError:
        raise
    except ValueError as e:  # MuJoCo's parse and compile errors
        raise MujocoPlantError(f"{label}: MuJoCo: {' '.join(str(e).split())}") from None
    order = [model.joint(name).dofadr[0] for name in robot.joint_names]
    if model.nv != n or order != list(range(n)):
        raise MujocoPlantError(f"{label}: MuJoCo's dofs are not the chain's joints in order")
    return model


class MujocoPlant:
    """A serial arm simulated by MuJoCo, one graph tick per :meth:`step`.

    ``robot``: an ``arm_model.Robot`` or a name/path for ``arm_model.load_robot``.
    ``internal_step`` (s) and ``substeps``: one tick = ``substeps`` RK4 steps.
    ``torque_limits`` (N m, default the URDF's effort limits), ``q0`` (rad), ``qd0`` (rad/s),
    ``armature``/``damping``/``frictionloss``/``joint_limits``: :func:`build_model`.
    ``uncertainty_scale``: times the robot's ``uncertainty`` block (0 = off).
    ``resolution`` (rad per joint, 0 = none), ``noise_std`` (rad), ``noise_seed``: the sensor
    of :func:`puma_sim.plant.measurement`.  ``max_speed`` (rad/s): divergence.
    """

    def __init__(
        self,
        robot="puma560_3dof",
        internal_step: float = 1e-4,
        substeps: int = 10,
        torque_limits=None,
        q0=None,
        qd0=None,
        armature=None,
        damping=None,
        frictionloss=None,
        joint_limits: bool = False,
        uncertainty_scale: float = 0.0,
        resolution=None,
        noise_std: float = 0.0,
        noise_seed: int = 0,
        max_speed: float = 100.0,
    ):
        self.robot = robot if hasattr(robot, "model") else load_robot(robot)
        n = self.n = self.robot.n
        if not (math.isfinite(internal_step) and internal_step > 0.0):
            raise ValueError(f"internal_step must be a finite number > 0, got {internal_step!r}")
        if int(substeps) != substeps or substeps < 1:
            raise ValueError(f"substeps must be an integer >= 1, got {substeps!r}")
        if not (math.isfinite(uncertainty_scale) and uncertainty_scale >= 0.0):
            raise ValueError("uncertainty_scale must be finite and >= 0")
        unc = self.robot.uncertainty
        s = float(uncertainty_scale)
        self._unc_amp = s * np.asarray(unc.amplitude, dtype=float)
        self._unc_freq = np.asarray(unc.frequency, dtype=float)
        self._unc_on = bool(np.any(self._unc_amp != 0.0))
        self.model = build_model(
            self.robot,
            internal_step,
            armature,
            damping,
            frictionloss,
            joint_limits,
            extra_damping=s * np.asarray(unc.viscous, dtype=float),
        )
        self._mj = mujoco_module()
        self.data = self._mj.MjData(self.model)
        self.internal_step, self.substeps = float(internal_step), int(substeps)
        lim = self.robot.effort_limit if torque_limits is None else torque_limits
        self.torque_limits = _per_joint("torque_limits", lim, n)
        if np.any(self.torque_limits <= 0.0):
            raise ValueError("torque_limits must all be > 0")
        self.data.qpos[:] = _per_joint_any("q0", q0, n)
        self.data.qvel[:] = _per_joint_any("qd0", qd0, n)
        self.max_speed = float(max_speed)
        self.resolution = _per_joint("resolution", resolution, n)
        self.noise_std = float(noise_std)
        self._rng = np.random.default_rng(noise_seed)
        self._mass = np.zeros((n, n))
        self._force = np.zeros(n)
        self.k = 0
        self.applied_torque = (0.0,) * n
        self.saturated = (False,) * n
        self.diverged = False
        self._sync()

    def _sync(self):
        self.q = tuple(float(x) for x in self.data.qpos)
        self.qd = tuple(float(x) for x in self.data.qvel)

    @property
    def time(self) -> float:
        """Simulation time k * substeps * internal_step (s)."""
        return self.k * self.substeps * self.internal_step

    def mass_matrix(self) -> np.ndarray:
        """MuJoCo's M(q) at the current state (kg m^2, armature included), n x n."""
        mj, m, d = self._mj, self.model, self.data
        mj.mj_forward(m, d)
        out = np.zeros((self.n, self.n))
        mj.mj_fullM(m, d, out)
        return out

    def step(self, tau, fault=None, fault_torque=None) -> None:
        """Advance one tick with ``tau`` (N m, clipped to the limits), the fault acceleration
        ``fault`` (rad/s^2, eq. 1) and a torque fault ``fault_torque`` (N m) held."""
        mj, m, d = self._mj, self.model, self.data
        tau = np.asarray(tau, dtype=float)
        applied = np.clip(tau, -self.torque_limits, self.torque_limits)
        self.applied_torque = tuple(float(x) for x in applied)
        self.saturated = tuple(bool(x) for x in applied != tau)
        self.k += 1
        if self.diverged:
            return
        force = self._force
        force[:] = applied
        if fault is not None and any(fault):
            mj.mj_forward(m, d)  # the mass matrix at the tick's start
            mj.mj_fullM(m, d, self._mass)
            force += self._mass @ np.asarray(fault, dtype=float)
        if fault_torque is not None:
            force += np.asarray(fault_torque, dtype=float)
        qpos0, qvel0 = d.qpos.copy(), d.qvel.copy()
        amp, freq, hh = self._unc_amp, self._unc_freq, 0.5 * self.internal_step
        for _ in range(self.substeps):
            if self._unc_on:  # at the substep's midpoint, predicted from its start
                d.qfrc_applied[:] = force - amp * np.sin(freq * (d.qpos + hh * d.qvel))
            else:
                d.qfrc_applied[:] = force
            mj.mj_step(m, d)
        if not (np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel))) or (
            np.max(np.abs(d.qvel)) > self.max_speed
        ):
            d.qpos[:], d.qvel[:] = qpos0, qvel0
            self.diverged = True
        self._sync()

    def measure(self):
        """y = r round((q + sigma n) / r) per joint (rad): :func:`puma_sim.plant.measurement`."""
        n = self.n
        z = self._rng.standard_normal(n) if self.noise_std > 0.0 else np.zeros(n)
        return measure_n(self.q, self.noise_std, z, self.resolution)


def _per_joint_any(name, value, n) -> np.ndarray:
    v = np.zeros(n) if value is None else np.asarray(value, dtype=float)
    if v.shape != (n,) or not np.all(np.isfinite(v)):
        raise ValueError(f"{name} must be {n} finite numbers, got {np.asarray(value)!r}")
    return v


def measure_n(q, noise_std, draws, resolution) -> tuple:
    """:func:`puma_sim.plant.measurement` of n joints, as a tuple."""
    q = np.asarray(q, dtype=float)
    y = measurement(
        np.empty(q.shape[0]),
        q,
        float(noise_std),
        np.asarray(draws, dtype=float),
        np.asarray(resolution, dtype=float),
    )
    return tuple(y.tolist())


@njit(cache=True, error_model="numpy")
def reference_tick(model, unc_viscous, unc_amplitude, unc_frequency, q, qd, force, h, n):
    """``n`` RK4 steps of ``h`` s of ``arm_model.forward_dynamics`` with the generalized force
    ``force`` (N m) held and the uncertainty Delta' (per joint viscous qd + amplitude
    sin(frequency q)) evaluated at every stage: the reference the MuJoCo plant is checked
    against.  Returns (q, qd) one tick later (new arrays)."""
    q, qd = q.copy(), qd.copy()
    for _ in range(n):
        a1 = forward_dynamics(
            model, q, qd, force - unc_viscous * qd - unc_amplitude * np.sin(unc_frequency * q)
        )
        q2, v2 = q + 0.5 * h * qd, qd + 0.5 * h * a1
        a2 = forward_dynamics(
            model, q2, v2, force - unc_viscous * v2 - unc_amplitude * np.sin(unc_frequency * q2)
        )
        q3, v3 = q + 0.5 * h * v2, qd + 0.5 * h * a2
        a3 = forward_dynamics(
            model, q3, v3, force - unc_viscous * v3 - unc_amplitude * np.sin(unc_frequency * q3)
        )
        q4, v4 = q + h * v3, qd + h * a3
        a4 = forward_dynamics(
            model, q4, v4, force - unc_viscous * v4 - unc_amplitude * np.sin(unc_frequency * q4)
        )
        q = q + h / 6.0 * (qd + 2.0 * (v2 + v3) + v4)
        qd = qd + h / 6.0 * (a1 + 2.0 * (a2 + a3) + a4)
    return q, qd


def test_torque(robot, t: float, q0, q=None, qd=None) -> np.ndarray:
    """The torque profile of the agreement checks (N m) at ``t`` s: gravity at ``q0`` plus
    2 % of the effort limits as 0.5 Hz sines (phase i rad on joint i); with the state (q, qd)
    at the tick's start also a PD term holding q0 (gains 0.5 and 0.05 times the effort limit
    per rad and rad/s), so that the arm does not fall and tumble (open loop, a falling Panda's
    two trajectories part chaotically within a second from 1e-13 rad: not a model
    difference)."""
    from arm_model import gravity

    e = robot.effort_limit
    q0 = np.asarray(q0, dtype=float)
    tau = gravity(robot.model, q0) + 0.02 * e * np.sin(math.pi * t + np.arange(robot.n))
    if q is not None:
        tau += 0.5 * e * (q0 - np.asarray(q)) - 0.05 * e * np.asarray(qd)
    return tau


def agreement(robot, seconds=2.0, uncertainty_scale=0.0, fault=None, q0=None, feedback=True):
    """Largest |q - q_ref| (rad) and |qd - qd_ref| (rad/s) over ``seconds`` s of 1 ms ticks
    (10 RK4 substeps of 0.1 ms), the MuJoCo plant against :func:`reference_tick`, every extra
    term off, under :func:`test_torque` and a constant fault acceleration ``fault`` (rad/s^2,
    as the torque M(q_k) fault with MuJoCo's mass matrix at each tick's start)."""
    plant = MujocoPlant(robot, 1e-4, 10, q0=q0, uncertainty_scale=uncertainty_scale)
    r = plant.robot
    u = r.uncertainty
    uv, ua = uncertainty_scale * u.viscous, uncertainty_scale * u.amplitude
    q = np.array(plant.q)
    qd = np.zeros(r.n)
    q0 = q.copy()
    eq = ev = 0.0
    for k in range(int(round(seconds * 1e3))):
        t = k * 1e-3
        tau = test_torque(r, t, q0, plant.q, plant.qd) if feedback else test_torque(r, t, q0)
        force = test_torque(r, t, q0, q, qd) if feedback else tau.copy()
        if fault is not None:
            force += plant.mass_matrix() @ np.asarray(fault, dtype=float)
        plant.step(tau, fault)
        q, qd = reference_tick(r.model, uv, ua, u.frequency, q, qd, force, 1e-4, 10)
        eq = max(eq, float(np.max(np.abs(np.array(plant.q) - q))))
        ev = max(ev, float(np.max(np.abs(np.array(plant.qd) - qd))))
    return eq, ev


def builtin_difference(
    seconds: float = 2.0, uncertainty_scale: float = 0.0, fault=None, robot="puma560_3dof", q0=None
):
    """Largest |q_mujoco - q_builtin| (rad), |qd ...| (rad/s) over ``seconds`` s: PumaPlant
    with ``plant: builtin`` and ``plant: mujoco`` (defaults otherwise; the torque limits
    the URDF's effort limits for a robot other than the PUMA preset) under
    :func:`test_torque` of ``robot`` at ``q0`` (default zeros) and the fault acceleration
    ``fault`` (default zero)."""
    from puma_sim.plant import PumaPlant, params_from_values

    r = load_robot(robot)
    z = np.zeros(r.n) if q0 is None else np.asarray(q0, dtype=float)
    values = {"robot": robot, "uncertainty_scale": float(uncertainty_scale), "q0": z.tolist()}
    if r.closed_form != "akb":
        values["torque_limits"] = r.effort_limit.tolist()
    a = PumaPlant(params_from_values(values))
    b = PumaPlant(params_from_values(dict(values, plant="mujoco")))
    fault = np.zeros(r.n) if fault is None else fault
    eq = ev = 0.0
    for k in range(int(round(seconds * 1e3))):
        a.step(tuple(test_torque(r, k * 1e-3, z, a.q, a.qd)), fault)
        b.step(tuple(test_torque(r, k * 1e-3, z, b.q, b.qd)), fault)
        eq = max(eq, float(np.max(np.abs(np.subtract(a.q, b.q)))))
        ev = max(ev, float(np.max(np.abs(np.subtract(a.qd, b.qd)))))
    return eq, ev


def main() -> int:
    """``python -m puma_sim.mujoco_plant``: the agreement figures of the README."""
    q0s = {"puma560_3dof": None, "puma560": None, "panda": [0, -0.785, 0, -2.356, 0, 1.571, 0.785]}
    print("MuJoCo plant vs RK4 of arm_model.forward_dynamics, 2 s, 1 ms ticks of 10 x 0.1 ms:")
    for name, q0 in q0s.items():
        for label, kw in (
            ("ideal, open loop", {"feedback": False}),
            ("ideal", {}),
            ("uncertainty 1", {"uncertainty_scale": 1.0}),
            ("fault 1 rad/s^2", {"fault": np.ones(load_robot(name).n)}),
        ):
            eq, ev = agreement(load_robot(name), q0=q0, **kw)
            print(f"  {name:13s} {label:16s} max |dq| {eq:.1e} rad, max |dqd| {ev:.1e} rad/s")
    print("MuJoCo plant vs the built-in AKB plant (puma560_3dof), 2 s:")
    for label, kw in (
        ("nominal", {}),
        ("uncertainty 1", {"uncertainty_scale": 1.0}),
        ("paper fault", {"fault": (0.0, 6.0, 4.0)}),
    ):
        eq, ev = builtin_difference(**kw)
        print(f"  {label:16s} max |dq| {eq:.1e} rad, max |dqd| {ev:.1e} rad/s")
    return EXIT_OK


if __name__ == "__main__":
    raise SystemExit(main())
