"""Joint trajectories as ros2_controllers' joint_trajectory_controller takes them, ROS-free.

A :class:`JointTrajectory` is ``trajectory_msgs/JointTrajectory`` as arrays: joint names,
times from start t_i (s, strictly increasing, t_0 >= 0), positions P (m x n, rad) and
optionally velocities V (rad/s) and accelerations A (rad/s^2) at every point.  n is the
number of joint names: nothing here assumes three joints.

Interpolation (:func:`sample`), as the JTC's ``spline`` interpolation does between two
points of a segment of length T:

* positions only: linear, q̇ = (p1 - p0) / T, q̈ = 0;
* positions and velocities: cubic (Hermite) through p0, v0, p1, v1;
* positions, velocities and accelerations: quintic through p0, v0, a0, p1, v1, a1.

A trajectory starting at ``start`` (s of simulation time) takes effect at the first tick
t_e >= start; from the reference state (q_d, q̇_d, q̈_d) at t_e the first segment goes to
point 0 at start + t_0 (the JTC's segment from the state before the trajectory, with the
state the controller commanded: its ``open_loop_control``); after the last point the
reference holds the last position at rest.  Before t_e the previous reference goes on: a
new trajectory replaces the rest of the old one from its start.

Checks before a trajectory is taken (:func:`check`), each refusal a :class:`Refused` with
a one-line reason: joint names (matched by name, in any order: unknown, missing,
duplicated), point fields of the wrong length or given for some points only,
accelerations without velocities, non-finite values, times not strictly increasing,
positions beyond the joint limits, velocities or accelerations beyond the robot's limits,
a last point that does not come to rest, and the interpolation between the points
sampled against the same limits (a cubic overshoots).  At the tick a trajectory takes
effect, :class:`ReferenceSource` checks the segment from the current reference the same
way, and refuses a trajectory that ends before that tick.

:func:`sample` is compiled (numba): the controller node and the headless loop call the same
code on the same floats.
"""

from __future__ import annotations

import csv
import hashlib
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numba import njit

LINEAR, CUBIC, QUINTIC = 0, 1, 2
INTERPOLATION = ("linear", "cubic", "quintic")
#: Samples per segment of the interpolation check (plus both ends).
CHECK_SAMPLES = 32
#: Most points a trajectory may have (a bound on the work a message can cause).
MAX_POINTS = 10_000
#: A last point "at rest": |v| below this (rad/s).
REST_VELOCITY = 1e-9


class Refused(ValueError):
    """A trajectory not taken; ``str()`` is the one-line reason."""


@dataclass(frozen=True)
class Limits:
    """Per joint: position range (rad), |velocity| (rad/s) and |acceleration| (rad/s^2)."""

    lower: tuple
    upper: tuple
    velocity: tuple
    acceleration: tuple

    def arrays(self):
        return tuple(
            np.asarray(v, dtype=float)
            for v in (self.lower, self.upper, self.velocity, self.acceleration)
        )


@dataclass(frozen=True, eq=False)
class JointTrajectory:
    """Arrays of a JointTrajectory (see the module docstring).  ``velocities`` and
    ``accelerations`` are None when the points do not give them."""

    names: tuple
    times: np.ndarray  # (m,) s from start
    positions: np.ndarray  # (m, n) rad
    velocities: np.ndarray | None = None  # (m, n) rad/s
    accelerations: np.ndarray | None = None  # (m, n) rad/s^2

    @property
    def mode(self) -> int:
        if self.velocities is None:
            return LINEAR
        return CUBIC if self.accelerations is None else QUINTIC

    @property
    def duration(self) -> float:
        return float(self.times[-1])

    def arrays(self):
        """(times, P, V, A, mode) for :func:`sample`; zeros where a field is not given."""
        z = np.zeros_like(self.positions)
        v = z if self.velocities is None else self.velocities
        a = z if self.accelerations is None else self.accelerations
        return self.times, self.positions, v, a, self.mode

    def reordered(self, names) -> JointTrajectory:
        """The same trajectory with its columns in the order of ``names`` (checked first)."""
        check_names(self.names, names)
        idx = [list(self.names).index(n) for n in names]

        def cols(a):
            return None if a is None else np.ascontiguousarray(a[:, idx])

        return JointTrajectory(
            tuple(names),
            self.times,
            cols(self.positions),
            cols(self.velocities),
            cols(self.accelerations),
        )


