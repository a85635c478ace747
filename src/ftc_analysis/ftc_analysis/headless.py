"""The paper's scenario without ROS: the graph's loop run from the cores alone.

Same cores, same parameter file and the same loop as the graph
(docs/graph_contract.md, "The same loop without ROS")::

    y = plant.measure(); est = observer.reset(y)          # k = 0
    for k in range(N):
        t = seconds(k * tick_ns)
        tau = controller.torque(t, y, est)
        fault = injector.acceleration(t, plant.q, plant.qd, tau)
        plant.step(tau, fault)
        y = plant.measure()
        est = observer.update(y, tau, seconds((k + 1) * tick_ns))

:func:`run` runs this loop compiled (:mod:`ftc_analysis.closed_loop`: one numba function
calling the cores' compiled ticks, the functions the nodes call); :func:`tick_loop` runs it
as written, through the cores' classes; both give the same floats.

Parameters come from ONE ROS 2 parameter YAML file with a section per node (``puma_sim``,
``fault_injector``, ``ftc_observers``, ``ftc_controller``), resolved against each
package's ``NODE_PARAMETERS`` exactly as the nodes declare them; the graph runner passes
the same file to every node with ``--params-file``.  The series also hold the true state
and the true uncertainty Delta (evaluation only: nothing here feeds them back).
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from fault_injector import injector as fi
from ftc_analysis import closed_loop
from ftc_common.parameters import load_scenario
from ftc_common.timebase import seconds, tick_ns
from ftc_controller import law
from ftc_observers import pipeline as obs
from ftc_observers.state import at
from ftc_recording import recorder_parameters
from puma560_description import state_publisher
from puma_sim import plant as ps

#: The scenario file of the paper (installed as share/ftc_analysis/scenarios/paper_scenario.yaml).
PAPER_SCENARIO = Path(__file__).resolve().parents[1] / "scenarios" / "paper_scenario.yaml"
#: The robot the paper's scenario runs (:func:`scenario_for`); any other robot NAME has
#: ``scenarios/NAME_scenario.yaml``.
PAPER_ROBOT = "puma560_3dof"
NAN = float("nan")
NODES = ("puma_sim", "fault_injector", "ftc_observers", "ftc_controller")


#: Each node of the graph and its parameter table: what a scenario file is checked against
#: (``ftc_common.parameters.validate_scenario``), here and in the graph runner.
NODE_TABLES = {
    "puma_sim": ps.NODE_PARAMETERS,
    "fault_injector": fi.NODE_PARAMETERS + fi.FAULT_PARAMETERS,
    "ftc_observers": obs.NODE_PARAMETERS,
    "ftc_controller": law.NODE_PARAMETERS,
    "recorder": recorder_parameters.NODE_PARAMETERS,
    "puma560_state_publisher": state_publisher.NODE_PARAMETERS,
}

#: The node that draws the arm (/tf, /robot_description): it draws the plant's robot.
STATE_PUBLISHER = "puma560_state_publisher"


#: The observer's sensor design (``method: robust``), and the plant's sensor it follows.
OBSERVER_SENSOR = ("sensor_preset", "sensor_noise_std", "sensor_resolution")


def follow_plant_sensor(values: dict, path, overrides: dict | None = None) -> dict:
    """A scenario's observer designs for the scenario's plant sensor unless told otherwise.

    When neither the scenario file at ``path`` nor ``overrides`` gives any of the
    observer's :data:`OBSERVER_SENSOR` parameters, they are set from ``puma_sim``'s sensor
    (its preset, or the resolution and noise std its parameters give): ``--set
    puma_sim.sensor_preset=puma560_encoder`` alone gives a plant with encoders and an
    observer designed for them.  A scenario that states the observer's sensor (a
    deliberate mismatch, say) keeps it.  ``values``: the resolved {node: {name: value}},
    changed in place and returned.
    """
    from ftc_common.parameters import load_node_parameters
    from puma560_model.sensors import resolve_sensor

    given = set(load_node_parameters(path, "ftc_observers"))
    given |= set((overrides or {}).get("ftc_observers", {}))
    if given & set(OBSERVER_SENSOR) or "ftc_observers" not in values:
        return values
    p, o = values["puma_sim"], values["ftc_observers"]
    if p["sensor_preset"] != "none":
        o["sensor_preset"] = p["sensor_preset"]
        return values
    res, sd = resolve_sensor(
        "none", p["quantization"], p["encoder_counts_per_rev"], p["encoder_gear_ratio"],
        p["noise_std"],
    )  # fmt: skip
    o["sensor_resolution"], o["sensor_noise_std"] = [float(r) for r in res], float(sd)
    return values


def follow_plant_robot(values: dict, path, overrides: dict | None = None) -> dict:
    """The state publisher draws the plant's robot unless the scenario file at ``path`` or
    ``overrides`` name its ``robot``; one that names another robot than the plant's is
    refused (ValueError).  ``values``: the resolved {node: {name: value}}, changed in place
    and returned."""
    from ftc_common.parameters import load_node_parameters

    if STATE_PUBLISHER not in values or "puma_sim" not in values:
        return values
    robot = values["puma_sim"]["robot"]
    given = "robot" in load_node_parameters(path, STATE_PUBLISHER)
    given |= "robot" in (overrides or {}).get(STATE_PUBLISHER, {})
    if not given:
        values[STATE_PUBLISHER]["robot"] = robot
    elif values[STATE_PUBLISHER]["robot"] != robot:
        raise ValueError(
            f"{STATE_PUBLISHER}.robot {values[STATE_PUBLISHER]['robot']!r} must equal "
            f"puma_sim.robot {robot!r}: it draws the plant's arm"
        )
    return values


def scenarios_dir() -> Path:
    """The folder of the shipped scenario files: the source tree's, or the installed one."""
    if PAPER_SCENARIO.is_file():
        return PAPER_SCENARIO.parent
    from ament_index_python.packages import get_package_share_directory

    return Path(get_package_share_directory("ftc_analysis")) / "scenarios"


