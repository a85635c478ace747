"""Parameter tables: one declaration per parameter set, and everything else derived from it.

Each package lists its node's parameters once, as a tuple of :class:`Param` (name, default
and with it the type, range, units, description, and the field of the core's dataclass it
sets).  From that table:

* the node declares its ROS 2 parameters (``ftc_ros.params.declare_table``);
* :func:`build` makes the core's parameter dataclass from resolved values, and fails when
  a table entry has no field or a field no table entry (:func:`check_dataclass`);
* :func:`validate_scenario` checks a whole scenario file (ROS 2 parameter YAML, one
  section per node) against the tables of the graph before anything starts, and
  :func:`write_scenario` writes the resolved values back with the tables' types (rcl
  refuses an integer for a double parameter);
* ``python -m ftc_common.parameters docs [--check]`` writes the Markdown tables of the
  package READMEs between ``<!-- parameters: module.TABLE -->`` and ``<!-- end -->``.

No rclpy import here, and no import of the packages that hold the tables: the tables are
passed in (the docs command imports the module a marker names).
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import difflib
import functools
import importlib
import math
import re
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from ftc_common.exit_codes import EXIT_FAILED, EXIT_OK

#: ``Param.field`` for a parameter of the node alone (no field of the core's dataclass).
NODE_ONLY = None

#: ``Param.length`` of a per-joint list: one value per joint of the section's ``robot``.
#: Its default is the PUMA 560 preset's; for a robot of another joint count a default whose
#: values are all equal is repeated, any other must be given (:func:`joint_default`).
JOINTS = "joints"


@dataclass(frozen=True)
class Param:
    """A node parameter.

    ``default`` gives the type (:attr:`type`): bool, int, float, str, or a non-empty list of
    one of them.  ``lo``/``hi`` bound a number or every element of a list, ``choices`` a
    string, ``length`` a list.  ``units`` are those of the value (``"1"`` for a pure number,
    ``""`` only for strings and booleans).  ``field`` names the attribute of the core's
    parameter dataclass the value sets (``""``: the parameter's name with dots as
    underscores; a dotted path reaches into a nested dataclass; :data:`NODE_ONLY`: a
    parameter of the node alone); ``convert`` maps the value to the field's (e.g. a rate in
    Hz to a period in s), else a list becomes a tuple.  ``robot_default``: see the field.
    """

    name: str
    default: object
    description: str
    lo: float | None = None
    hi: float | None = None
    choices: tuple | None = None
    length: int | None = None
    units: str = ""
    field: str | None = ""
    convert: Callable | None = None
    #: For a per-joint list (:data:`JOINTS`): the attribute of the section's robot
    #: (``arm_model.robot.Robot``, e.g. ``lower``: its URDF's limits) that is the default
    #: for that robot (:func:`joint_default`); ``default`` is the PUMA 560 preset's.
    robot_default: str | None = None

    def __post_init__(self):
        self.type  # noqa: B018 (raises on a default of no parameter type)
        number = self.type in ("double", "integer", "double[]", "integer[]")
        if number and not self.units:
            raise ValueError(f"{self.name}: a number needs its units ('1' if it has none)")
        check(self, self.default)  # the default passes its own checks

    @property
    def type(self) -> str:
        """The ROS 2 parameter type: bool, integer, double, string, or one of them + ``[]``."""
        d = self.default
        if isinstance(d, (list, tuple)):
            if not d:
                raise ValueError(f"{self.name}: a list default must not be empty")
            kinds = {_scalar_type(x) for x in d}
            if len(kinds) != 1 or None in kinds:
                raise ValueError(f"{self.name}: a list default must hold one type, got {d!r}")
            return kinds.pop() + "[]"
        kind = _scalar_type(d)
        if kind is None:
            raise ValueError(f"{self.name}: default {d!r} is not of a parameter type")
        return kind

    @property
    def field_path(self) -> str | None:
        """The dataclass field this parameter sets (None: node only)."""
        if self.field is NODE_ONLY:
            return None
        return self.field or self.name.replace(".", "_")

    def range_text(self) -> str:
        """The range or the choices, as the docs show them."""
        if self.choices:
            return " / ".join(self.choices)
        if self.lo is not None or self.hi is not None:
            lo = "−∞" if self.lo is None else _number(self.lo)
            hi = "∞" if self.hi is None else _number(self.hi)
            return f"[{lo}, {hi}]"
        return ""


def _scalar_type(x) -> str | None:
    if isinstance(x, bool):
        return "bool"
    if isinstance(x, int):
        return "integer"
    if isinstance(x, float):
        return "double"
    if isinstance(x, str):
        return "string"
    return None


def _number(x) -> str:
    if isinstance(x, float) and x.is_integer() and abs(x) < 1e6:
        return str(int(x))
    if isinstance(x, int) and abs(x) >= 1e6:
        return f"{x:,}"
    return f"{x:g}".replace("e+0", "e").replace("e-0", "e-").replace("e+", "e")


_TYPE_WORDS = {
    "bool": "true or false",
    "integer": "an integer",
    "double": "a number",
    "string": "a string",
}
_PLURAL = {"bool": "booleans", "integer": "integers", "double": "numbers", "string": "strings"}


def _scalar(kind: str, value, where: str):
    """``value`` as a ``kind`` (see :attr:`Param.type`); only an int widens to a float."""
    ok = {
        "bool": isinstance(value, bool),
        "integer": isinstance(value, int) and not isinstance(value, bool),
        "double": isinstance(value, (int, float)) and not isinstance(value, bool),
        "string": isinstance(value, str),
    }[kind]
    if not ok:
        raise ValueError(f"{where} must be {_TYPE_WORDS[kind]}, got {value!r}")
    if kind == "double":
        value = float(value)
        if not math.isfinite(value):
            raise ValueError(f"{where} must be finite, got {value!r}")
    return value


def check(p: Param, value, section: str | None = None, joints: int | None = None):
    """``value`` converted to ``p``'s type, or ValueError naming ``section.name``.

    An integer is accepted where a float is expected (and becomes a float), a list of
    integers where a list of floats is; nothing else is converted: a float for an integer,
    a bool or a string for a number are refused.  Then the range, the choices and the
    length of a list are checked (``joints``: the robot's joint count, the length of a
    :data:`JOINTS` list; None: any length).
    """
    where = f"{section}.{p.name}" if section else p.name
    kind = p.type
    if kind.endswith("[]"):
        if isinstance(value, tuple):
            value = list(value)
        if not isinstance(value, list):
            raise ValueError(f"{where} must be a list, got {value!r}")
        if p.length == JOINTS:
            if joints is not None and len(value) != joints:
                raise ValueError(
                    f"{where} must have {joints} values (one per joint of the robot), "
                    f"got {len(value)}: {value!r}"
                )
        elif p.length is not None and len(value) != p.length:
            raise ValueError(f"{where} must have {p.length} values, got {len(value)}: {value!r}")
        if not value:
            raise ValueError(f"{where} must have at least one value")
        try:
            value = [_scalar(kind[:-2], x, where) for x in value]
        except ValueError:
            raise ValueError(
                f"{where} must be a list of {_PLURAL[kind[:-2]]}, got {value!r}"
            ) from None
        items = value
    else:
        value = _scalar(kind, value, where)
        items = [value]
    if p.lo is not None and min(items) < p.lo:
        raise ValueError(f"{where} = {value!r} is below its minimum {_number(p.lo)}")
    if p.hi is not None and max(items) > p.hi:
        raise ValueError(f"{where} = {value!r} is above its maximum {_number(p.hi)}")
    if p.choices is not None and value not in p.choices:
        raise ValueError(f"{where} = {value!r}: must be one of {', '.join(p.choices)}")
    return value


def suggest(name: str, known) -> str:
    """ "; did you mean x?" for the closest of ``known``, or ""."""
    close = difflib.get_close_matches(name, sorted(known), n=1, cutoff=0.6)
    return f"; did you mean {close[0]}?" if close else ""


@functools.lru_cache(maxsize=32)
def robot_joints(robot: str) -> int:
    """The joint count of ``robot`` (an ``arm_model`` robot name or path); ValueError with
    the description's own one-line reason if it cannot be loaded."""
    from arm_model.robot import load_robot
    from arm_model.urdf import RobotDescriptionError

    try:
        return load_robot(robot).n
    except RobotDescriptionError as err:
        raise ValueError(str(err)) from None