def digest(names, times_ns, positions, velocities, accelerations, stamp_ns: int) -> str:
    """Identity of a trajectory message, from its fields as sent (names, times from start
    in integer ns, per point lists, header stamp in ns): the controller reports it, the
    replay of a bag finds the message by it."""
    text = repr(
        (
            list(names),
            [int(t) for t in times_ns],
            [[float(x) for x in p] for p in positions],
            [[float(x) for x in p] for p in velocities],
            [[float(x) for x in p] for p in accelerations],
            int(stamp_ns),
        )
    )
    return hashlib.sha1(text.encode()).hexdigest()[:12]


def message_fields(msg):
    """(names, times from start ns, positions, velocities, accelerations, stamp ns) of a
    ``trajectory_msgs/JointTrajectory`` (rclpy's or a bag reader's: read by attribute)."""
    pts = list(msg.points)

    def rows(name):
        return [[float(x) for x in getattr(p, name)] for p in pts]

    st = msg.header.stamp
    return (
        [str(n) for n in msg.joint_names],
        [int(p.time_from_start.sec) * 1_000_000_000 + int(p.time_from_start.nanosec) for p in pts],
        rows("positions"),
        rows("velocities"),
        rows("accelerations"),
        int(st.sec) * 1_000_000_000 + int(st.nanosec),
    )


def replay_activations(recorded, robot_names, limits: Limits) -> list:
    """[(trajectory or None, digest, start s, t_e s)] for :meth:`ReferenceSource.replay`
    from recorded activations ``[{digest, start_s, tick_ns, message}]`` (``message``: the
    :func:`message_fields` as a list; ``ftc_analysis.bag_series`` reads them from a bag).
    Raises ValueError if a message is missing."""
    out = []
    for a in recorded:
        m = a.get("message")
        if m is None:
            raise ValueError(f"trajectory {a['digest']} took effect but is not in the recording")
        names, times_ns, pos, vel, acc, _stamp = m
        traj = None
        if times_ns:
            traj = check(from_points(names, times_ns, pos, vel, acc), robot_names, limits)
        out.append((traj, a["digest"], float(a["start_s"]), int(a["tick_ns"]) * 1e-9))
    return out


def check_names(given, robot) -> None:
    given, robot = list(given), list(robot)
    if len(set(given)) != len(given):
        dup = sorted({n for n in given if given.count(n) > 1})
        raise Refused(f"joint names given twice: {dup}")
    unknown = [n for n in given if n not in robot]
    if unknown:
        raise Refused(f"unknown joint names {unknown} (the robot's: {robot})")
    missing = [n for n in robot if n not in given]
    if missing:
        raise Refused(f"joint names missing: {missing} (every joint must be given)")


def from_points(names, times_ns, positions, velocities=None, accelerations=None):
    """A :class:`JointTrajectory` from per-point lists (the message's layout); times from
    start in integer ns (converted as ``ftc_common.timebase.seconds``).  Raises
    :class:`Refused` on a point field of the wrong length or given for some points only,
    and on accelerations without velocities."""
    names = tuple(str(n) for n in names)
    n, m = len(names), len(positions)
    if n == 0:
        raise Refused("no joint names")
    if m > MAX_POINTS:
        raise Refused(f"{m} points, more than {MAX_POINTS}")
    if len(times_ns) != m:
        raise Refused(f"{len(times_ns)} times for {m} points")

    def field(rows, what):
        rows = [list(r) for r in (rows or [[]] * m)]
        given = [len(r) > 0 for r in rows]
        if not any(given):
            return None
        if not all(given):
            raise Refused(f"{what} given for some points but not all")
        for i, r in enumerate(rows):
            if len(r) != n:
                raise Refused(f"point {i}: {len(r)} {what} for {n} joints")
        return np.array(rows, dtype=float).reshape(m, n)

    p = field(positions, "positions")
    if p is None:
        raise Refused("points without positions")
    v, a = field(velocities, "velocities"), field(accelerations, "accelerations")
    if a is not None and v is None:
        raise Refused("accelerations without velocities (give both, or positions only)")
    times = np.array([int(t) for t in times_ns], dtype=np.int64) * 1e-9
    return JointTrajectory(names, times, p, v, a)