def scenario_file() -> Path:
    """The paper scenario YAML: the source tree's, or the installed copy."""
    return scenarios_dir() / PAPER_SCENARIO.name


def shipped_scenarios() -> dict:
    """{robot: its shipped scenario file}: the paper's for :data:`PAPER_ROBOT`, and every
    ``scenarios/NAME_scenario.yaml`` for robot NAME."""
    folder = scenarios_dir()
    out = {PAPER_ROBOT: folder / PAPER_SCENARIO.name}
    for f in sorted(folder.glob("*_scenario.yaml")):
        if f.name != PAPER_SCENARIO.name:
            out[f.name[: -len("_scenario.yaml")]] = f
    return out


def scenario_for(robot: str) -> Path:
    """The shipped scenario file of the arm_model robot ``robot``: the paper's
    (``paper_scenario.yaml``) for :data:`PAPER_ROBOT`, else ``scenarios/<robot>_scenario.yaml``.
    ValueError, listing the shipped ones, for an unknown robot or a robot without one."""
    from arm_model.robot import shipped_robots

    shipped = shipped_scenarios()
    listing = ", ".join(f"{r} ({f.name})" for r, f in shipped.items())
    if robot not in shipped_robots():
        raise ValueError(
            f"--robot {robot!r}: not a shipped robot ({', '.join(shipped_robots())}); "
            f"the shipped scenarios: {listing}"
        )
    path = shipped.get(robot, scenarios_dir() / f"{robot}_scenario.yaml")
    if not path.is_file():
        raise ValueError(
            f"--robot {robot}: no scenario file {path.name} ships for it; the shipped "
            f"scenarios: {listing} (or give a scenario file with --scenario)"
        )
    return path


