"""Scenario sets: a YAML file of grids and seeded random samples, expanded into runs.

Schema (every field is checked; an error names the file and the field, e.g.
``smoke.yaml: groups[1].magnitude[0]: must be a number``)::

    name: smoke                    # set name (results/campaign/<name>/)
    description: "..."             # free text
    robot: puma560_3dof            # the arm (arm_model robot with a shipped scenario file),
                                   # or a list of arms: the default of every group's robot
                                   # axis; default the PUMA preset.  Per-joint lists and
                                   # joint indices follow each run's arm
    seed: 2013                     # root of numpy.random.SeedSequence (sampling, noise)
    duration: 12.0                 # s of simulated time per run (default for groups)
    calibration_runs: 2            # fault-free runs per arm, sensor, model error (momentum)
    ctc_nn_every: 0                # also run ctc_nn on every n-th faulty run (0 = never)
    plants:                        # optional: every run (calibration runs too) on each of
      builtin: {}                  # these plants, with the same draws and seeds; default
      mujoco:                      # {builtin: {}} (the plant node's own model and RK4)
        plant: mujoco              # builtin or mujoco (puma_sim.mujoco_plant)
        armature: [0.2, 0.34, 0.06]      # MuJoCo only, per joint (or one number for
        damping: [1.0, 1.9, 0.9]         # every joint): the plant node's mujoco_armature
        frictionloss: [1.0, 1.9, 0.9]    # (kg m^2), mujoco_damping (N m s/rad),
        joint_limits: true               # mujoco_frictionloss (N m), mujoco_joint_limits
        design: nn_weights_puma560_3dof_mujoco_plants.yaml  # optional: the robust method's
                                   # design identified on this plant (fit_diagnosis --set
                                   # ... --out; a file of ftc_observers/data or a path);
                                   # default the nominal one
                                   # a plant after the first suffixes its run ids:
                                   # bias-00003@mujoco
    model_error_arms: 8            # optional: the plants of a model error preset are this
                                   # many arms (draws of the preset), each run on one of
                                   # them; default: every run its own draw
    identify:                      # optional: the robust method on each such arm takes a
      runs: 10                     # design identified on fault-free operation of that arm
      hold_out: 10                 # (ftc_analysis.fit_diagnosis --model-error-seed, these
      duration: 15.0               # its options; made before the runs, kept in the output
      amplitude: [0.8, 0.5, 0.5]   # directory's designs/), as a user identifies the arm
      frequency: [0.05, 0.4]       # in front of them; needs model_error_arms
      step_speed: 0.01
    sensors:                       # named sensor models
      ideal: {class: noise_free}
      enc12: {class: quantized, counts_per_rev: 4096}     # or resolution_rad: 0.0015
      noisy: {class: noisy, noise_std: 1.0e-4}            # rad, white Gaussian
    trajectories:                  # named references: the cosine q_d = q0 + A (1 - cos 2 pi f t)
      paper: {amplitude: [0.6, 0.4, 0.3], frequency: [0.1, 0.2, 0.3]}
      p2p: {family: point_to_point, seed: 3, moves: 4, move_time: 2.0, rest: 0.5}
                                   # or a family of ftc_controller.families (cosine,
                                   # point_to_point, pick_and_place, spline) and its
                                   # parameters, seed included: generated from each arm's
                                   # start within its limits, for an arm of any n
      own: {from_scenario: true}   # the cosine of each arm's scenario file
                                   # (headless.scenario_for); a cosine of k numbers only
                                   # serves arms of k joints
    groups:                        # each a grid (default) or a random sample
      - name: bias                 # a label for the rows
        mode: grid                 # grid: cartesian product of the lists below
        repeat: 1                  # grid: copies with fresh seeds
        fault_class: [torque_bias]             # none, paper, constant, sinusoid,
                                               # torque_bias, loss_of_effectiveness
        joints: [[1], [2], [3]]                # faulty joints / actuators (1-based)
        magnitude: [5.0, 20.0]                 # per faulty joint: rad/s^2 (constant,
                                               # sinusoid), N*m (torque_bias), fraction
                                               # (loss_of_effectiveness); ignored by paper
        frequency: [0.5]                       # Hz, sinusoid only
        onset: [9.0]                           # s
        profile: [abrupt, incipient]
        evolution_rate: [2.0]                  # 1/s, incipient only
        sensor: [ideal, enc12]                 # names from ``sensors``
        trajectory: [paper]                    # names from ``trajectories``
        nn_seed: [0]
        duration: [12.0]                       # optional, default the set's
        robot: [puma560_3dof, ur5]             # optional, default the set's robot(s);
                                               # a joint beyond an arm's n is refused
        model_error: [ideal, typical]          # optional, default [ideal]: the plant's
                                               # model error (arm_model.model_error
                                               # presets: ideal, typical, hard), drawn
                                               # per run from the run's own seed
      - name: random_accel
        mode: random
        samples: 100               # random: this many runs, each axis drawn independently
        fault_class: [constant, sinusoid]      # a list: uniform choice
        magnitude: {uniform: [1.0, 10.0]}      # or {log_uniform: [lo, hi]}
        onset: {uniform: [9.0, 10.5]}
        ...

An axis left out takes its default (:data:`DEFAULTS`); a group without ``trajectory`` runs
each arm on the file's first trajectory that fits it.  The ``paper`` class is on joints 2
and 3 for every arm (n >= 3).  Sensors are scalars (noise std, resolution per count), the
same on every joint of any arm.  Every run gets its own random
stream: ``SeedSequence(seed).spawn`` gives one child per group, and each group's child is
spawned into one per run; a run's noise seed and (random mode) its sampled values come
from its own child, so a run is the same whatever other groups the file holds.
"""