# --- interpolation (compiled) ----------------------------------------------------------
@njit(cache=True, error_model="numpy")
def _segment(mode, T, tau, p0, v0, a0, p1, v1, a1, q, qd, qdd):
    """One segment of length T (s) at tau in [0, T]: fills q, qd, qdd (per joint)."""
    for j in range(q.shape[0]):
        if mode == 0 or T <= 0.0:
            d = p1[j] - p0[j]
            if T <= 0.0:
                q[j], qd[j], qdd[j] = p1[j], 0.0, 0.0
            else:
                q[j], qd[j], qdd[j] = p0[j] + d * (tau / T), d / T, 0.0
        elif mode == 1:
            c2 = (3.0 * (p1[j] - p0[j]) - (2.0 * v0[j] + v1[j]) * T) / (T * T)
            c3 = (2.0 * (p0[j] - p1[j]) + (v0[j] + v1[j]) * T) / (T * T * T)
            q[j] = p0[j] + tau * (v0[j] + tau * (c2 + tau * c3))
            qd[j] = v0[j] + tau * (2.0 * c2 + 3.0 * c3 * tau)
            qdd[j] = 2.0 * c2 + 6.0 * c3 * tau
        else:
            T2 = T * T
            T3 = T2 * T
            dp = p1[j] - p0[j]
            c2 = 0.5 * a0[j]
            c3 = (20.0 * dp - (8.0 * v1[j] + 12.0 * v0[j]) * T - (3.0 * a0[j] - a1[j]) * T2) / (
                2.0 * T3
            )
            c4 = (
                -30.0 * dp + (14.0 * v1[j] + 16.0 * v0[j]) * T + (3.0 * a0[j] - 2.0 * a1[j]) * T2
            ) / (2.0 * T3 * T)
            c5 = (12.0 * dp - 6.0 * (v1[j] + v0[j]) * T - (a0[j] - a1[j]) * T2) / (2.0 * T3 * T2)
            q[j] = p0[j] + tau * (v0[j] + tau * (c2 + tau * (c3 + tau * (c4 + tau * c5))))
            qd[j] = v0[j] + tau * (2.0 * c2 + tau * (3.0 * c3 + tau * (4.0 * c4 + 5.0 * c5 * tau)))
            qdd[j] = 2.0 * c2 + tau * (6.0 * c3 + tau * (12.0 * c4 + 20.0 * c5 * tau))


@njit(cache=True, error_model="numpy")
def sample(t, t_e, start, times, P, V, A, mode, c_p, c_v, c_a, q, qd, qdd):
    """The reference at t (s) of a trajectory (times, P, V, A, mode) starting at ``start``
    (s) that took effect at t_e (s) from the reference state (c_p, c_v, c_a); fills q, qd,
    qdd (rad, rad/s, rad/s^2).  Before point 0: the segment from (t_e, c) to point 0; after
    the last point: its position at rest."""
    m = times.shape[0]
    t0 = start + times[0]
    if t < t0:
        _segment(mode, t0 - t_e, t - t_e, c_p, c_v, c_a, P[0], V[0], A[0], q, qd, qdd)
        return
    t_last = start + times[m - 1]
    if t >= t_last:
        for j in range(q.shape[0]):
            q[j], qd[j], qdd[j] = P[m - 1, j], 0.0, 0.0
        return
    i = np.searchsorted(times, t - start, side="right") - 1
    # start + times[i] <= t in floats as the segment's own start computes it.
    while i > 0 and start + times[i] > t:
        i -= 1
    while i < m - 2 and start + times[i + 1] <= t:
        i += 1
    ti = start + times[i]
    _segment(
        mode,
        start + times[i + 1] - ti,
        t - ti,
        P[i],
        V[i],
        A[i],
        P[i + 1],
        V[i + 1],
        A[i + 1],
        q,
        qd,
        qdd,
    )


