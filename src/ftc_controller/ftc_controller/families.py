"""Reference families for scenarios and campaigns: a spec (a mapping) to a trajectory.

``family`` names one; the other keys are its parameters (units: rad, s), ``seed`` seeds
``numpy.random.default_rng`` where the family draws::

    {family: cosine, amplitude: [0.6, 0.4, 0.3], frequency: [0.1, 0.2, 0.3]}
    {family: point_to_point, seed: 1, moves: 4, move_time: 2.0, rest: 0.5, span: 0.6}
    {family: pick_and_place, cycles: 2, pick: [0.5, 0.3, -0.3], place: [-0.5, 0.3, -0.3],
     lift: [0.0, -0.2, 0.2], move_time: 1.0, dwell: 0.3}
    {family: spline, seed: 3, knots: 6, knot_time: 1.5, span: 0.5}

* ``cosine``: the built-in reference q0 + A (1 - cos 2 pi f t) (the paper scenario's);
* ``point_to_point``: ``moves`` minimum-jerk moves (quintic, at rest at both ends) of
  ``move_time`` s each between poses drawn uniformly in q0 ± ``span`` (inside the joint
  limits), each followed by ``rest`` s at rest; the last move returns to q0;
* ``pick_and_place``: ``cycles`` times q0 → above pick → pick → above pick → above place
  → place → above place → q0, minimum-jerk moves of ``move_time`` s with ``dwell`` s at
  pick and place; ``pick``/``place`` are offsets from q0, ``lift`` the offset "above";
* ``spline``: a cubic through ``knots`` poses drawn in q0 ± ``span``, ``knot_time`` s
  apart, velocities by central differences (Catmull-Rom), starting from q0 and ending at
  rest at q0.

Per-joint values (a list of one per joint, or one number for every joint) default to the
PUMA 560 preset's (three joints); for an arm of another joint count a default that is not
one number for all joints must be given.  Joint names and limits are the robot's.

Every generated trajectory is checked (:func:`ftc_controller.joint_trajectory.check`)
like any trajectory sent to the controller: a spec too fast for the limits is refused.
"""

from __future__ import annotations

import numpy as np

from ftc_controller import joint_trajectory as jt

FAMILIES = ("cosine", "point_to_point", "pick_and_place", "spline")
KEYS = {
    "cosine": {"amplitude", "frequency"},
    "point_to_point": {"seed", "moves", "move_time", "rest", "span"},
    "pick_and_place": {"cycles", "pick", "place", "lift", "move_time", "dwell"},
    "spline": {"seed", "knots", "knot_time", "span"},
}


def _rest_points(poses, durations):
    """Points of moves to ``poses`` ending at rest after ``durations`` s each (times
    cumulative); consecutive equal poses make a rest."""
    t, times, pos = 0.0, [], []
    for p, d in zip(poses, durations, strict=True):
        t += float(d)
        times.append(jt._ns(t))
        pos.append([float(x) for x in p])
    return times, pos


def _vector(v, n, what):
    v = [float(x) for x in (v if isinstance(v, (list, tuple)) else [v] * n)]
    if len(v) != n:
        raise jt.Refused(f"{what}: {len(v)} values for {n} joints")
    return np.array(v)


def _given(spec, key, default, n):
    """``spec[key]`` per joint, else ``default`` (the PUMA preset's; repeated when it is
    one value for all joints, refused for another joint count otherwise)."""
    if key in spec:
        return _vector(spec[key], n, key)
    if isinstance(default, (list, tuple)) and len(default) != n:
        if any(x != default[0] for x in default):
            raise jt.Refused(
                f"{spec['family']}: {key} must be given for {n} joints "
                f"(its default {list(default)} is the PUMA 560 preset's)"
            )
        default = default[0]
    return _vector(default, n, key)


def generate(spec: dict, q0, names, limits: jt.Limits):
    """The trajectory of ``spec`` starting at rest at q0 (rad): a
    :class:`~ftc_controller.joint_trajectory.JointTrajectory` (checked), or for ``cosine``
    the dict ``{amplitude, frequency}`` of the built-in reference."""
    if not isinstance(spec, dict) or spec.get("family") not in FAMILIES:
        raise jt.Refused(f"a trajectory family must be one of {', '.join(FAMILIES)}, got {spec!r}")
    fam = spec["family"]
    extra = set(spec) - KEYS[fam] - {"family"}
    if extra:
        raise jt.Refused(f"{fam}: unknown keys {sorted(extra)} (known: {sorted(KEYS[fam])})")
    n = len(names)
    q0 = np.asarray(q0, dtype=float)
    if q0.shape != (n,):
        raise jt.Refused(f"{fam}: q0 has {q0.size} values for {n} joints")
    lo, hi, _, _ = limits.arrays()
    if fam == "cosine":
        amp = _given(spec, "amplitude", [0.6, 0.4, 0.3], n)
        freq = _given(spec, "frequency", [0.1, 0.2, 0.3], n)
        return {"amplitude": [float(x) for x in amp], "frequency": [float(x) for x in freq]}
    if fam == "point_to_point":
        rng = np.random.default_rng(int(spec.get("seed", 0)))
        moves, mt = int(spec.get("moves", 4)), float(spec.get("move_time", 2.0))
        rest, span = float(spec.get("rest", 0.5)), _given(spec, "span", 0.6, n)
        poses, durs = [], []
        for k in range(moves):
            p = q0 if k == moves - 1 else np.clip(q0 + rng.uniform(-span, span), lo, hi)
            poses += [p, p] if rest > 0 else [p]
            durs += [mt, rest] if rest > 0 else [mt]
        vel = True
    elif fam == "pick_and_place":
        cycles, mt = int(spec.get("cycles", 2)), float(spec.get("move_time", 1.0))
        dwell = float(spec.get("dwell", 0.3))
        pick = q0 + _given(spec, "pick", [0.5, 0.3, -0.3], n)
        place = q0 + _given(spec, "place", [-0.5, 0.3, -0.3], n)
        lift = _given(spec, "lift", [0.0, -0.2, 0.2], n)
        poses, durs = [], []
        for _ in range(cycles):
            for p, d in (
                (pick + lift, mt),
                (pick, mt),
                (pick, dwell),
                (pick + lift, mt),
                (place + lift, mt),
                (place, mt),
                (place, dwell),
                (place + lift, mt),
                (q0, mt),
            ):
                if d > 0:
                    poses.append(p)
                    durs.append(d)
        vel = True
    else:  # spline
        rng = np.random.default_rng(int(spec.get("seed", 0)))
        knots, kt = int(spec.get("knots", 6)), float(spec.get("knot_time", 1.5))
        span = _given(spec, "span", 0.5, n)
        if knots < 1:
            raise jt.Refused("spline: knots must be >= 1")
        inner = [np.clip(q0 + rng.uniform(-span, span), lo, hi) for _ in range(knots)]
        pts = [q0, *inner, q0]
        times, pos = _rest_points(pts[1:], [kt] * (len(pts) - 1))
        vels = []
        for i in range(1, len(pts)):
            nxt = pts[i + 1] if i + 1 < len(pts) else None
            v = np.zeros(n) if nxt is None else (nxt - pts[i - 1]) / (2.0 * kt)
            vels.append([float(x) for x in v])
        tr = jt.from_points(names, times, pos, vels)
        return jt.check(tr, names, limits)
    if not poses:
        raise jt.Refused(f"{fam}: no moves")
    times, pos = _rest_points(poses, durs)
    z = [[0.0] * n for _ in pos]
    tr = jt.from_points(names, times, pos, z if vel else None, z if vel else None)
    return jt.check(tr, names, limits)