from __future__ import annotations

import copy
import itertools
import math
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import yaml

FAULT_CLASSES = (
    "none",
    "paper",
    "constant",
    "sinusoid",
    "torque_bias",
    "loss_of_effectiveness",
)
#: Faults on an actuator's torque (isolation is judged against the actuator).
TORQUE_CLASSES = ("torque_bias", "loss_of_effectiveness")
SENSOR_CLASSES = ("noise_free", "quantized", "noisy")
PROFILES = ("abrupt", "incipient")
SETS_DIR = Path(__file__).resolve().parents[1] / "sets"

DEFAULTS = {
    "fault_class": ["paper"],
    "joints": [[2, 3]],
    "magnitude": [0.0],
    "frequency": [0.5],
    "onset": [10.0],
    "profile": ["abrupt"],
    "evolution_rate": [2.0],
    "sensor": None,  # the first sensor of the file
    "trajectory": None,  # the first trajectory of the file
    "nn_seed": [0],
    "duration": None,  # the set's duration
    "robot": None,  # the set's robot(s); last, so a single robot draws nothing new
    # The plant's model error (arm_model.model_error presets); after every other axis, so
    # that a set without it expands to the runs and draws it had before the axis.
    "model_error": ["ideal"],
}
AXES = tuple(DEFAULTS)
#: The robot of a set that names none: the paper's PUMA 560 preset (3 joints).
PRESET_ROBOT = "puma560_3dof"
TOP_FIELDS = {
    "name",
    "description",
    "robot",
    "seed",
    "duration",
    "calibration_runs",
    "ctc_nn_every",
    "plants",
    "model_error_arms",
    "identify",
    "sensors",
    "trajectories",
    "groups",
}
GROUP_FIELDS = set(AXES) | {"name", "mode", "repeat", "samples"}


class SetError(ValueError):
    """A scenario set file that does not follow the schema (the message names the field)."""


@dataclass(frozen=True)
class RunSpec:
    """One run of a campaign: everything needed to run and score it."""

    run_id: str
    group: str
    fault_class: str
    joints: tuple
    magnitude: float
    frequency: float
    onset: float
    profile: str
    evolution_rate: float
    sensor: str
    sensor_class: str
    noise_std: float  # rad
    quantization: float  # rad per count
    trajectory: str
    amplitude: tuple  # rad
    traj_frequency: tuple  # Hz
    nn_seed: int
    duration: float  # s
    noise_seed: int
    calibration: bool = False
    #: A family of ftc_controller.families as the controller's ``trajectory`` parameter
    #: (a YAML flow mapping); "" = the cosine of ``amplitude`` and ``traj_frequency``.
    trajectory_spec: str = ""
    #: The arm (arm_model robot): its scenario file is the run's base, n its joint count.
    robot: str = PRESET_ROBOT
    #: The plant's model error (arm_model.model_error preset) and the seed of its draws
    #: (0 for ideal; else from the run's own seed, beside the noise seed).
    model_error: str = "ideal"
    model_error_seed: int = 0
    #: The plant (a name of the set's ``plants``) and its ``puma_sim`` parameters for the
    #: run's arm, as (name, value) pairs (none for the built-in plant's defaults).
    plant: str = "builtin"
    plant_overrides: tuple = ()
    #: The robust method's design file for the plant ("": the arm's nominal design).
    robust_design: str = ""

    @property
    def faulty(self) -> bool:
        return self.fault_class != "none"

    def as_dict(self) -> dict:
        return asdict(self)


@dataclass
class ScenarioSet:
    name: str
    description: str
    seed: int
    duration: float
    calibration_runs: int
    ctc_nn_every: int
    sensors: dict
    trajectories: dict
    runs: list
    calibration: list
    path: str = ""
    robot: str = PRESET_ROBOT  # the first of ``robots``
    #: Every arm the set's runs are of (the set's robot(s) first, then the groups').
    robots: tuple = (PRESET_ROBOT,)
    #: The plants every run is on (the ``plants`` field's names, the first unsuffixed).
    plants: tuple = ("builtin",)
    #: ``identify``: fit_diagnosis options of each model-error arm's design (None: off).
    identify: dict | None = None


def set_path(name_or_path) -> Path:
    """A set name shipped in sets/ (``smoke``) or a path to a YAML file."""
    p = Path(name_or_path)
    if p.suffix in (".yaml", ".yml") or p.exists():
        return p
    q = SETS_DIR / f"{name_or_path}.yaml"
    if q.is_file():
        return q
    from ament_index_python.packages import get_package_share_directory

    return Path(get_package_share_directory("ftc_campaign")) / "sets" / f"{name_or_path}.yaml"