@dataclass
class Scenario:
    """Resolved parameter values per node (the nodes' view of the scenario file)."""

    plant: dict
    injector: dict
    observer: dict
    controller: dict
    path: str = ""

    @classmethod
    def load(cls, path=None, overrides: dict | None = None) -> "Scenario":
        """Read ``path`` (default: the paper scenario); ``overrides`` = {node: {name: value}}.

        The whole file is checked first (:func:`ftc_common.parameters.validate_scenario`):
        unknown sections and names, types, ranges and list lengths; ValueError names the
        file and each bad ``section.parameter``.
        """
        path = Path(path) if path else scenario_file()
        vals = follow_plant_sensor(load_scenario(path, NODE_TABLES, overrides), path, overrides)
        follow_plant_robot(vals, path, overrides)
        return cls(
            vals["puma_sim"],
            vals["fault_injector"],
            vals["ftc_observers"],
            vals["ftc_controller"],
            str(path),
        )

    def check(self) -> None:
        """Refuse a scenario whose nodes disagree on what must be shared."""
        if self.plant["rate"] != self.observer["rate"]:
            raise ValueError(
                f"puma_sim.rate {self.plant['rate']} != ftc_observers.rate {self.observer['rate']}"
            )
        for node, v in (("ftc_controller", self.controller), ("fault_injector", self.injector)):
            if list(v["torque_limits"]) != list(self.plant["torque_limits"]):
                raise ValueError(f"{node}.torque_limits must equal puma_sim.torque_limits")
        if list(self.controller["q0"]) != list(self.plant["q0"]):
            raise ValueError("ftc_controller.q0 (reference start) must equal puma_sim.q0")
        for node, v in (
            ("fault_injector", self.injector),
            ("ftc_observers", self.observer),
            ("ftc_controller", self.controller),
        ):
            if v["robot"] != self.plant["robot"]:
                raise ValueError(
                    f"{node}.robot {v['robot']!r} must equal puma_sim.robot "
                    f"{self.plant['robot']!r}: every node models the same arm"
                )
        if not self.plant["duration"] > 0.0:
            raise ValueError("puma_sim.duration must be > 0 for a headless run")


@dataclass
class Series:
    """Time series of one run, sample k at t_k (numpy arrays, N x n for an arm of n joints
    unless noted).

    ``tau`` is the command tau_k held over [t_k, t_{k+1}], ``fault`` the true fault applied
    over the same interval; estimates are those the controller used at t_k.
    """

    mode: str
    t: np.ndarray  # (N,) s
    q: np.ndarray  # true position (rad)
    qd: np.ndarray  # true velocity (rad/s)
    y: np.ndarray  # measurement (rad)
    x1_hat: np.ndarray
    x2_hat: np.ndarray  # rad/s
    delta_hat: np.ndarray  # NN output (rad/s^2)
    delta: np.ndarray  # true Delta(q, qd) of eq. 3 (rad/s^2), evaluation only
    fault_hat: np.ndarray  # filtered EOI (rad/s^2)
    z_eq: np.ndarray  # raw EOI (rad/s^2)
    fault: np.ndarray  # true fault acceleration (rad/s^2)
    tau: np.ndarray  # N*m
    saturated: np.ndarray  # (N, n) bool
    q_ref: np.ndarray
    qd_ref: np.ndarray
    qdd_ref: np.ndarray
    status: np.ndarray  # (N, n) int: 0 normal, 1 fault detected and isolated
    detection_time: np.ndarray  # (n,) s, nan = none (the observer's onset estimate)
    learning: np.ndarray  # (N,) bool
    # The actuator view: the torque-space fault estimate (N*m; M(x̂1) d̂ for the robust
    # method, M(x̂1) φ̂ for the paper's) and the robust method's per-actuator flags (0/1;
    # zeros for the paper method, which has no actuator test).
    torque_fault_hat: np.ndarray
    actuator_status: np.ndarray
    fault_onset: float  # s, nan if no fault armed
    wall_time: float  # s for the loop
    info: dict = field(default_factory=dict)


def build(sc: Scenario):
    """(plant, injector, observer, controller) cores from a scenario, as the nodes build them."""
    sc.check()
    plant = ps.PumaPlant(ps.params_from_values(sc.plant))
    inj = fi.FaultInjector(
        sc.injector["torque_limits"], sc.injector["max_fault"], sc.injector["robot"]
    )
    if sc.injector["arm_on_start"]:
        inj.arm(fi.spec_from_values(sc.injector), now=0.0)
    observer = obs.ObserverPipeline(obs.params_from_values(sc.observer))
    ctrl = law.FTCController(law.params_from_values(sc.controller))
    return plant, inj, observer, ctrl