def table_robot(table, values: dict, section: str | None = None) -> str | None:
    """The robot ``values`` (else the table's default) names, for a table with a ``robot``
    parameter; None for a table without one."""
    for p in table:
        if p.name == "robot":
            return check(p, values.get("robot", p.default), section)
    return None


def table_joints(table, values: dict, section: str | None = None) -> int | None:
    """The joint count of the robot ``values`` (else the table's default) names, for a
    table with a ``robot`` parameter; None for a table without one."""
    robot = table_robot(table, values, section)
    return None if robot is None else robot_joints(robot)


def robot_values(p: Param, robot: str, section: str | None = None) -> list:
    """The values of ``robot``'s attribute ``p.robot_default`` as ``p``'s default: infinite
    ones (a continuous joint's position limits) clipped to ``p``'s range; ValueError saying
    the parameter must be given if a finite one is outside it (e.g. an effort limit the
    URDF leaves at 0)."""
    from arm_model.robot import load_robot

    where = f"{section}.{p.name}" if section else p.name
    values = [float(x) for x in getattr(load_robot(robot), p.robot_default)]
    out = []
    for x in values:
        if math.isinf(x):
            x = p.lo if x < 0 and p.lo is not None else p.hi if x > 0 and p.hi is not None else x
        elif (p.lo is not None and x < p.lo) or (p.hi is not None and x > p.hi):
            raise ValueError(
                f"{where} must be given for this robot: its URDF's {p.robot_default} "
                f"{_value_text(values)} is outside {p.range_text()}"
            )
        out.append(x)
    return out