def _number(where, v, lo=None, hi=None, integer=False):
    ok = isinstance(v, (int, float)) and not isinstance(v, bool)
    if integer:
        ok = isinstance(v, int) and not isinstance(v, bool)
    if not ok:
        raise SetError(f"{where}: must be {'an integer' if integer else 'a number'}, got {v!r}")
    if not math.isfinite(v):
        raise SetError(f"{where}: must be finite, got {v!r}")
    if lo is not None and v < lo:
        raise SetError(f"{where}: must be >= {lo:g}, got {v!r}")
    if hi is not None and v > hi:
        raise SetError(f"{where}: must be <= {hi:g}, got {v!r}")
    return int(v) if integer else float(v)


def _triple(where, v, lo=None, hi=None, n: int = 3):
    """A per-joint list: n numbers (n = the set's robot's joints; the preset's 3)."""
    if not isinstance(v, (list, tuple)) or len(v) != n:
        raise SetError(f"{where}: must be a list of {n} numbers, got {v!r}")
    return tuple(_number(f"{where}[{i}]", x, lo, hi) for i, x in enumerate(v))


_ROBOTS: dict = {}


def robot_info(where, name) -> dict:
    """An arm as the checks take it: {"robot", "n", "joint_names", "q0", "limits"} (the
    joint names, start and limits a reference family is checked against: the controller's
    defaults on the preset, its scenario file's controller section on another arm).
    SetError naming ``where`` for a name with no scenario file."""
    if not isinstance(name, str) or not name:
        raise SetError(f"{where}: must be a robot name, got {name!r}")
    if name in _ROBOTS:
        return _ROBOTS[name]
    from ftc_controller.law import ControllerParams, params_from_values

    if name == PRESET_ROBOT:
        from puma560_model.joints import JOINT_NAMES

        p, names = ControllerParams(), tuple(JOINT_NAMES)
    else:
        from ftc_analysis import headless

        try:
            path = headless.scenario_for(name)
        except (FileNotFoundError, ValueError) as err:
            raise SetError(
                f"{where}: robot {name!r} has no shipped scenario file: {err}"
            ) from None
        p = params_from_values(headless.Scenario.load(path).controller)
        names = p.joint_names
    _ROBOTS[name] = info = {
        "robot": name,
        "n": len(names),
        "joint_names": names,
        "q0": p.trajectory.q0,
        "limits": p.limits,
    }
    return info


def _scenario_reference(name) -> dict:
    """The cosine of the arm's scenario file (its controller's amplitude and frequency)."""
    from ftc_analysis import headless
    from ftc_controller.law import params_from_values

    p = params_from_values(headless.Scenario.load(headless.scenario_for(name)).controller)
    return {"amplitude": tuple(float(a) for a in p.trajectory.amplitude),
            "traj_frequency": tuple(float(f) for f in p.trajectory.frequency),
            "trajectory_spec": ""}  # fmt: skip


def _robots(where, v) -> list:
    """The set's robot field: a name or a non-empty list of names."""
    names = v if isinstance(v, list) else [v]
    if not names:
        raise SetError(f"{where}: must be a robot name or a non-empty list of them")
    out = []
    for i, r in enumerate(names):
        w = f"{where}[{i}]" if isinstance(v, list) else where
        robot_info(w, r)
        if r in out:
            raise SetError(f"{w}: lists robot {r!r} twice")
        out.append(r)
    return out


def _sensor(where, d) -> dict:
    if not isinstance(d, dict):
        raise SetError(f"{where}: must be a mapping with a 'class', got {d!r}")
    unknown = set(d) - {"class", "counts_per_rev", "resolution_rad", "noise_std"}
    if unknown:
        raise SetError(f"{where}.{sorted(unknown)[0]}: unknown field")
    cls = d.get("class")
    if cls not in SENSOR_CLASSES:
        raise SetError(f"{where}.class: must be one of {', '.join(SENSOR_CLASSES)}, got {cls!r}")
    noise, quant = 0.0, 0.0
    if cls == "quantized":
        if ("counts_per_rev" in d) == ("resolution_rad" in d):
            raise SetError(f"{where}: a quantized sensor needs counts_per_rev or resolution_rad")
        if "counts_per_rev" in d:
            c = _number(f"{where}.counts_per_rev", d["counts_per_rev"], 1, integer=True)
            quant = 2.0 * math.pi / c
        else:
            quant = _number(f"{where}.resolution_rad", d["resolution_rad"], 1e-12, 1.0)
    elif cls == "noisy":
        if "noise_std" not in d:
            raise SetError(f"{where}.noise_std: required for a noisy sensor (rad)")
        noise = _number(f"{where}.noise_std", d["noise_std"], 1e-12, 1.0)
    elif len(d) > 1:
        raise SetError(f"{where}: a noise_free sensor takes no other field")
    return {"sensor_class": cls, "noise_std": noise, "quantization": quant}


#: The ``plants`` entries' keys and the plant node's parameter each sets.
PLANT_TERMS = {
    "armature": "mujoco_armature",
    "damping": "mujoco_damping",
    "frictionloss": "mujoco_frictionloss",
}
PLANT_ENGINES = ("builtin", "mujoco")