def tick_loop(plant, inj, observer, ctrl, y, n: int, dt_ns: int, truth: bool = True) -> np.ndarray:
    """The loop of the module docstring over the cores' Python interface, one call per core
    and tick as the nodes make them; the record of :mod:`ftc_analysis.closed_loop` (its
    ``delta`` NaN unless ``truth``)."""
    cl = closed_loop
    nj = plant.n
    rec = np.empty((n, cl.columns(nj)))
    est = observer.estimate()
    scale = plant.params.uncertainty_scale
    delta, work = np.empty(plant.n), ps.plant_work(plant.n)
    nan_delta = np.full(plant.n, np.nan)
    for k in range(n):
        t = seconds(k * dt_ns)
        tau = ctrl.torque(t, y, est)
        fault = inj.acceleration(t, plant.q, plant.qd, tau)
        row = rec[k]
        for off, v in (
            (cl.Q, plant.q),
            (cl.QD, plant.qd),
            (cl.Y, y),
            (cl.X1, est.x1_hat),
            (cl.X2, est.x2_hat),
            (cl.DELTA_HAT, est.delta_hat),
            (cl.FAULT_HAT, est.fault_hat),
            (cl.Z_EQ, est.z_eq),
            (cl.STATUS, est.status),
            (cl.TORQUE_FAULT_HAT, est.torque_fault_hat),
            (cl.ACTUATOR_STATUS, est.actuator_status),
            (cl.FAULT, fault),
            (cl.TAU, tau),
            (cl.SATURATED, ctrl.saturated),
            (cl.Q_REF, ctrl.reference[0]),
            (cl.QD_REF, ctrl.reference[1]),
            (cl.QDD_REF, ctrl.reference[2]),
            (
                cl.DELTA,
                cl.true_uncertainty(delta, plant.model, plant._q, plant._qd, scale, *work)
                if truth
                else nan_delta,
            ),
        ):
            o = at(off, nj)
            row[o : o + nj] = v
        row[at(cl.LEARNING, nj)] = est.learning
        plant.step(tau, fault)
        y = plant.measure()
        est = observer.update(y, tau, seconds((k + 1) * dt_ns))
    return rec


class OracleObserver:
    """The observer pipeline with its velocity and uncertainty estimates replaced by the
    simulator's: x̂2 = q̇ and Δ̂ = Δ(q, q̇) of the plant at the measurement (evaluation only,
    what no observer can know).  The fault estimate, flags and the rest stay the pipeline's.

    What the paper table's baselines give with an exact observer: ``ctc`` reads only x̂2,
    ``ctc_nn`` x̂2 and Δ̂.  Not for ``ftc``: its φ̂ is the pipeline's, estimated against the
    pipeline's own Δ̂, so with the exact Δ̂ the compensation counts Δ − Δ̂ twice.
    ``run(sc, oracle=True)``.
    """

    def __init__(self, pipeline, plant):
        self._pipeline, self._plant = pipeline, plant
        self.diag = pipeline.diag
        self._delta, self._work = np.empty(plant.n), ps.plant_work(plant.n)

    def _exact(self, est):
        p = self._plant
        delta = closed_loop.true_uncertainty(
            self._delta, p.model, p._q, p._qd, p.params.uncertainty_scale, *self._work
        )
        return dataclasses.replace(
            est,
            x2_hat=tuple(float(v) for v in p.qd),
            delta_hat=tuple(float(v) for v in delta),
        )

    def reset(self, y):
        self._pipeline.reset(y)

    def estimate(self):
        return self._exact(self._pipeline.estimate())

    def update(self, y, tau, t):
        return self._exact(self._pipeline.update(y, tau, t))

    def save_weights(self, path):
        self._pipeline.save_weights(path)


