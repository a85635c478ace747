"""A robot arm from its URDF and its sidecar YAML: :func:`load_robot` and :class:`Robot`.

The sidecar ``<name>.yaml`` next to ``<name>.urdf`` holds what a URDF does not (or not
reliably) carry; every field, with its unit (n = number of moving joints of the chain)::

    source: text            where the URDF comes from
    license: text           the URDF's licence
    urdf: <name>.urdf       the URDF file, relative to the sidecar (default <name>.urdf)
    base_link: name         first link of the chain (default: the URDF's root link)
    tip_link: name          last link (default: the unique leaf; nothing below a named tip
                            is modelled)
    gravity: [x, y, z]      m/s^2 in the base frame (default [0, 0, -9.81])
    closed_form: akb        optional: the cores model this arm by the AKB closed form
                            (arm_model.dynamics; the paper preset puma560_3dof only)
    armature: [n]           reflected rotor inertia, kg m^2 (kg for a prismatic joint), >= 0
    viscous_friction: [n]   N m s/rad (N s/m), >= 0, nominal model
    coulomb_friction: [n]   N m (N), >= 0, nominal model
    uncertainty:            the modelling error Delta'_i = viscous_i qd_i
      viscous: [n]              + amplitude_i sin(frequency_i q_i) (paper eq. 27 form):
      amplitude: [n]          N m s/rad >= 0, N m >= 0, and 1/rad (finite)
      frequency: [n]
    notes: text             optional, free text (how the parameters were obtained)

Missing per-joint lists default to zeros; unknown keys, wrong lengths, non-finite or
negative values are refused with one :class:`RobotDescriptionError` line.
"""

from __future__ import annotations

import copy
import functools
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from arm_model.kernels import PRISMATIC, REVOLUTE, Chain, Uncertainty
from arm_model.urdf import RobotDescriptionError, SerialChain, parse_chain

#: The robots shipped with the package: robots/<name>/<name>.urdf and <name>.yaml.
ROBOTS_DIR = Path(__file__).resolve().parent / "robots"
DEFAULT_GRAVITY = (0.0, 0.0, -9.81)
PER_JOINT = ("armature", "viscous_friction", "coulomb_friction")
UNCERTAINTY = ("viscous", "amplitude", "frequency")
KEYS = {
    "source",
    "license",
    "urdf",
    "base_link",
    "tip_link",
    "gravity",
    "closed_form",
    "uncertainty",
    "notes",
    *PER_JOINT,
}


@dataclass(frozen=True)
class Robot:
    """An arm: its limits and parameters (numpy arrays, chain order) and ``model``, the
    :class:`arm_model.kernels.Chain` that every compiled kernel takes."""

    name: str
    n: int
    joint_names: tuple
    joint_types: tuple  # 'revolute' | 'continuous' | 'prismatic'
    lower: np.ndarray  # rad (m); -inf for continuous joints
    upper: np.ndarray  # rad (m); +inf for continuous joints
    velocity_limit: np.ndarray  # rad/s (m/s)
    effort_limit: np.ndarray  # N m (N)
    armature: np.ndarray  # kg m^2 (kg)
    viscous_friction: np.ndarray  # N m s/rad
    coulomb_friction: np.ndarray  # N m
    gravity: np.ndarray  # m/s^2, base frame
    uncertainty: Uncertainty  # paper eq. 27 form, per joint
    masses: np.ndarray  # kg, per moving body (merged links)
    link_names: tuple  # the frames of forward_kinematics, in its order
    base_link: str
    tip_link: str
    closed_form: str | None  # 'akb': the project models this arm by the AKB closed form
    source: str
    license: str
    notes: str
    urdf_path: Path
    urdf_xml: str  # what /robot_description carries
    sidecar_path: Path | None
    model: Chain


def _fail(label, element, rule):
    raise RobotDescriptionError(f"{label}: {element}: {rule}")


def _vector(label, key, value, n, nonneg) -> np.ndarray:
    if not isinstance(value, (list, tuple)) or len(value) != n:
        _fail(label, key, f"must be a list of {n} numbers, got {value!r}")
    out = []
    for v in value:
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            _fail(label, key, f"must be a list of {n} finite numbers, got {value!r}")
        if nonneg and v < 0.0:
            _fail(label, key, f"must be >= 0, got {value!r}")
        out.append(float(v))
    return np.array(out)


@functools.lru_cache(maxsize=64)
def _parse_yaml(path: str, mtime_ns: int, size: int):
    """The YAML document of the file ``path`` as it is at (``mtime_ns``, ``size``), parsed
    once per process: a campaign run loads its arm several times, and PyYAML's pure-Python
    parser made that 8 % of a run.  libyaml's parser (``CSafeLoader``, when PyYAML has it)
    reads the same documents; a document it refuses is parsed again by the pure-Python one
    so that the error says the same."""
    text = Path(path).read_text(encoding="utf-8")
    try:
        return yaml.load(text, Loader=_FAST_LOADER)
    except yaml.YAMLError:
        return yaml.safe_load(text)


_FAST_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