def _plants(where, v) -> dict:
    """The ``plants`` field: name -> {plant, armature, damping, frictionloss, joint_limits}
    checked (per-joint sizes are checked per arm, :func:`_plant_overrides`)."""
    if v is None:
        return {"builtin": {"plant": "builtin"}}
    if not isinstance(v, dict) or not v:
        raise SetError(f"{where}: must be a non-empty mapping of plant names")
    out = {}
    for name, d in v.items():
        w = f"{where}.{name}"
        if not isinstance(name, str) or not name.replace("_", "").isalnum():
            raise SetError(f"{w}: a plant's name is a word (letters, digits and _)")
        d = {} if d is None else d
        if not isinstance(d, dict):
            raise SetError(f"{w}: must be a mapping")
        known = {"plant", "joint_limits", "design", *PLANT_TERMS}
        bad = sorted(set(d) - known)
        if bad:
            raise SetError(f"{w}.{bad[0]}: unknown field; known: {', '.join(sorted(known))}")
        engine = d.get("plant", "builtin")
        if engine not in PLANT_ENGINES:
            raise SetError(f"{w}.plant: must be one of {', '.join(PLANT_ENGINES)}, got {engine!r}")
        extra = sorted(k for k in d if k not in ("plant", "design"))
        if engine == "builtin" and extra:
            raise SetError(f"{w}.{extra[0]}: a MuJoCo term; give plant: mujoco")
        entry = {"plant": engine}
        for k in PLANT_TERMS:
            if k in d:
                x = d[k]
                vals = x if isinstance(x, (list, tuple)) else [x]
                if not vals:
                    raise SetError(f"{w}.{k}: must be a number >= 0 or a list of them")
                entry[k] = [_number(f"{w}.{k}[{i}]", y, 0.0, 1e6) for i, y in enumerate(vals)]
        if "joint_limits" in d:
            if not isinstance(d["joint_limits"], bool):
                raise SetError(f"{w}.joint_limits: must be true or false")
            entry["joint_limits"] = d["joint_limits"]
        if "design" in d:
            entry["design"] = _design(f"{w}.design", d["design"])
        out[name] = entry
    return out


def _design(where, v) -> str:
    """A ``plants`` entry's robust design: a file name of ``ftc_observers/data`` or a path,
    resolved and read (:func:`ftc_analysis.fit_diagnosis.read_design`)."""
    from ftc_analysis.fit_diagnosis import read_design
    from ftc_observers.pipeline import WEIGHTS_DIR

    if not isinstance(v, str) or not v:
        raise SetError(f"{where}: must be a design file (fit_diagnosis --out's .yaml)")
    path = Path(v) if Path(v).is_absolute() else WEIGHTS_DIR / v
    try:
        read_design(path)
    except (OSError, KeyError, TypeError, ValueError) as err:
        raise SetError(f"{where}: {path}: not a design file ({err})") from None
    return str(path)


def _plant_overrides(where, entry, n) -> tuple:
    """``puma_sim`` parameters of a ``plants`` entry for an arm of n joints, (name, value)
    pairs; a per-joint list of another length is refused."""
    if entry["plant"] == "builtin":
        return ()
    pairs = [("plant", entry["plant"])]
    for k, param in PLANT_TERMS.items():
        if k in entry:
            vals = entry[k]
            if len(vals) not in (1, n):
                raise SetError(
                    f"{where}.{k}: {len(vals)} numbers for an arm of {n} joints; give one or {n}"
                )
            pairs.append((param, tuple(vals * n if len(vals) == 1 else vals)))
    if "joint_limits" in entry:
        pairs.append(("mujoco_joint_limits", entry["joint_limits"]))
    return tuple(pairs)


def _family(where, d, robot) -> dict:
    """A reference family (``ftc_controller.families``), checked by generating it from the
    arm's start (the paper scenario's q0 on the preset) against its limits (the
    controller's default limits); ``robot`` as :func:`robot_info` gives it."""
    import json

    from ftc_controller import families
    from ftc_controller.joint_trajectory import Refused

    n = robot["n"]
    try:
        got = families.generate(dict(d), robot["q0"], robot["joint_names"], robot["limits"])
    except (Refused, TypeError, ValueError) as err:
        extra = "" if robot["robot"] == PRESET_ROBOT else f" (robot {robot['robot']})"
        raise SetError(f"{where}: {err}{extra}") from None
    if isinstance(got, dict):  # the cosine
        return {"amplitude": tuple(got["amplitude"]), "traj_frequency": tuple(got["frequency"]),
                "trajectory_spec": ""}  # fmt: skip
    return {"amplitude": (0.0,) * n, "traj_frequency": (0.0,) * n,
            "trajectory_spec": json.dumps(d, sort_keys=True)}  # fmt: skip


class _Cosine:
    """A cosine of a fixed joint count k (it serves the arms of k joints)."""

    def __init__(self, values):
        self.values = values
        self.n = len(values["amplitude"])