def joint_default(p: Param, joints: int | None, section: str | None = None, robot=None):
    """``p``'s default for a robot of ``joints`` joints (see :data:`JOINTS`); with
    ``p.robot_default`` and the name of a ``robot`` other than the preset (:data:`ROBOT`'s
    default, whose values ``default`` holds), that robot's values (:func:`robot_values`)."""
    d = p.default
    if p.length == JOINTS and p.robot_default and robot not in (None, ROBOT.default):
        return robot_values(p, robot, section)
    if p.length != JOINTS or joints is None or len(d) == joints:
        return d
    if all(x == d[0] for x in d):
        return [d[0]] * joints
    where = f"{section}.{p.name}" if section else p.name
    raise ValueError(
        f"{where} must be given for this robot ({joints} joints): its default "
        f"{_value_text(d)} is the PUMA 560 preset's"
    )


def resolve(table, overrides: dict | None = None, section: str | None = None) -> dict:
    """Defaults of ``table`` updated with ``overrides``, each checked; unknown names refused
    (with the closest known name as a suggestion).  Per-joint lists (:data:`JOINTS`) have
    the length of the ``robot`` parameter's arm."""
    overrides = dict(overrides or {})
    known = {p.name for p in table}
    for name in overrides:
        if name not in known:
            of = f" of {section}" if section else ""
            raise ValueError(f"{name}: unknown parameter{of}{suggest(name, known)}")
    robot = table_robot(table, overrides, section)
    n = None if robot is None else robot_joints(robot)
    return {
        p.name: check(
            p,
            overrides[p.name] if p.name in overrides else joint_default(p, n, section, robot),
            section,
            n,
        )
        for p in table
    }


