"""A recorded run as the same time series the headless run produces.

Reads a bag of this graph (any reader-compatible rosbag2 directory) with ``rosbags`` and
aligns it per tick k (docs/graph_contract.md):

* stamped JointState topics (measurement, ground truth, velocity estimate, torque,
  reference) by their header stamps;
* the observer's Float64MultiArray estimates (uncertainty, fault) by order: the observer
  publishes exactly one of each per velocity estimate, so the i-th belongs to the i-th
  velocity estimate's stamp;
* the injector's fault by order against the torque stamps it answers;
* the per-joint fault status from the observer's stamped ``/diagnostics`` entries.

Errors in the bag (missing topics, counts that do not match) raise :class:`BagError` with
what is wrong, never a bare traceback.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ftc_analysis.metrics import fault_onset
from ftc_common.timebase import seconds
from ftc_ros import topics
from puma_sim.plant import uncertainty_acceleration


class BagError(ValueError):
    """The bag cannot be analysed; the message says why."""


def read_topics(path) -> dict:
    """{topic: [(log_time_ns, message), ...]} of every message in the bag, in log order."""
    from rosbags.highlevel import AnyReader, AnyReaderError

    from ftc_recording.bag import typestore

    path = Path(path)
    if not path.is_dir():
        raise BagError(f"{path}: not a bag directory")
    if not (path / "metadata.yaml").is_file():
        raise BagError(
            f"{path}: no metadata.yaml (a bag cut short by a hard kill? "
            f"recover it: python -m ftc_recording.bag_tools recover {path})"
        )
    out: dict = {}
    try:
        with AnyReader([path], default_typestore=typestore()) as reader:
            for conn, t, raw in reader.messages():
                out.setdefault(conn.topic, []).append((t, reader.deserialize(raw, conn.msgtype)))
    except (AnyReaderError, OSError, KeyError, ValueError, EOFError) as err:
        raise BagError(f"{path}: cannot read the bag ({err})") from None
    except Exception as err:  # noqa: BLE001 - a corrupted file fails in the reader's depths
        raise BagError(
            f"{path}: cannot read the bag, the file is damaged "
            f"({type(err).__name__}: {err}); try "
            f"python -m ftc_recording.bag_tools recover {path}"
        ) from None
    return out


def _stamp(m) -> int:
    return m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec


def _by_stamp(msgs, field):
    return {_stamp(m): tuple(getattr(m, field)) for _, m in msgs}


def _status_steps(diag_msgs):
    """[(stamp_ns, (s1, s2, s3))] from the observer's per-joint diagnostics, in stamp order."""
    steps = []
    for _, m in diag_msgs:
        joints = {s.name: s for s in m.status if s.name.startswith("ftc_observers: joint_")}
        if len(joints) != 3:
            continue
        levels = tuple(
            int(joints[f"ftc_observers: joint_{i} fault"].level == 2) for i in (1, 2, 3)
        )
        onsets = tuple(
            float(
                {kv.key: kv.value for kv in joints[f"ftc_observers: joint_{i} fault"].values}.get(
                    "onset_s", "nan"
                )
            )
            for i in (1, 2, 3)
        )
        steps.append((_stamp(m), levels, onsets))
    steps.sort(key=lambda s: s[0])
    return steps


def _learning_steps(diag_msgs):
    """[(stamp_ns, learning)] from the observer's node status (published on every change)."""
    steps = []
    for _, m in diag_msgs:
        for st in m.status:
            if st.name == "ftc_observers: observer":
                values = {kv.key: kv.value for kv in st.values}
                if "learning" in values:
                    steps.append((_stamp(m), values["learning"] == "True"))
    steps.sort(key=lambda x: x[0])
    return steps


def _step_function(ticks, steps, initial):
    """The value of a piecewise-constant signal, given by (stamp, value) changes, per tick."""
    out, i, current = [], 0, initial
    for k in ticks:
        while i < len(steps) and steps[i][0] <= k:
            current = steps[i][1]
            i += 1
        out.append(current)
    return out


def controller_mode(diag_msgs) -> str | None:
    """The controller's mode as its /diagnostics report it (None if it never did)."""
    for _, m in diag_msgs:
        for s in m.status:
            for kv in s.values:
                if kv.key == "mode" and s.name.startswith("ftc_controller"):
                    return kv.value
    return None