def _trajectory(where, d, robots) -> object:
    """A trajectory entry, checked against the set's arms ``robots`` (:func:`robot_info`
    dicts): a :class:`_Cosine`, a family mapping or ``"from_scenario"`` (resolved per arm
    by :func:`_resolve`)."""
    if isinstance(d, dict) and "family" in d:
        for r in robots:
            _family(where, d, r)
        return dict(d)
    if isinstance(d, dict) and "from_scenario" in d:
        if set(d) != {"from_scenario"} or d["from_scenario"] is not True:
            raise SetError(f"{where}: from_scenario takes true and no other field, got {d!r}")
        return "from_scenario"
    if not isinstance(d, dict) or set(d) - {"amplitude", "frequency"}:
        raise SetError(f"{where}: must be a mapping with amplitude and frequency, got {d!r}")
    for k in ("amplitude", "frequency"):
        if k not in d:
            raise SetError(f"{where}.{k}: required")
    # sized by the first arm of the set of its length (message: the set's first arm's n)
    a = d["amplitude"]
    k = len(a) if isinstance(a, (list, tuple)) else -1
    n = next((r["n"] for r in robots if r["n"] == k), robots[0]["n"])
    return _Cosine(
        {
            "amplitude": _triple(f"{where}.amplitude", d["amplitude"], -5.0, 5.0, n),
            "traj_frequency": _triple(f"{where}.frequency", d["frequency"], 0.0, 10.0, n),
            "trajectory_spec": "",
        }
    )


def _resolve(where, name, entry, robot) -> dict | None:
    """The trajectory ``entry`` on the arm ``robot`` (:func:`robot_info`): the spec fields
    {amplitude, traj_frequency, trajectory_spec}, or None when it cannot serve the arm (a
    cosine of another joint count)."""
    if isinstance(entry, _Cosine):
        return entry.values if entry.n == robot["n"] else None
    if entry == "from_scenario":
        return _scenario_reference(robot["robot"])
    return _family(where, entry, robot)


def _check_value(where, axis, v, ctx):
    """One value of an axis, normalised."""
    if axis == "fault_class":
        if v not in FAULT_CLASSES:
            raise SetError(f"{where}: must be one of {', '.join(FAULT_CLASSES)}, got {v!r}")
        return v
    if axis == "profile":
        if v not in PROFILES:
            raise SetError(f"{where}: must be one of {', '.join(PROFILES)}, got {v!r}")
        return v
    if axis == "joints":
        if not isinstance(v, (list, tuple)) or not v:
            raise SetError(f"{where}: must be a non-empty list of joint indices, got {v!r}")
        n = ctx.get("n", 3)  # the most joints of the group's arms
        js = tuple(_number(f"{where}[{i}]", j, 1, n, integer=True) for i, j in enumerate(v))
        if len(set(js)) != len(js):
            raise SetError(f"{where}: lists a joint twice: {list(v)!r}")
        for r in ctx.get("robots", ()):
            if max(js) > r["n"]:
                raise SetError(
                    f"{where}: joint {max(js)} is beyond robot {r['robot']}'s {r['n']} "
                    f"joints; put the arms of fewer joints in a group of their own"
                )
        return tuple(sorted(js))
    if axis == "robot":
        return robot_info(where, v)["robot"]
    if axis == "model_error":
        from arm_model.model_error import PRESET_NAMES

        if v not in PRESET_NAMES:
            raise SetError(f"{where}: must be one of {', '.join(PRESET_NAMES)}, got {v!r}")
        return v
    if axis == "trajectory" and v is None:  # the default: the first that fits each arm
        return v
    if axis in ("sensor", "trajectory"):
        table = ctx["sensors" if axis == "sensor" else "trajectories"]
        if v not in table:
            raise SetError(f"{where}: unknown {axis} {v!r}; defined: {', '.join(table)}")
        return v
    if axis == "nn_seed":
        return _number(where, v, 0, 2**31 - 1, integer=True)
    if axis == "duration":
        return _number(where, v, 0.01, 1e5)
    if axis == "onset":
        return _number(where, v, 0.0, 1e5)
    if axis in ("frequency", "evolution_rate"):
        return _number(where, v, 0.0, 1e4)
    return _number(where, v)  # magnitude


def _axis(where, axis, spec, mode, ctx):
    """('list', values) or ('uniform' | 'log_uniform', (lo, hi))."""
    if isinstance(spec, dict):
        if mode != "random":
            raise SetError(f"{where}: a distribution is only allowed in mode: random")
        if len(spec) != 1 or next(iter(spec)) not in ("uniform", "log_uniform"):
            raise SetError(
                f"{where}: a distribution is {{uniform: [lo, hi]}} or {{log_uniform: ...}}"
            )
        kind, b = next(iter(spec.items()))
        if axis not in ("magnitude", "frequency", "onset", "evolution_rate", "duration"):
            raise SetError(f"{where}: {axis} takes a list of values, not a distribution")
        if not isinstance(b, (list, tuple)) or len(b) != 2:
            raise SetError(f"{where}.{kind}: must be [lo, hi], got {b!r}")
        lo = _check_value(f"{where}.{kind}[0]", axis, b[0], ctx)
        hi = _check_value(f"{where}.{kind}[1]", axis, b[1], ctx)
        if not lo <= hi or (kind == "log_uniform" and not lo > 0.0):
            raise SetError(f"{where}.{kind}: need lo <= hi (and lo > 0 for log_uniform)")
        return kind, (lo, hi)
    if not isinstance(spec, list) or not spec:
        raise SetError(f"{where}: must be a non-empty list of values, got {spec!r}")
    return "list", [_check_value(f"{where}[{i}]", axis, v, ctx) for i, v in enumerate(spec)]


def _draw(kind, vals, rng):
    if kind == "list":
        return vals[int(rng.integers(len(vals)))]
    lo, hi = vals
    if kind == "uniform":
        return float(rng.uniform(lo, hi))
    return float(math.exp(rng.uniform(math.log(lo), math.log(hi))))