@njit(cache=True, error_model="numpy")
def _sampled_extremes(mode, T, p0, v0, a0, p1, v1, a1, k, lo, hi):
    """Per joint min/max of q and max |qd|, |qdd| over k + 1 samples of one segment."""
    n = p0.shape[0]
    q, qd, qdd = np.empty(n), np.empty(n), np.empty(n)
    qmin, qmax = np.full(n, np.inf), np.full(n, -np.inf)
    vmax, amax = np.zeros(n), np.zeros(n)
    for s in range(k + 1):
        _segment(mode, T, T * s / k, p0, v0, a0, p1, v1, a1, q, qd, qdd)
        for j in range(n):
            qmin[j], qmax[j] = min(qmin[j], q[j]), max(qmax[j], q[j])
            vmax[j], amax[j] = max(vmax[j], abs(qd[j])), max(amax[j], abs(qdd[j]))
    return qmin, qmax, vmax, amax


@njit(cache=True, error_model="numpy")
def _first_violation(mode, times, P, V, A, k, lo, hi, vl, al):
    """The first segment (index i: points i, i+1) whose sampled interpolation leaves the
    limits, or -1."""
    for i in range(times.shape[0] - 1):
        qmin, qmax, vmax, amax = _sampled_extremes(
            mode, times[i + 1] - times[i], P[i], V[i], A[i], P[i + 1], V[i + 1], A[i + 1], k,
            lo, hi,
        )  # fmt: skip
        for j in range(P.shape[1]):
            if (qmin[j] < lo[j] - 1e-12 or qmax[j] > hi[j] + 1e-12
                    or vmax[j] > vl[j] * (1 + 1e-9) or amax[j] > al[j] * (1 + 1e-9)):  # fmt: skip
                return i
    return -1


def _check_segment(what, mode, T, ends, limits: Limits, names) -> None:
    lo, hi, vl, al = limits.arrays()
    qmin, qmax, vmax, amax = _sampled_extremes(mode, float(T), *ends, CHECK_SAMPLES, lo, hi)
    for j, name in enumerate(names):
        if qmin[j] < lo[j] - 1e-12 or qmax[j] > hi[j] + 1e-12:
            raise Refused(
                f"{what}: {name} interpolated to [{qmin[j]:.4g}, {qmax[j]:.4g}] rad, "
                f"beyond its limits [{lo[j]:.4g}, {hi[j]:.4g}] rad"
            )
        if vmax[j] > vl[j] * (1 + 1e-9):
            raise Refused(
                f"{what}: {name} interpolated to |velocity| {vmax[j]:.4g} rad/s, "
                f"beyond {vl[j]:.4g} rad/s"
            )
        if amax[j] > al[j] * (1 + 1e-9):
            raise Refused(
                f"{what}: {name} interpolated to |acceleration| {amax[j]:.4g} rad/s², "
                f"beyond {al[j]:.4g} rad/s²"
            )