# --- the core's dataclass -------------------------------------------------------------------


def _fields(cls, prefix: str = "") -> dict:
    """{dotted field path: default} of dataclass ``cls``, nested dataclasses expanded."""
    out = {}
    for f in dataclasses.fields(cls):
        if f.default is not dataclasses.MISSING:
            default = f.default
        elif f.default_factory is not dataclasses.MISSING:
            default = f.default_factory()
        else:
            default = dataclasses.MISSING
        if dataclasses.is_dataclass(default):
            out.update(_fields(type(default), f"{prefix}{f.name}."))
        else:
            out[prefix + f.name] = default
    return out


def _field_value(p: Param, value):
    if p.convert is not None:
        return p.convert(value)
    return tuple(value) if isinstance(value, list) else value


def check_dataclass(cls, table) -> None:
    """ValueError unless the fields of dataclass ``cls`` and the entries of ``table`` agree:
    every entry that is not :data:`NODE_ONLY` names a field, every field has an entry, and
    each field's default is its entry's default (after ``convert``)."""
    fields = _fields(cls)
    entries = {p.field_path: p for p in table if p.field_path is not None}
    problems = [
        f"table entry {p.name} has no field {path} in {cls.__name__}"
        for path, p in entries.items()
        if path not in fields
    ]
    problems += [
        f"field {cls.__name__}.{path} has no table entry" for path in fields if path not in entries
    ]
    for path, p in entries.items():
        if path in fields and _field_value(p, p.default) != fields[path]:
            problems.append(
                f"{cls.__name__}.{path} defaults to {fields[path]!r}, its table entry "
                f"{p.name} to {p.default!r}"
            )
    if problems:
        raise ValueError("; ".join(problems))


def build(cls, table, values: dict | None = None):
    """The core's parameter dataclass ``cls`` from ``values`` (resolved against ``table``:
    defaults for what is missing, each value checked), after :func:`check_dataclass`."""
    check_dataclass(cls, table)
    values = resolve(table, values)
    tree: dict = {}
    for p in table:
        path = p.field_path
        if path is None:
            continue
        *outer, last = path.split(".")
        node = tree
        for part in outer:
            node = node.setdefault(part, {})
        node[last] = _field_value(p, values[p.name])

    def make(c, kwargs):
        defaults = {f.name: f.default for f in dataclasses.fields(c)}
        for name, v in kwargs.items():
            if isinstance(v, dict):  # a nested dataclass: its type is that of its default
                kwargs[name] = make(type(defaults[name]), v)
        return c(**kwargs)

    return make(cls, tree)


#: The arm, in every node's table (field ``robot`` of each core's dataclass).
ROBOT = Param(
    "robot",
    "puma560_3dof",
    "the arm: a shipped arm_model robot (puma560_3dof = the paper's PUMA 560 joints 1-3, "
    "puma560, panda, ur5) or the path of its .urdf or sidecar .yaml; sizes every "
    "per-joint list",
)


def period(rate: float) -> float:
    """1 / ``rate``: a rate in Hz as a period in s (the tick of the cores' dataclasses)."""
    return 1.0 / rate


# --- scenario files -------------------------------------------------------------------------


def read_yaml(path) -> dict:
    """A ROS 2 parameter YAML file as a mapping (ValueError if it is not one)."""
    text = Path(path).read_text()
    return copy.deepcopy(_parse_yaml(str(path), text))


@functools.lru_cache(maxsize=1)
def yaml_loader():
    """PyYAML's SafeLoader reading ``1e-5`` as the number ROS 2's parameter files mean
    (YAML 1.1, PyYAML's default, needs a dot: ``1.0e-5``; without it the text was a string)."""
    import yaml

    class Loader(yaml.SafeLoader):
        pass

    pattern = re.compile(r"^[-+]?(?:[0-9][0-9_]*)?(?:\.[0-9_]*)?[eE][-+]?[0-9]+$")
    Loader.add_implicit_resolver("tag:yaml.org,2002:float", pattern, list("-+0123456789."))
    return Loader