def _noise_seed(ss: np.random.SeedSequence) -> int:
    return int(ss.generate_state(1, dtype=np.uint32)[0] & 0x7FFFFFFF)


def _model_error_seed(ss: np.random.SeedSequence, arms=None) -> int:
    """The run's model-error seed: the second word of its seed's state (the noise seed is
    the first); with ``arms`` (the seeds of a set's ``model_error_arms``), the one of them
    that word picks."""
    word = int(ss.generate_state(2, dtype=np.uint32)[1] & 0x7FFFFFFF)
    return word if arms is None else arms[word % len(arms)]


#: fit_diagnosis options an ``identify`` field takes: name -> (its flag, kind, default).
IDENTIFY = {
    "runs": ("--runs", int, 10),
    "hold_out": ("--hold-out", int, 10),
    "duration": ("--duration", float, 15.0),
    "hidden": ("--hidden", int, 80),
    "amplitude": ("--amplitude", list, [0.5]),
    "frequency": ("--frequency", list, [0.05, 0.3]),
    "step_speed": ("--step-speed", float, 0.0),
    "margin": ("--margin", float, 1.25),
    "seed": ("--seed", int, 5),
}


def _identify(where, v) -> dict | None:
    """The ``identify`` field checked, every option given its value (None if absent)."""
    if v is None:
        return None
    if not isinstance(v, dict):
        raise SetError(f"{where}: must be a mapping of fit_diagnosis options")
    bad = sorted(set(v) - set(IDENTIFY))
    if bad:
        raise SetError(f"{where}.{bad[0]}: unknown field; known: {', '.join(IDENTIFY)}")
    out = {}
    for k, (_, kind, default) in IDENTIFY.items():
        x = v.get(k, default)
        w = f"{where}.{k}"
        if kind is list:
            xs = x if isinstance(x, (list, tuple)) else [x]
            out[k] = [_number(f"{w}[{i}]", y, 0.0, 1e3) for i, y in enumerate(xs)]
            if k == "frequency" and (len(xs) != 2 or not 0 < xs[0] <= xs[1]):
                raise SetError(f"{w}: must be [lo, hi] Hz with 0 < lo <= hi, got {x!r}")
            if k == "amplitude" and (not xs or min(xs) <= 0.1):
                raise SetError(f"{w}: one or one per joint, each above 0.1 rad, got {x!r}")
        else:
            lo = 1 if kind is int else 0.0
            out[k] = _number(w, x, lo if k != "seed" else 0, 1e6, integer=kind is int)
    return out


def identify_argv(identify: dict, robot: str, model_error: str, seed: int, out) -> list:
    """``ftc_analysis.fit_diagnosis`` arguments identifying one arm of a set's ``identify``."""
    argv = ["--robot", robot, "--model-error", model_error, "--model-error-seed", str(seed)]
    for k, (flag, kind, _) in IDENTIFY.items():
        x = identify[k]
        if kind is list:
            argv += [flag, ",".join(f"{y:g}" for y in x)]
        elif k == "step_speed" and x == 0:
            continue
        else:
            argv += [flag, f"{x:g}" if kind is float else str(x)]
    return argv + ["--out", str(out)]


def _spec(run_id, group, v, ctx, ss, plant, calibration=False) -> RunSpec:
    robot = v["robot"]
    pov = _plant_overrides(
        f"{ctx['label']}: plants.{plant}", ctx["plants"][plant], robot_info(group, robot)["n"]
    )
    tname = v["trajectory"] if v["trajectory"] is not None else ctx["first_fit"](robot)
    sensor, traj = ctx["sensors"][v["sensor"]], ctx["fit"](tname, robot)
    cls = v["fault_class"]
    joints = v["joints"]
    if cls == "paper":
        joints = tuple(j for j in joints if j in (2, 3)) or (2, 3)
    if cls == "none":
        joints = ()
    return RunSpec(
        run_id=run_id,
        group=group,
        fault_class=cls,
        joints=tuple(joints),
        magnitude=0.0 if cls in ("none", "paper") else float(v["magnitude"]),
        frequency=float(v["frequency"]),
        onset=float(v["onset"]) if cls != "none" else float("nan"),
        profile=v["profile"],
        evolution_rate=float(v["evolution_rate"]),
        sensor=v["sensor"],
        trajectory=tname,
        robot=robot,
        nn_seed=int(v["nn_seed"]),
        duration=float(v["duration"]),
        noise_seed=_noise_seed(ss),
        calibration=calibration,
        model_error=v["model_error"],
        model_error_seed=(
            0 if v["model_error"] == "ideal" else _model_error_seed(ss, ctx.get("arms"))
        ),
        plant=plant,
        plant_overrides=pov,
        robust_design=ctx["plants"][plant].get("design", ""),
        **sensor,
        **traj,
    )