def check(traj: JointTrajectory, robot_names, limits: Limits) -> JointTrajectory:
    """The trajectory in the robot's joint order if it may be taken; :class:`Refused` with
    the reason if not (see the module docstring)."""
    tr = traj.reordered(robot_names)
    names = tr.names
    if len(tr.times) == 0:
        raise Refused("no points")
    for what, a in (
        ("times", tr.times),
        ("positions", tr.positions),
        ("velocities", tr.velocities),
        ("accelerations", tr.accelerations),
    ):
        if a is not None and not np.isfinite(a).all():
            raise Refused(f"{what} contain NaN or inf")
    if tr.times[0] < 0.0:
        raise Refused(f"point 0 at {tr.times[0]:g} s from start: before the start")
    bad = np.nonzero(np.diff(tr.times) <= 0.0)[0]
    if len(bad):
        i = int(bad[0]) + 1
        raise Refused(
            f"times from start not strictly increasing: point {i} at "
            f"{tr.times[i]:g} s after point {i - 1} at {tr.times[i - 1]:g} s"
        )
    lo, hi, vl, al = limits.arrays()
    for what, a, low, high, unit in (
        ("position", tr.positions, lo, hi, "rad"),
        ("velocity", tr.velocities, -vl, vl, "rad/s"),
        ("acceleration", tr.accelerations, -al, al, "rad/s²"),
    ):
        if a is None:
            continue
        out = np.argwhere((a < low) | (a > high))
        if len(out):
            i, j = (int(x) for x in out[0])
            raise Refused(
                f"point {i}: {names[j]} {what} {a[i, j]:.6g} {unit} beyond its "
                f"limits [{low[j]:.6g}, {high[j]:.6g}] {unit}"
            )
    if tr.velocities is not None and np.abs(tr.velocities[-1]).max() > REST_VELOCITY:
        raise Refused("the last point's velocities are not zero: the trajectory must end at rest")
    times, P, V, A, mode = tr.arrays()
    first = _first_violation(mode, times, P, V, A, CHECK_SAMPLES, lo, hi, vl, al)
    for i in range(max(first, 0), len(times) - 1 if first >= 0 else 0):  # the reason
        _check_segment(
            f"segment {i}-{i + 1}",
            mode,
            times[i + 1] - times[i],
            (P[i], V[i], A[i], P[i + 1], V[i + 1], A[i + 1]),
            limits,
            names,
        )
    return tr


# --- the controller's reference: the built-in cosine, replaced by trajectories -----------
@dataclass
class Active:
    """A trajectory that took effect at t_e (s) from the reference state ``c``."""

    traj: JointTrajectory | None  # None: a stop (hold ``c``'s position at rest)
    digest: str
    start: float
    t_e: float
    c: tuple
    done: bool = False
    args: tuple = ()  # (times, P, V, A, mode, c_p, c_v, c_a) for :func:`sample`

    def __post_init__(self):
        if self.traj is not None:
            c = tuple(np.asarray(x, dtype=float) for x in self.c)
            self.args = (*self.traj.arrays(), *c)

    @property
    def end(self) -> float:
        return self.t_e if self.traj is None else max(self.t_e, self.start + self.traj.duration)


@dataclass
class Pending:
    traj: JointTrajectory | None
    digest: str
    start: float | None  # s; None = at the next tick