def parse_value(text: str):
    """A command-line value (``--set NODE.NAME=VALUE``) read as YAML, as a parameter file
    would hold it; ValueError if it is not YAML."""
    import yaml

    try:
        return yaml.load(text, Loader=yaml_loader())
    except yaml.YAMLError:
        raise ValueError(f"{text!r} is not a YAML value") from None


def parse_sets(items, nodes) -> dict:
    """{node: {name: value}} from command-line ``--set NODE.NAME=VALUE`` items, each value
    read as YAML (:func:`parse_value`): the one reader of ``--set`` of every command.

    ``nodes``: the known node names (a scenario file's sections).  ValueError naming the
    item for one not of that form, of a node not in ``nodes`` (with the closest as a
    suggestion) or with a value that is not YAML; the names within a node are checked with
    the scenario file (:func:`validate_scenario`)."""
    out: dict = {}
    for item in items:
        key, sep, value = item.partition("=")
        node, dot, name = key.partition(".")
        if not sep or not dot or not name:
            raise ValueError(f"--set takes NODE.NAME=VALUE, got {item!r}")
        if node not in nodes:
            raise ValueError(
                f"--set {item!r}: unknown node {node!r}{suggest(node, nodes)}; "
                f"one of {', '.join(nodes)}"
            )
        try:
            out.setdefault(node, {})[name] = parse_value(value)
        except ValueError as err:
            raise ValueError(f"--set {item!r}: {err}") from None
    return out


@functools.lru_cache(maxsize=64)
def _parse_yaml(path: str, text: str):
    """The parsed document of ``text`` (cached: a campaign loads one scenario file per run)."""
    import yaml

    try:
        data = yaml.load(text, Loader=yaml_loader())
    except yaml.YAMLError as err:
        raise ValueError(f"{path}: not valid YAML ({err})") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ValueError(f"{path}: expected a mapping of node names to ros__parameters")
    return data