def series_from_bag(path, uncertainty_scale: float = 1.0, mode: str | None = None):
    """The run recorded in ``path`` as a :class:`ftc_analysis.headless.Series`.

    ``uncertainty_scale`` is the plant's (the true Δ is computed from the recorded ground
    truth, for evaluation, as the headless run does); ``mode`` defaults to the controller
    mode the bag's /diagnostics report.
    """
    from ftc_analysis.headless import Series

    by_topic = read_topics(path)
    needed = (
        topics.JOINT_STATES,
        topics.GROUND_TRUTH,
        topics.TORQUE,
        topics.REFERENCE,
        topics.VELOCITY_ESTIMATE,
        topics.UNCERTAINTY_ESTIMATE,
        topics.FAULT_ESTIMATE,
    )
    missing = [t for t in needed if not by_topic.get(t)]
    if missing:
        raise BagError(f"{path}: no messages on {', '.join(missing)} (not a bag of this graph?)")
    y = _by_stamp(by_topic[topics.JOINT_STATES], "position")
    q = _by_stamp(by_topic[topics.GROUND_TRUTH], "position")
    qd = _by_stamp(by_topic[topics.GROUND_TRUTH], "velocity")
    tau = _by_stamp(by_topic[topics.TORQUE], "effort")
    q_ref = _by_stamp(by_topic[topics.REFERENCE], "position")
    qd_ref = _by_stamp(by_topic[topics.REFERENCE], "velocity")
    qdd_ref = _by_stamp(by_topic[topics.REFERENCE], "effort")
    vel = by_topic[topics.VELOCITY_ESTIMATE]
    unc, fhat = by_topic[topics.UNCERTAINTY_ESTIMATE], by_topic[topics.FAULT_ESTIMATE]
    if not len(vel) == len(unc) == len(fhat):
        raise BagError(
            f"{path}: the observer's outputs do not match in count (velocity "
            f"{len(vel)}, uncertainty {len(unc)}, fault {len(fhat)}): messages lost"
        )
    x1 = {_stamp(m): tuple(m.position) for _, m in vel}
    x2 = {_stamp(m): tuple(m.velocity) for _, m in vel}
    dh = {_stamp(m): tuple(u.data) for (_, m), (_, u) in zip(vel, unc, strict=False)}
    fh = {_stamp(m): tuple(f.data) for (_, m), (_, f) in zip(vel, fhat, strict=False)}
    faults = by_topic.get(topics.FAULT, [])
    torque_stamps = [_stamp(m) for _, m in by_topic[topics.TORQUE]]
    fault = {ns: tuple(f.data) for ns, (_, f) in zip(torque_stamps, faults, strict=False)}

    ticks = sorted(set(y) & set(q) & set(tau) & set(q_ref) & set(x2))
    if len(ticks) < 2:
        raise BagError(f"{path}: fewer than two complete ticks recorded")
    mode = mode or controller_mode(by_topic.get(topics.DIAGNOSTICS, [])) or "recorded"
    zero = (0.0, 0.0, 0.0)
    arr = lambda d, default=None: np.array([d.get(k, default) for k in ticks], dtype=float)  # noqa: E731
    diag = by_topic.get(topics.DIAGNOSTICS, [])
    steps = _status_steps(diag)
    status = _step_function(ticks, [(ns, levels) for ns, levels, _ in steps], (0, 0, 0))
    learning = _step_function(ticks, _learning_steps(diag), False)
    detection = steps[-1][2] if steps else (math.nan,) * 3
    qa, qda = arr(q), arr(qd)
    delta = np.array(
        [uncertainty_acceleration(a, b, uncertainty_scale) for a, b in zip(qa, qda, strict=False)]
    )
    nan3 = np.full((len(ticks), 3), math.nan)
    t = np.array([seconds(k) for k in ticks])
    fault_arr = arr(fault, zero) if faults else np.zeros((len(ticks), 3))
    return Series(
        mode=mode,
        t=t,
        q=qa,
        qd=qda,
        y=arr(y),
        x1_hat=arr(x1),
        x2_hat=arr(x2),
        delta_hat=arr(dh),
        delta=delta,
        fault_hat=arr(fh),
        z_eq=nan3,
        fault=fault_arr,
        tau=arr(tau),
        saturated=np.zeros((len(ticks), 3), dtype=bool),
        q_ref=arr(q_ref),
        qd_ref=arr(qd_ref),
        qdd_ref=arr(qdd_ref),
        status=np.array(status, dtype=int),
        detection_time=np.array(detection, dtype=float),
        learning=np.array(learning, dtype=bool),
        fault_onset=fault_onset(t, fault_arr),
        wall_time=math.nan,
        info={
            "bag": str(path),
            "ticks": len(ticks),
            "counts": {t: len(v) for t, v in by_topic.items()},
            "faults_recorded": bool(faults),
        },
    )