class ReferenceSource:
    """q_d, q̇_d, q̈_d at t: the ``default`` (an object with ``sample(t)`` giving three
    n-tuples: the built-in cosine) until a trajectory takes effect.

    :meth:`submit` takes a trajectory already :func:`check`-ed (or None: stop); it waits
    until the first :meth:`sample` at t >= its start (None: the next sample), replacing a
    trajectory still waiting.  ``events`` collects what happened, for the node to report:
    ``(kind, digest, t, detail)`` with kind ``superseded``, ``active``, ``refused``,
    ``done``.  Times are s (``ftc_common.timebase.seconds`` of the tick stamps)."""

    def __init__(self, default, names, limits: Limits):
        self.default = default
        self.names = tuple(names)
        self.limits = limits
        n = len(self.names)
        self.active: Active | None = None
        self.pending: Pending | None = None
        self.events: list = []
        self._q, self._qd, self._qdd = np.empty(n), np.empty(n), np.empty(n)
        #: Every activation (digest, start s, t_e s): what a replay needs.
        self.activations: list = []
        #: A replay: {t_e (s): (trajectory, digest, start s)} submitted just before the
        #: sample at t_e, as the node had them then (:meth:`replay`).
        self.schedule: dict = {}

    def replay(self, activations) -> None:
        """Take ``activations`` [(trajectory or None, digest, start s, t_e s)] as a recorded
        run's controller took them: each is submitted at its tick t_e (``ftc_analysis``'s
        replay of a bag or a scenario)."""
        for traj, dig, start, t_e in activations:
            self.schedule[float(t_e)] = (traj, dig, start)

    def submit(self, traj: JointTrajectory | None, digest: str, start: float | None) -> None:
        if self.pending is not None:
            self.events.append(
                ("superseded", self.pending.digest, None, "replaced before it took effect")
            )
        self.pending = Pending(traj, digest, start)

    def _sample_active(self, t: float):
        a = self.active
        if a.traj is None:
            z = (0.0,) * len(self.names)
            return (a.c[0], z, z)
        sample(t, a.t_e, a.start, *a.args, self._q, self._qd, self._qdd)
        return tuple(self._q.tolist()), tuple(self._qd.tolist()), tuple(self._qdd.tolist())

    def current(self, t: float):
        if self.active is None:
            return self.default.sample(t)
        return self._sample_active(t)

    def _activate(self, p: Pending, t: float, ref) -> bool:
        start = t if p.start is None else p.start
        if p.traj is not None:
            end = start + p.traj.duration
            if end < t:
                self.events.append(
                    (
                        "refused",
                        p.digest,
                        t,
                        f"it ends at {end:.6g} s, before it could take effect at {t:.6g} s",
                    )
                )
                return False
            times, P, V, A, mode = p.traj.arrays()
            if start + times[0] > t:
                try:
                    _check_segment(
                        "from the current reference to point 0",
                        mode,
                        start + times[0] - t,
                        tuple(np.asarray(x, dtype=float) for x in ref) + (P[0], V[0], A[0]),
                        self.limits,
                        self.names,
                    )
                except Refused as err:
                    self.events.append(("refused", p.digest, t, str(err)))
                    return False
        self.active = Active(p.traj, p.digest, start, t, tuple(tuple(x) for x in ref))
        self.activations.append((p.digest, start, t))
        self.events.append(("active", p.digest, t, f"start {start:.9g} s"))
        return True

    def sample(self, t: float):
        """(q_d, q̇_d, q̈_d) at t (s), each an n-tuple; activates a trajectory due."""
        if self.schedule and t in self.schedule:
            traj, dig, start = self.schedule.pop(t)
            self.submit(traj, dig, start)
        ref = self.current(t)
        p = self.pending
        if p is not None and (p.start is None or p.start <= t):
            self.pending = None
            if self._activate(p, t, ref):
                ref = self._sample_active(t)
        a = self.active
        if a is not None and not a.done and t >= a.end:
            a.done = True
            self.events.append(("done", a.digest, t, "reached the last point"))
        return ref

    @property
    def builtin(self) -> bool:
        """True while nothing was ever submitted (the reference is the built-in one)."""
        return (
            self.active is None
            and self.pending is None
            and not self.activations
            and not self.schedule
        )


# --- files: YAML and CSV ------------------------------------------------------------------
def _ns(t) -> int:
    t = float(t)
    if not math.isfinite(t):
        raise Refused(f"time {t!r} is not finite")
    return int(round(t * 1e9))