def _flatten(d: dict, prefix: str = "") -> dict:
    """Nested mappings as dotted names (``fault: {onset: 10}`` -> ``fault.onset``), as rcl
    reads them."""
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_flatten(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def _matches(pattern: list, name: list) -> bool:
    """rcl's node-name wildcards over ``/``-separated tokens: ``*`` one, ``**`` any number."""
    if not pattern:
        return not name
    if pattern[0] == "**":
        return any(_matches(pattern[1:], name[i:]) for i in range(len(name) + 1))
    return bool(name) and pattern[0] in ("*", name[0]) and _matches(pattern[1:], name[1:])


def _section_nodes(key, nodes) -> list:
    """The nodes (of root namespace) a section key applies to: ``node``, ``/node``, or a
    wildcard such as ``/**`` or ``/*``."""
    if not isinstance(key, str) or not key.strip("/"):
        return []
    tokens = key.strip("/").split("/")
    if "*" not in key:
        return [n for n in nodes if tokens == [n]]
    return [n for n in nodes if _matches(tokens, [n])]


def section_parameters(document: dict, section) -> dict:
    """The ``ros__parameters`` of ``section`` as dotted names; ValueError if malformed."""
    body = document[section]
    if not isinstance(body, dict) or set(body) != {"ros__parameters"}:
        raise ValueError(f"{section}: a section must hold exactly one key, ros__parameters")
    params = body["ros__parameters"]
    if params is None:
        return {}
    if not isinstance(params, dict):
        raise ValueError(f"{section}.ros__parameters must be a mapping of names to values")
    return _flatten(params)


def validate_scenario(
    document: dict, tables: dict, overrides: dict | None = None
) -> dict[str, dict]:
    """Every node's resolved values {node: {name: value}} from a scenario document.

    ``document``: a ROS 2 parameter file as parsed YAML (``{node: {ros__parameters:
    {...}}}``; a key may also be ``/node`` or a wildcard ``/**``, ``/*``, whose parameters
    go to every node whose table declares them, before the node's own section, as rcl
    applies them).  ``tables``: {node name: its Param table}.  ``overrides``: {node: {name:
    value}} on top (e.g. ``--set``).  Refused, each error naming ``section.parameter``: an
    unknown section (with the closest node name as a suggestion), an unknown parameter
    (with a suggestion), a value of the wrong type (an int for a float is converted, nothing
    else), out of range, or a list of the wrong length.  All errors are reported at once.
    """
    if not isinstance(document, dict):
        raise ValueError("a scenario must be a mapping of node names to ros__parameters")
    nodes = list(tables)
    given: dict[str, dict] = {n: {} for n in nodes}
    errors = []
    wildcard, own = [], []
    for key in document:
        (wildcard if isinstance(key, str) and "*" in key else own).append(key)
    for key in wildcard + own:
        targets = _section_nodes(key, nodes)
        if not targets and "*" not in str(key):
            errors.append(f"{key}: unknown section{suggest(str(key).strip('/'), nodes)}")
            continue
        try:
            params = section_parameters(document, key)
        except ValueError as err:
            errors.append(str(err))
            continue
        for name, value in params.items():
            takers = [n for n in targets if any(p.name == name for p in tables[n])]
            if not takers:
                known = {p.name for n in targets for p in tables[n]}
                if "*" in str(key):
                    where, of = key, f"any node {key} applies to"
                else:
                    where = of = targets[0]
                errors.append(f"{where}.{name}: unknown parameter of {of}{suggest(name, known)}")
            elif "*" in str(key):
                for n in takers:
                    given[n][name] = value
            else:
                given[targets[0]][name] = value
    for node, values in (overrides or {}).items():
        if node not in tables:
            errors.append(f"{node}: unknown section{suggest(str(node), nodes)}")
            continue
        given[node].update(values)
    out = {}
    for node, table in tables.items():
        known = {p.name for p in table}
        for name in given[node]:
            if name not in known:
                errors.append(f"{node}.{name}: unknown parameter of {node}{suggest(name, known)}")
        try:
            robot = table_robot(table, given[node], node)
            n = None if robot is None else robot_joints(robot)
        except ValueError as err:
            errors.append(str(err))
            continue
        for p in table:
            try:
                given_v = given[node]
                v = given_v[p.name] if p.name in given_v else joint_default(p, n, node, robot)
                out.setdefault(node, {})[p.name] = check(p, v, node, n)
            except ValueError as err:
                errors.append(str(err))
    errors = list(dict.fromkeys(errors))
    if errors:
        raise ValueError("; ".join(errors))
    return out


def load_scenario(path, tables: dict, overrides: dict | None = None) -> dict[str, dict]:
    """:func:`validate_scenario` of the file at ``path``; errors start with the path."""
    document = read_yaml(path)
    try:
        return validate_scenario(document, tables, overrides)
    except ValueError as err:
        raise ValueError(f"{path}: {err}") from None


def load_node_parameters(path, node_name: str) -> dict:
    """The ``ros__parameters`` of ``node_name`` in a ROS 2 parameter YAML file ({} if absent),
    as dotted names, unchecked; ``/**`` and ``/*`` sections first, as rcl applies them."""
    document = read_yaml(path)
    out = {}
    wildcard = [k for k in document if isinstance(k, str) and "*" in k]
    own = [k for k in document if k not in wildcard]
    for key in wildcard + own:
        if _section_nodes(key, [node_name.lstrip("/")]):
            out.update(section_parameters(document, key))
    return out


def write_scenario(values: dict, path, tables: dict | None = None, header: str = "") -> Path:
    """Write {node: {name: value}} as a ROS 2 parameter file the nodes load unchanged.

    With ``tables`` every value is checked (and converted) first.  Floats are always
    written as floats (``50.0``, never ``50``: rcl refuses an integer for a double
    parameter), strings that look like numbers or booleans are quoted.
    """
    import yaml

    document = {}
    for node, vals in values.items():
        if tables is not None:
            vals = resolve(tables[node], vals, node)
        document[node] = {"ros__parameters": {k: _plain(v) for k, v in vals.items()}}
    text = yaml.safe_dump(document, sort_keys=False, default_flow_style=None, width=1000)
    if header:
        text = "".join(f"# {line}\n" for line in header.splitlines()) + text
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def _plain(v):
    return [_plain(x) for x in v] if isinstance(v, (list, tuple)) else v


# --- docs -----------------------------------------------------------------------------------


def _value_text(v) -> str:
    """A value as a ROS 2 parameter file writes it."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return f'"{v}"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_value_text(x) for x in v) + "]"
    return repr(v)


def markdown_table(table) -> str:
    """The parameters as a Markdown table (name, type, default, range, units, description)."""
    rows = [
        "| parameter | type | default | range | units | description |",
        "|---|---|---|---|---|---|",
    ]
    for p in table:
        desc = p.description.replace("|", "\\|")
        rows.append(
            f"| `{p.name}` | {p.type} | `{_value_text(p.default)}` | {p.range_text()} | "
            f"{p.units} | {desc} |"
        )
    return "\n".join(rows)


MARKER = re.compile(
    r"(<!-- parameters: (?P<ref>[\w.]+(?: \+ [\w.]+)*) -->\n)(?P<body>.*?)(<!-- end -->)", re.S
)


def table_by_reference(ref: str) -> tuple:
    """The table a marker names: ``module.ATTR``, or several joined by `` + ``."""
    table = ()
    for part in ref.split(" + "):
        module, _, attr = part.rpartition(".")
        table += tuple(getattr(importlib.import_module(module), attr))
    return table


def render_docs(text: str) -> str:
    """``text`` with every marked table regenerated."""

    def table(m):
        generated = markdown_table(table_by_reference(m["ref"]))
        note = f"\n(Generated from `{m['ref']}` by `python -m ftc_common.parameters docs`.)\n"
        return f"{m[1]}{generated}\n{note}{m[4]}"

    return MARKER.sub(table, text)


def doc_files(root: Path) -> list[Path]:
    """The Markdown files of the repository at ``root`` that hold a parameter marker."""
    candidates = [root / "README.md", *sorted(root.glob("src/*/README.md"))]
    candidates += sorted((root / "docs").glob("*.md"))
    return [f for f in candidates if f.is_file() and MARKER.search(f.read_text())]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m ftc_common.parameters",
        description="Write the parameter tables of the docs from the packages' tables.",
    )
    sub = ap.add_subparsers(dest="command", required=True)
    docs = sub.add_parser("docs", help="rewrite the tables between parameter markers")
    docs.add_argument("files", nargs="*", type=Path, help="default: the repository's READMEs")
    docs.add_argument("--root", type=Path, default=Path.cwd(), help="repository root")
    docs.add_argument(
        "--check", action="store_true", help="change nothing; exit 1 if a file is stale"
    )
    args = ap.parse_args(argv)
    files = args.files or doc_files(args.root)
    stale = []
    for f in files:
        old = f.read_text()
        new = render_docs(old)
        if new != old:
            stale.append(f)
            if not args.check:
                f.write_text(new)
    verb = "stale" if args.check else "rewrote"
    for f in stale:
        try:
            f = f.resolve().relative_to(args.root.resolve())
        except ValueError:
            pass
        print(f"{verb}: {f}")
    if not files:
        print("no file with a parameter marker", file=sys.stderr)
        return EXIT_FAILED
    return EXIT_FAILED if (args.check and stale) else EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