def run(
    sc: Scenario,
    duration: float | None = None,
    save_weights=None,
    compiled: bool = True,
    oracle: bool = False,
    trajectories=None,
    truth: bool = True,
) -> Series:
    """Run the loop of the module docstring for ``duration`` s (default puma_sim.duration).

    ``compiled``: the numba-compiled loop (:mod:`ftc_analysis.closed_loop`, the default), or
    :func:`tick_loop` over the cores' Python interface (the same floats, 10-20 times slower).
    ``save_weights``: a path to write the NN weights to after the loop
    (``ObserverPipeline.save_weights``, .npz), e.g. for a pre-training run.
    ``oracle``: the controller gets the true velocity and uncertainty (:class:`OracleObserver`,
    over :func:`tick_loop`): the reference of an exact observer.
    ``puma_sim.plant: mujoco``: the compiled loop cannot call MuJoCo, so the run takes
    :func:`tick_loop` whatever ``compiled`` says (``info["compiled"]`` is False).
    ``trajectories``: trajectories sent to the controller during a recorded run, each taken
    at the tick it took effect there (``[{digest, start_s, tick_ns, message}]``,
    ``bag_series.trajectory_activations``; the series' ``info["trajectories"]``).
    ``truth``: record the plant's true uncertainty Δ (``delta``), an evaluation-only M(q)
    solve per tick; False leaves ``delta`` NaN (a campaign run, which never reads it).
    """
    plant, inj, observer, ctrl = build(sc)
    if trajectories:
        from ftc_controller.joint_trajectory import replay_activations

        ctrl.source.replay(replay_activations(trajectories, ctrl.names, ctrl.params.limits))
    if oracle:
        observer, compiled = OracleObserver(observer, plant), False
    if plant.engine is not None:  # MuJoCo: only through PumaPlant.step
        compiled = False
    dt_ns = tick_ns(sc.plant["rate"])
    n = int(round((duration or sc.plant["duration"]) * 1e9 / dt_ns))
    wall0 = time.perf_counter()
    y = plant.measure()
    observer.reset(y)
    loop = closed_loop.run if compiled else tick_loop
    rec = loop(plant, inj, observer, ctrl, y, n, dt_ns, truth)
    wall = time.perf_counter() - wall0
    if save_weights:
        observer.save_weights(save_weights)
    cl = closed_loop
    nj = plant.n

    def col(off):
        return cl.column(rec, off, nj)

    onset = inj.onset if inj.onset is not None else float("nan")
    return Series(
        mode=ctrl.params.mode,
        t=(np.arange(n, dtype=np.int64) * dt_ns) * 1e-9,  # seconds(k * dt_ns), vectorised
        q=col(cl.Q),
        qd=col(cl.QD),
        y=col(cl.Y),
        x1_hat=col(cl.X1),
        x2_hat=col(cl.X2),
        delta_hat=col(cl.DELTA_HAT),
        delta=col(cl.DELTA),
        fault_hat=col(cl.FAULT_HAT),
        z_eq=col(cl.Z_EQ),
        fault=col(cl.FAULT),
        tau=col(cl.TAU),
        saturated=col(cl.SATURATED) != 0.0,
        q_ref=col(cl.Q_REF),
        qd_ref=col(cl.QD_REF),
        qdd_ref=col(cl.QDD_REF),
        status=col(cl.STATUS).astype(int),
        detection_time=np.array(observer.estimate().detection_time, dtype=float),
        learning=rec[:, at(cl.LEARNING, nj)] != 0.0,
        torque_fault_hat=col(cl.TORQUE_FAULT_HAT),
        actuator_status=col(cl.ACTUATOR_STATUS).astype(int),
        fault_onset=float(onset),
        wall_time=wall,
        info={
            "scenario": sc.path,
            "diverged": plant.diverged,
            "saturation_counts": list(ctrl.saturation_counts),
            "ticks": n,
            "compiled": compiled,
            # The diagnosis' own view (campaign scoring): thresholds (rad/s^2), the time
            # it was armed and the time each joint's flag was raised (s, nan = none).
            "thresholds": list(observer.diag.thresholds),
            # robust: the low-passed test's thresholds and time constant (s; 0 = none).
            "slow_thresholds": list(getattr(observer.diag, "slow_thresholds", (NAN,) * nj)),
            "slow_time_constant": float(getattr(observer.diag, "slow_time_constant", 0.0)),
            "armed_time": float(observer.diag.armed_time),
            "flag_time": list(observer.diag.flag_time),
            # The actuator-space view of the robust method (nan for the paper method).
            "actuator_flag_time": list(getattr(observer.diag, "actuator_flag_time", (NAN,) * nj)),
            "actuator_onset": list(getattr(observer.diag, "actuator_onset", (NAN,) * nj)),
        },
    )


def run_mode(
    mode: str,
    path=None,
    duration: float | None = None,
    overrides: dict | None = None,
    save_weights=None,
) -> Series:
    """The scenario in ``path`` (default: the paper's) with the controller in ``mode``."""
    ov = {k: dict(v) for k, v in (overrides or {}).items()}
    ov.setdefault("ftc_controller", {})["mode"] = mode
    return run(Scenario.load(path, ov), duration, save_weights)