def read_sidecar(path) -> dict:
    """The sidecar YAML at ``path`` as a dict (structure checked; values by :func:`build`)."""
    path = Path(path)
    try:
        st = path.stat()
        data = copy.deepcopy(_parse_yaml(str(path), st.st_mtime_ns, st.st_size))
    except OSError as e:
        _fail(path, "sidecar", f"cannot read the file ({e.strerror})")
    except yaml.YAMLError as e:
        _fail(path, "sidecar", f"not valid YAML ({' '.join(str(e).split())})")
    data = {} if data is None else data
    if not isinstance(data, dict):
        _fail(path, "sidecar", "must be a mapping of the keys " + ", ".join(sorted(KEYS)))
    unknown = set(data) - KEYS
    if unknown:
        _fail(path, sorted(unknown)[0], "unknown key (known: " + ", ".join(sorted(KEYS)) + ")")
    for key in ("urdf", "base_link", "tip_link", "source", "license", "closed_form", "notes"):
        if data.get(key) is not None and not isinstance(data[key], str):
            _fail(path, key, f"must be a string, got {data[key]!r}")
    return data


def build(
    chain: SerialChain,
    side: dict,
    label,
    name: str,
    urdf_path: Path,
    urdf_xml: str,
    sidecar_path: Path | None,
) -> Robot:
    """A :class:`Robot` from a parsed chain and its checked sidecar values."""
    n = len(chain.joint_names)
    vals = {
        k: _vector(label, k, side[k], n, True) if side.get(k) is not None else np.zeros(n)
        for k in PER_JOINT
    }
    g = side.get("gravity")
    gravity = np.array(DEFAULT_GRAVITY) if g is None else _vector(label, "gravity", g, 3, False)
    unc = side.get("uncertainty") or {}
    if not isinstance(unc, dict) or set(unc) - set(UNCERTAINTY):
        _fail(label, "uncertainty", "must be a mapping of viscous, amplitude, frequency")
    uncertainty = Uncertainty(
        *(
            _vector(label, f"uncertainty.{k}", unc[k], n, k != "frequency")
            if unc.get(k) is not None
            else np.zeros(n)
            for k in UNCERTAINTY
        )
    )
    closed = side.get("closed_form")
    if closed not in (None, "akb"):
        _fail(label, "closed_form", f"must be 'akb' or absent, got {closed!r}")
    jtype = np.array(
        [PRISMATIC if t == "prismatic" else REVOLUTE for t in chain.joint_types], dtype=np.int64
    )
    model = Chain(
        jtype=jtype,
        axis=np.ascontiguousarray(chain.axis),
        rot=np.ascontiguousarray(chain.rot),
        pos=np.ascontiguousarray(chain.pos),
        mass=chain.mass.copy(),
        mc=np.ascontiguousarray(chain.mc),
        inertia=np.ascontiguousarray(chain.inertia),
        armature=vals["armature"].copy(),
        gravity=gravity.copy(),
        frame_body=chain.frame_body,
        frame_rot=np.ascontiguousarray(chain.frame_rot),
        frame_pos=np.ascontiguousarray(chain.frame_pos),
    )
    return Robot(
        name=name,
        n=n,
        joint_names=chain.joint_names,
        joint_types=chain.joint_types,
        lower=chain.lower,
        upper=chain.upper,
        velocity_limit=chain.velocity,
        effort_limit=chain.effort,
        armature=vals["armature"],
        viscous_friction=vals["viscous_friction"],
        coulomb_friction=vals["coulomb_friction"],
        gravity=gravity,
        uncertainty=uncertainty,
        masses=chain.mass.copy(),
        link_names=chain.frame_names,
        base_link=chain.base_link,
        tip_link=chain.tip_link,
        closed_form=closed,
        source=side.get("source") or "",
        license=side.get("license") or "",
        notes=side.get("notes") or "",
        urdf_path=urdf_path,
        urdf_xml=urdf_xml,
        sidecar_path=sidecar_path,
        model=model,
    )


def load_urdf(urdf, sidecar=None, name: str | None = None) -> Robot:
    """A :class:`Robot` from the URDF file ``urdf`` and the sidecar YAML file ``sidecar``
    (None: ``<urdf stem>.yaml`` beside it if there is one, else all defaults)."""
    urdf = Path(urdf)
    if sidecar is None and urdf.with_suffix(".yaml").is_file():
        sidecar = urdf.with_suffix(".yaml")
    side = read_sidecar(sidecar) if sidecar is not None else {}
    try:
        xml = urdf.read_text(encoding="utf-8")
    except OSError as e:
        _fail(urdf, "<robot>", f"cannot read the file ({e.strerror})")
    chain = parse_chain(xml, str(urdf), side.get("base_link"), side.get("tip_link"))
    label = sidecar if sidecar is not None else urdf
    return build(chain, side, label, name or urdf.stem, urdf, xml, sidecar and Path(sidecar))


def shipped_robots() -> tuple[str, ...]:
    """Names of the robots in the package's robots folder."""
    return tuple(sorted(p.name for p in ROBOTS_DIR.iterdir() if (p / f"{p.name}.yaml").is_file()))


def load_robot(name_or_path) -> Robot:
    """A shipped robot by name (:func:`shipped_robots`: panda, ur5, puma560, puma560_3dof),
    or a robot from a sidecar ``.yaml`` path or a ``.urdf`` path (sidecar beside it)."""
    s = str(name_or_path)
    path = Path(s)
    if path.suffix in (".yaml", ".yml"):
        side = read_sidecar(path)
        urdf = path.parent / (side.get("urdf") or f"{path.stem}.urdf")
        return load_urdf(urdf, path, path.stem)
    if path.suffix == ".urdf":
        return load_urdf(path)
    sidecar = ROBOTS_DIR / s / f"{s}.yaml"
    if not sidecar.is_file():
        raise RobotDescriptionError(
            f"{s}: robot: not a shipped robot ({', '.join(shipped_robots())}) "
            "nor a .urdf or .yaml path"
        )
    return load_robot(sidecar)