def _check_run(where, s: RunSpec):
    if s.faulty and not s.onset < s.duration:
        raise SetError(f"{where}.onset: {s.onset:g} s is not before the duration {s.duration:g} s")
    if s.fault_class == "loss_of_effectiveness" and not 0.0 <= s.magnitude <= 1.0:
        raise SetError(f"{where}.magnitude: loss_of_effectiveness is a fraction in [0, 1]")
    if s.faulty and s.profile == "incipient" and not s.evolution_rate > 0.0:
        raise SetError(f"{where}.evolution_rate: must be > 0 for an incipient fault")
    if s.model_error != "ideal" and dict(s.plant_overrides).get("plant", "builtin") != "builtin":
        raise SetError(
            f"{where}.model_error: {s.model_error} is a preset of the built-in plant; plant "
            f"{s.plant} is MuJoCo (its model error is its plants entry's terms)"
        )


def load(name_or_path) -> ScenarioSet:
    """Read, validate and expand a scenario set (see the module docstring)."""
    path = set_path(name_or_path)
    label = path.name
    try:
        doc = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise SetError(f"{path}: no such scenario set") from None
    except yaml.YAMLError as err:
        raise SetError(f"{label}: not valid YAML: {err}") from None
    return parse(doc, label, str(path))


def parse(doc, label="<set>", path="") -> ScenarioSet:
    """Validate and expand a scenario set given as a mapping."""
    if not isinstance(doc, dict):
        raise SetError(f"{label}: must be a mapping")
    unknown = sorted(set(doc) - TOP_FIELDS)
    if unknown:
        raise SetError(
            f"{label}: {unknown[0]}: unknown field; known: {', '.join(sorted(TOP_FIELDS))}"
        )
    for req in ("name", "sensors", "trajectories", "groups"):
        if req not in doc:
            raise SetError(f"{label}: {req}: required")
    name = doc["name"]
    if not isinstance(name, str) or not name.replace("_", "").replace("-", "").isalnum():
        raise SetError(f"{label}: name: must be a word (letters, digits, _ and -), got {name!r}")
    seed = _number(f"{label}: seed", doc.get("seed", 0), 0, integer=True)
    duration = _number(f"{label}: duration", doc.get("duration", 20.0), 0.01, 1e5)
    ncal = _number(f"{label}: calibration_runs", doc.get("calibration_runs", 2), 0, integer=True)
    every = _number(f"{label}: ctc_nn_every", doc.get("ctc_nn_every", 0), 0, integer=True)
    for k in ("sensors", "trajectories"):
        if not isinstance(doc[k], dict) or not doc[k]:
            raise SetError(f"{label}: {k}: must be a non-empty mapping of names")
    set_robots = _robots(f"{label}: robot", doc.get("robot", PRESET_ROBOT))
    infos = [robot_info(label, r) for r in set_robots]
    identify = _identify(f"{label}: identify", doc.get("identify"))
    arms = None
    if "model_error_arms" in doc:
        k = _number(f"{label}: model_error_arms", doc["model_error_arms"], 1, 10**4, integer=True)
        arms = [int(x) for x in np.random.default_rng(seed).integers(1, 2**31 - 1, k)]
    elif identify is not None:
        raise SetError(f"{label}: identify: needs model_error_arms (the arms to identify)")
    ctx = {
        "label": label,
        "arms": arms,
        "plants": _plants(f"{label}: plants", doc.get("plants")),
        "n": max(r["n"] for r in infos),
        "sensors": {n: _sensor(f"{label}: sensors.{n}", d) for n, d in doc["sensors"].items()},
        "trajectories": {
            n: _trajectory(f"{label}: trajectories.{n}", d, infos)
            for n, d in doc["trajectories"].items()
        },
    }
    fits = {}

    def fit(tname, rname):
        """The trajectory ``tname`` on the arm ``rname`` (None: it cannot serve it)."""
        if (tname, rname) not in fits:
            where = f"{label}: trajectories.{tname}"
            fits[tname, rname] = _resolve(
                where, tname, ctx["trajectories"][tname], robot_info(where, rname)
            )
        return fits[tname, rname]

    def first_fit(rname):
        for t in ctx["trajectories"]:
            if fit(t, rname) is not None:
                return t
        n = robot_info(label, rname)["n"]
        raise SetError(
            f"{label}: trajectories: none serves robot {rname} ({n} joints); add a family "
            f"or {{from_scenario: true}}"
        )

    ctx["fit"], ctx["first_fit"] = fit, first_fit
    all_robots = list(set_robots)
    groups = doc["groups"]
    if not isinstance(groups, list) or not groups:
        raise SetError(f"{label}: groups: must be a non-empty list")
    root = np.random.SeedSequence(seed)
    g_seeds = root.spawn(len(groups) + 1)
    runs = []
    for gi, g in enumerate(groups):
        gw = f"{label}: groups[{gi}]"
        if not isinstance(g, dict):
            raise SetError(f"{gw}: must be a mapping")
        bad = sorted(set(g) - GROUP_FIELDS)
        if bad:
            raise SetError(
                f"{gw}.{bad[0]}: unknown field; known: {', '.join(sorted(GROUP_FIELDS))}"
            )
        gname = g.get("name", f"group{gi}")
        if not isinstance(gname, str):
            raise SetError(f"{gw}.name: must be a string")
        mode = g.get("mode", "grid")
        if mode not in ("grid", "random"):
            raise SetError(f"{gw}.mode: must be grid or random, got {mode!r}")
        defaults = dict(DEFAULTS)
        defaults["sensor"] = [next(iter(ctx["sensors"]))]
        defaults["trajectory"] = [None]  # per arm, the file's first that serves it
        defaults["duration"] = [duration]
        defaults["robot"] = list(set_robots)
        _, g_robots = _axis(f"{gw}.robot", "robot", g.get("robot", defaults["robot"]), mode, ctx)
        g_infos = [robot_info(f"{gw}.robot", r) for r in dict.fromkeys(g_robots)]
        gctx = dict(ctx, n=max(r["n"] for r in g_infos), robots=g_infos)
        axes = {a: _axis(f"{gw}.{a}", a, g.get(a, defaults[a]), mode, gctx) for a in AXES}
        for r in g_infos:
            if r["robot"] not in all_robots:
                all_robots.append(r["robot"])
            if "paper" in axes["fault_class"][1] and r["n"] < 3:
                raise SetError(
                    f"{gw}.fault_class: paper is on joints 2 and 3; robot {r['robot']} has "
                    f"{r['n']} joints"
                )
            for t in axes["trajectory"][1]:
                if t is None:
                    first_fit(r["robot"])
                elif fit(t, r["robot"]) is None:
                    k = ctx["trajectories"][t].n
                    raise SetError(
                        f"{gw}.trajectory: {t!r} is a cosine of {k} joints, robot "
                        f"{r['robot']} has {r['n']}; give a family or {{from_scenario: "
                        f"true}} for it, or put the arm in a group of its own"
                    )
        if mode == "grid":
            if "samples" in g:
                raise SetError(f"{gw}.samples: only for mode: random (a grid has repeat)")
            repeat = _number(f"{gw}.repeat", g.get("repeat", 1), 1, integer=True)
            combos = list(itertools.product(*(axes[a][1] for a in AXES)))
            combos = [dict(zip(AXES, c, strict=True)) for c in combos] * repeat
            seeds = g_seeds[gi].spawn(len(combos))
            values = combos
        else:
            if "repeat" in g:
                raise SetError(f"{gw}.repeat: only for mode: grid (random has samples)")
            if "samples" not in g:
                raise SetError(f"{gw}.samples: required for mode: random")
            n = _number(f"{gw}.samples", g["samples"], 1, integer=True)
            seeds = g_seeds[gi].spawn(n)
            values = []
            for ss in seeds:
                rng = np.random.default_rng(ss.spawn(1)[0])
                values.append({a: _draw(*axes[a], rng) for a in AXES})
        for ri, (v, ss) in enumerate(zip(values, seeds, strict=True)):
            for pi, pname in enumerate(ctx["plants"]):
                rid = f"{gname}-{ri:05d}" + ("" if pi == 0 else f"@{pname}")
                s = _spec(rid, gname, v, ctx, ss, pname)
                _check_run(f"{gw} (run {ri})", s)
                runs.append(s)
    ids = [r.run_id for r in runs]
    if len(set(ids)) != len(ids):
        raise SetError(f"{label}: groups: two groups share a name")
    # Held-out fault-free runs per arm, sensor and model error preset (the momentum
    # thresholds are taken from these; a preset other than ideal: each run its own draw);
    # the preset's first, as a set of that arm alone has them.  The ideal runs take the
    # first seeds, so a set of the nominal plant alone has the runs it had before the
    # model error axis.
    nsens = len(ctx["sensors"])
    errors = {rname: ["ideal"] for rname in all_robots}
    for r in runs:
        if r.model_error not in errors[r.robot]:
            errors[r.robot].append(r.model_error)
    names = ["ideal"] + sorted({e for es in errors.values() for e in es} - {"ideal"})
    block = ncal * nsens * len(all_robots)
    cal = []
    cal_seeds = g_seeds[-1].spawn(max(1, block * len(names)))
    for ri, rname in enumerate(all_robots):
        trajs = [t for t in ctx["trajectories"] if fit(t, rname) is not None]
        tag = "" if rname == PRESET_ROBOT else f"{rname}-"
        for me in sorted(errors[rname], key=names.index):
            etag = "" if me == "ideal" else f"{me}-"
            for si, sname in enumerate(ctx["sensors"]):
                for c in range(ncal):
                    ss = cal_seeds[names.index(me) * block + (ri * nsens + si) * ncal + c]
                    v = copy.deepcopy({a: defaults[a][0] for a in AXES})
                    tr = trajs[c % len(trajs)]
                    v.update(
                        fault_class="none", sensor=sname, trajectory=tr, nn_seed=1000 + c,
                        robot=rname, model_error=me,
                    )  # fmt: skip
                    rid = f"calibration-{tag}{etag}{sname}-{c:03d}"
                    for pi, pname in enumerate(ctx["plants"]):
                        if me != "ideal" and _plant_engine(ctx, pname) != "builtin":
                            continue  # a preset of the built-in plant only
                        sfx = "" if pi == 0 else f"@{pname}"
                        cal.append(_spec(rid + sfx, "calibration", v, ctx, ss, pname, True))
    return ScenarioSet(
        name, str(doc.get("description", "")), seed, duration, ncal, every,
        ctx["sensors"], {t: fit(t, all_robots[0]) for t in ctx["trajectories"]}, runs, cal,
        path, all_robots[0], tuple(all_robots), tuple(ctx["plants"]), identify,
    )  # fmt: skip


def _plant_engine(ctx, pname) -> str:
    return ctx["plants"][pname]["plant"]