def from_mapping(d: dict, default_names=None):
    """(trajectory, start s or None) from a mapping: ``joint_names`` (default
    ``default_names``), ``points``: a list of ``{time_from_start, positions, velocities?,
    accelerations?}``, and optional ``start`` (s of simulation time; absent = at once)."""
    if not isinstance(d, dict):
        raise Refused("a trajectory must be a mapping with 'points'")
    unknown = set(d) - {"joint_names", "points", "start"}
    if unknown:
        raise Refused(f"unknown trajectory keys {sorted(unknown)}")
    names = d.get("joint_names", default_names)
    pts = d.get("points") or []
    if not isinstance(pts, list) or not all(isinstance(p, dict) for p in pts):
        raise Refused("points must be a list of mappings")
    for i, p in enumerate(pts):
        bad = set(p) - {"time_from_start", "positions", "velocities", "accelerations"}
        if bad or "time_from_start" not in p:
            raise Refused(
                f"point {i}: needs time_from_start, positions (and optionally "
                f"velocities, accelerations); got {sorted(p)}"
            )
    traj = from_points(
        names or (),
        [_ns(p["time_from_start"]) for p in pts],
        [p.get("positions") or [] for p in pts],
        [p.get("velocities") or [] for p in pts],
        [p.get("accelerations") or [] for p in pts],
    )
    start = d.get("start")
    return traj, (None if start is None else _ns(start) * 1e-9)


def load_file(path, default_names=None):
    """(trajectory, start s or None) from a YAML file (:func:`from_mapping`) or a CSV file
    with a header ``time_from_start,<joint>,...`` (positions; columns ``<joint>.velocity``
    and ``<joint>.acceleration`` for the other fields)."""
    path = Path(path)
    if path.suffix.lower() == ".csv":
        with path.open(newline="") as f:
            rows = list(csv.DictReader(f))
        if not rows:
            raise Refused(f"{path.name}: no rows")
        cols = [c for c in rows[0] if c != "time_from_start"]
        names = [c for c in cols if "." not in c]
        if "time_from_start" not in rows[0]:
            raise Refused(f"{path.name}: no time_from_start column")

        def field(suffix):
            keys = [f"{n}{suffix}" for n in names]
            if not all(k in rows[0] for k in keys):
                return [[] for _ in rows]
            return [[float(r[k]) for k in keys] for r in rows]

        try:
            return from_points(
                names,
                [_ns(r["time_from_start"]) for r in rows],
                field(""),
                field(".velocity"),
                field(".acceleration"),
            ), None
        except ValueError as err:
            raise Refused(f"{path.name}: {err}") from None
    import yaml

    return from_mapping(yaml.safe_load(path.read_text()), default_names)


def to_mapping(traj: JointTrajectory, start: float | None = None) -> dict:
    """The YAML mapping of :func:`from_mapping` for ``traj``."""
    pts = []
    for i, t in enumerate(traj.times):
        p = {"time_from_start": float(t), "positions": [float(x) for x in traj.positions[i]]}
        if traj.velocities is not None:
            p["velocities"] = [float(x) for x in traj.velocities[i]]
        if traj.accelerations is not None:
            p["accelerations"] = [float(x) for x in traj.accelerations[i]]
        pts.append(p)
    d = {"joint_names": list(traj.names), "points": pts}
    if start is not None:
        d["start"] = float(start)
    return d


def move_to(names, target, duration: float) -> JointTrajectory:
    """One point: ``target`` (rad) at ``duration`` s, at rest (velocities and accelerations
    zero): from the current reference a quintic, a minimum-jerk move when it starts at rest."""
    n = len(names)
    if len(target) != n:
        raise Refused(f"{len(target)} target positions for {n} joints")
    z = [[0.0] * n]
    return from_points(names, [_ns(duration)], [list(map(float, target))], z, z)


def warm_up() -> None:
    """Compile (or load from the numba cache) the interpolation, once, before the first tick."""
    lim = Limits((-1.0,), (1.0,), (10.0,), (100.0,))
    for mode in (LINEAR, CUBIC, QUINTIC):
        tr = from_points(
            ("a",),
            [500_000_000, 1_000_000_000],
            [[0.1], [0.2]],
            [[0.0], [0.0]] if mode else None,
            [[0.0], [0.0]] if mode == QUINTIC else None,
        )
        check(tr, ("a",), lim)
        times, P, V, A, md = tr.arrays()
        z = np.zeros(1)
        sample(0.25, 0.0, 0.0, times, P, V, A, md, z, z, z, np.empty(1), np.empty(1), np.empty(1))
