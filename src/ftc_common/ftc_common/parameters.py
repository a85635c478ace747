"""Parameter tables: one declaration serves the node, the headless run and the docs.

Each package lists its node's parameters once, as a tuple of :class:`Param`.  The node
declares them with descriptions and ranges (``ftc_ros.params.declare_table``); the
headless scenario and the bag replay read the same ROS 2 parameter YAML file with
:func:`load_node_parameters` and :func:`resolve`, so a scenario file means the same thing
with or without ROS.  No rclpy import here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class Param:
    """A node parameter: name, default (its type is the parameter's), description, range."""

    name: str
    default: object
    description: str
    lo: float | None = None
    hi: float | None = None
    choices: tuple | None = None
    length: int | None = None  # for list parameters: required length


def check(p: Param, value):
    """Return ``value`` converted to ``p``'s type, or raise ValueError naming ``p.name``."""
    d = p.default
    if isinstance(d, bool):
        if not isinstance(value, bool):
            raise ValueError(f"{p.name} must be true or false, got {value!r}")
    elif isinstance(d, int):
        if isinstance(value, bool) or not isinstance(value, int):
            raise ValueError(f"{p.name} must be an integer, got {value!r}")
    elif isinstance(d, float):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f"{p.name} must be a number, got {value!r}")
        value = float(value)
        if not math.isfinite(value):
            raise ValueError(f"{p.name} must be finite, got {value!r}")
    elif isinstance(d, str):
        if not isinstance(value, str):
            raise ValueError(f"{p.name} must be a string, got {value!r}")
    elif isinstance(d, (list, tuple)):
        if not isinstance(value, (list, tuple)):
            raise ValueError(f"{p.name} must be a list, got {value!r}")
        if p.length is not None and len(value) != p.length:
            raise ValueError(f"{p.name} must have {p.length} values, got {len(value)}")
        if d and isinstance(d[0], float):
            if not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in value):
                raise ValueError(f"{p.name} must be a list of numbers, got {value!r}")
            value = [float(x) for x in value]
            if not all(math.isfinite(x) for x in value):
                raise ValueError(f"{p.name} must be finite, got {value!r}")
    if p.lo is not None and (min(value) if isinstance(value, list) else value) < p.lo:
        raise ValueError(f"{p.name} = {value!r} is below its minimum {p.lo:g}")
    if p.hi is not None and (max(value) if isinstance(value, list) else value) > p.hi:
        raise ValueError(f"{p.name} = {value!r} is above its maximum {p.hi:g}")
    if p.choices is not None and value not in p.choices:
        raise ValueError(f"{p.name} = {value!r}: must be one of {', '.join(p.choices)}")
    return value


def resolve(table, overrides: dict | None = None) -> dict:
    """Defaults of ``table`` updated with ``overrides``, each checked; unknown names refused."""
    overrides = dict(overrides or {})
    known = {p.name for p in table}
    unknown = sorted(set(overrides) - known)
    if unknown:
        raise ValueError(
            f"unknown parameter(s) {', '.join(unknown)}; known: {', '.join(sorted(known))}"
        )
    return {p.name: check(p, overrides.get(p.name, p.default)) for p in table}


def load_node_parameters(path, node_name: str) -> dict:
    """The ``ros__parameters`` of ``node_name`` in a ROS 2 parameter YAML file ({} if absent).

    Accepts the node name with or without a leading slash, and the ``/**`` wildcard
    section, which applies to every node (as ``--params-file`` does).
    """
    import yaml

    text = Path(path).read_text()
    try:
        data = yaml.safe_load(text) or {}
    except yaml.YAMLError as err:
        raise ValueError(f"{path}: not valid YAML ({err})") from None
    if not isinstance(data, dict):
        raise ValueError(f"{path}: expected a mapping of node names to ros__parameters")
    out = {}
    for key in ("/**", node_name.lstrip("/"), "/" + node_name.lstrip("/")):
        section = data.get(key)
        if section is None:
            continue
        if not isinstance(section, dict) or not isinstance(
            section.get("ros__parameters", {}), dict
        ):
            raise ValueError(f"{path}: section '{key}' must hold a ros__parameters mapping")
        out.update(section.get("ros__parameters") or {})
    return out


def markdown_table(table) -> str:
    """The parameters as a Markdown table (name, default, range, description) for the docs."""
    rows = ["| parameter | default | range | description |", "|---|---|---|---|"]
    for p in table:
        rng = ""
        if p.choices:
            rng = " / ".join(p.choices)
        elif p.lo is not None or p.hi is not None:
            rng = f"[{p.lo:g}, {p.hi:g}]"
        rows.append(f"| `{p.name}` | `{p.default!r}` | {rng} | {p.description} |")
    return "\n".join(rows)
