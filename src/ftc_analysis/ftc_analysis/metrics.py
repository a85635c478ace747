"""Metrics of a run from plain arrays (headless series or a recorded bag alike).

Per joint, for one run with fault onset T_f (s):

* tracking RMS error of e = q_d - q before the fault, over [settle, T_f), and with the
  fault active, over [T_f + settle, end]  (rad);
* maximum |e| over the whole run and over [T_f, end] (the onset transient included);
* velocity estimate RMS error x2_hat - qd over [settle, end] (rad/s);
* NN uncertainty RMS error Delta_hat - Delta over [settle, T_f) (rad/s^2), and split in
  the two things it mixes (given the per-tick ``learning`` flag):

  - *during learning*: over the second half of the learning window [t_a, t_b)
    (t_a = first tick with learning on, t_b = one tick after the last): the NN
    observer tracking Delta online while eq. 10-11 run, which is what the paper's
    Fig. 2 shows ("first in normal operation");
  - *frozen*: over [max(t_b, settle), T_f): the frozen network (eq. 13-14) on data
    it has not been trained on.  Without learning in the run (weights loaded or
    learning off), the whole pre-fault window [settle, T_f) is "frozen".

  Each comes with the RMS of Delta over the same window and the ratio error / RMS;
* fault estimate RMS error phi_hat - phi over [T_f + settle, end], and the RMS of
  phi_hat over [settle, T_f) (the residual a fault-free joint shows) (rad/s^2);
* the diagnosis, two times named apart (as in ``ftc_campaign.metrics``): the **onset
  estimate** T̂_f, the diagnosis' estimate of when the fault began (identification), given
  as ``onset_error`` = T̂_f - T_f; and the **flag time**, when the alarm was raised
  (``diag_persistence`` or ``diag_confirm_ticks`` ticks later), given as ``flag_delay`` =
  flag time - T_f.  A run whose flag times were not recorded (a bag from before the
  observer published them) has ``flag_time`` None and ``flag_time_recorded`` False: the
  flag delay is not reported, never estimated;
* isolation, in the conventions of ``ftc_campaign.metrics``: the set flagged by the end of
  the run against the true set, correct iff equal and no flag was raised before T_f (a
  false alarm).  The true set is

  - for a **torque fault** (``torque_bias``, ``loss_of_effectiveness``) the faulty
    *actuators* (``fault.joints``), judged on the method's actuator-space flags when it
    has them (``method: robust``), else on its joint flags: ``isolation_view`` says which
    (a torque fault on actuator j accelerates every joint coupled through M(q)⁻¹, so the
    joints it acts on are not the truth);
  - for an **acceleration fault** (``constant``, ``sinusoid``, ``paper``) the faulty
    *joints* (those whose true fault acceleration is non-zero), judged on the joint flags;
  - with the fault class not known, isolation is not judged (``isolation_correct`` None).

``settle`` (default 1 s) skips the start-up of the observers and the onset transient,
as the issue's targets ask ("from 1 s after onset").  Units: rad, rad/s, rad/s^2, s.
"""

from __future__ import annotations

import math

import numpy as np

from fault_injector.faults import LOSS_OF_EFFECTIVENESS, NONE, TORQUE_BIAS

#: Fault shapes acting on an actuator's torque: isolation is judged against the actuators.
TORQUE_SHAPES = (TORQUE_BIAS, LOSS_OF_EFFECTIVENESS)


def rms(x, mask=None, axis=0):
    """Root mean square sqrt(mean(x²)) of ``x`` over ``axis``: 0 per column (per joint of an
    N x n series), None over every value; of the rows where ``mask`` (None: all rows).

    nan (no warning) where nothing is left to average.  The one RMS of the analysis, the
    campaign and the benchmarks, so that their figures agree to the last bit."""
    x = np.asarray(x, dtype=float)
    if mask is not None:
        x = x[mask]
    if x.size == 0 or (axis is not None and x.shape[axis] == 0):
        shape = () if axis is None else x.shape[:axis] + x.shape[axis + 1 :]
        return np.full(shape, math.nan)[()]
    return np.sqrt(np.mean(x * x, axis=axis))


def _rms(x, mask):
    """Per column (joint) RMS of the rows of ``x`` (N, n) where ``mask``, as floats (nan if
    none)."""
    return [float(v) for v in rms(x, mask)]


def _max(x, mask):
    x = np.abs(np.asarray(x)[mask])
    return [float(v) for v in x.max(axis=0)] if len(x) else [math.nan] * x.shape[1]


def check_joints(name: str, joints, n: int) -> None:
    """ValueError naming ``name`` unless every 1-based joint index in ``joints`` is in 1..n."""
    bad = [j for j in joints or () if not 1 <= int(j) <= n]
    if bad:
        raise ValueError(
            f"{name}: joint {bad[0]} is not a joint of this arm "
            f"(joints 1..{n}, got {list(joints)})"
        )


def _check_length(name: str, x, n: int) -> None:
    if x is not None and len(x) != n:
        raise ValueError(f"{name}: {len(x)} values for an arm of {n} joints")


def fault_onset(t, fault) -> float:
    """First t where the true fault is non-zero (s), nan if never."""
    idx = np.flatnonzero(np.abs(np.asarray(fault)).max(axis=1) > 0.0)
    return float(np.asarray(t)[idx[0]]) if len(idx) else math.nan


def learning_windows(t, learning, onset: float, settle: float = 1.0):
    """((a, b) of the learning window's second half or None, (a, b) of the frozen window) (s).

    ``learning`` (N,) bool is True at t_k when eq. 10-11 run over [t_k, t_{k+1}].
    Both windows end at the fault onset at the latest.
    """
    t = np.asarray(t, dtype=float)
    tf = onset if math.isfinite(onset) else math.inf
    lrn = np.flatnonzero(np.asarray(learning, dtype=bool)) if learning is not None else []
    dt = float(t[1] - t[0]) if len(t) > 1 else 0.0
    if len(lrn) == 0:
        return None, (settle, min(tf, float(t[-1]) + dt if len(t) else settle))
    t_a, t_b = float(t[lrn[0]]), float(t[lrn[-1]]) + dt
    learn = (t_a + 0.5 * (t_b - t_a), min(t_b, tf))
    frozen = (max(t_b, settle), min(tf, float(t[-1]) + dt))
    return (learn if learn[1] > learn[0] else None), frozen


def fault_class(shape) -> str | None:
    """The class of a ``fault.shape``: "torque", "acceleration", or None (no fault, or the
    shape not known)."""
    if shape is None or shape == NONE:
        return None
    return "torque" if shape in TORQUE_SHAPES else "acceleration"


def _times(x):
    """Per joint a time (s) or None (none, nan); None for the whole if ``x`` is None."""
    if x is None:
        return None
    return [float(v) if v is not None and math.isfinite(v) else None for v in x]


def _after(times, onset):
    """Per joint ``time - onset`` (s) or None."""
    return [x - onset if (x is not None and math.isfinite(onset)) else None for x in (times or ())]


def _joined(values) -> str:
    return ", ".join(str(v) for v in values)


def faulty_actuators(joints, magnitude=None) -> list:
    """The actuators a torque fault acts on: ``fault.joints`` (1-based) whose
    ``fault.magnitude`` is non-zero (all of them if the magnitudes are not given)."""
    out = sorted({int(j) for j in joints or ()})
    if magnitude is not None:
        out = [j for j in out if j <= len(magnitude) and float(magnitude[j - 1]) != 0.0]
    return out


def isolation(out: dict, shape, faulty_run: bool) -> None:
    """Add the isolation verdict of the module docstring to ``out`` (see :func:`compute`)."""
    cls = fault_class(shape)
    actuator_view = "flagged_actuators" in out
    if not faulty_run:
        # No fault in the run: the truth is the empty set, on the joint view (and on the
        # actuator view too, when there is one: any flag is a false alarm).
        truth, kind = [], "joints"
        view = "joint and actuator" if actuator_view else "joint"
        flagged = sorted(set(out["flagged_joints"]) | set(out.get("flagged_actuators", [])))
        false = sorted(set(out["false_alarm_joints"]) | set(out.get("false_alarm_actuators", [])))
        note = "no fault active in the run: every flag is wrong"
    elif cls == "torque":
        truth, kind = out["faulty_actuators"], "actuators"
        if actuator_view:
            view = "actuator"
            flagged, false = out["flagged_actuators"], out["false_alarm_actuators"]
            note = f"torque fault ({shape}) on actuator(s) {_joined(truth)}: actuator flags judged"
        else:
            view = "joint"
            flagged, false = out["flagged_joints"], out["false_alarm_joints"]
            note = (
                f"torque fault ({shape}) on actuator(s) {_joined(truth)}: joint flags judged "
                "(the method gives no actuator flags)"
            )
    elif cls == "acceleration":
        truth, view, kind = out["faulty_joints"], "joint", "joints"
        flagged, false = out["flagged_joints"], out["false_alarm_joints"]
        note = f"acceleration fault ({shape}) on joint(s) {_joined(truth)}: joint flags judged"
    else:
        out.update(
            isolation_view=None,
            isolation_truth=None,
            isolation_flagged=None,
            isolation_false_alarms=None,
            isolation_correct=None,
            isolation_note="not judged: the fault class is not known",
        )
        return
    out.update(
        isolation_view=view,
        isolation_truth={"kind": kind, "set": list(truth)},
        isolation_flagged=list(flagged),
        isolation_false_alarms=list(false),
        isolation_correct=list(flagged) == list(truth) and not false,
        isolation_note=note,
    )


def _ratio(a, b):
    return [
        x / y if (y and math.isfinite(x) and math.isfinite(y)) else None
        for x, y in zip(a, b, strict=False)
    ]


def compute(
    t,
    q,
    q_ref,
    qd=None,
    x2_hat=None,
    delta=None,
    delta_hat=None,
    fault=None,
    fault_hat=None,
    status=None,
    detection_time=None,
    onset=None,
    settle: float = 1.0,
    learning=None,
    flag_time=None,
    fault_shape=None,
    fault_joints=None,
    actuator_flag_time=None,
    actuator_onset=None,
    fault_magnitude=None,
) -> dict:
    """The metrics of the module docstring as a dict of per-joint lists (JSON-ready).

    Arrays are (N, n) for an arm of n joints (n from ``q``) except ``t`` (N,) and the
    per-joint times (n,; ValueError for another length): ``detection_time`` the onset
    estimate, ``flag_time`` the flag time (None: not recorded), both s or nan.
    ``fault_shape`` (``fault.shape``), ``fault_joints`` (``fault.joints``, 1-based) and
    ``fault_magnitude`` (``fault.magnitude``, optional) say what the true fault is, for
    isolation (ValueError for a joint beyond n).  ``actuator_flag_time`` and
    ``actuator_onset`` (n,) are the method's actuator-space flag times and onset
    estimates, None if it has no actuator view.  Missing inputs (None) leave their
    metrics out.  ``onset`` defaults to the first non-zero ``fault`` sample; without a
    fault, the whole run after ``settle`` is "pre".
    """
    t = np.asarray(t, dtype=float)
    e = np.asarray(q_ref, dtype=float) - np.asarray(q, dtype=float)
    n = e.shape[1]
    check_joints("fault_joints", fault_joints, n)
    for name, x in (
        ("detection_time", detection_time),
        ("flag_time", flag_time),
        ("actuator_flag_time", actuator_flag_time),
        ("actuator_onset", actuator_onset),
    ):
        _check_length(name, x, n)
    if onset is None:
        onset = fault_onset(t, fault) if fault is not None else math.nan
    t_end = t[-1] if len(t) else 0.0
    tf = onset if math.isfinite(onset) else math.inf
    pre = (t >= settle) & (t < tf)
    post = t >= tf + settle
    during = t >= tf
    out = {
        "onset_s": onset if math.isfinite(onset) else None,
        "duration_s": float(t_end),
        "settle_s": settle,
        "rms_error_pre": _rms(e, pre),
        "rms_error_post": _rms(e, post),
        "max_error": _max(e, t >= 0.0),
        "max_error_post": _max(e, during),
    }
    if qd is not None and x2_hat is not None:
        out["rms_velocity_error"] = _rms(np.asarray(x2_hat) - np.asarray(qd), t >= settle)
    if delta is not None and delta_hat is not None:
        out["rms_uncertainty_error_pre"] = _rms(np.asarray(delta_hat) - np.asarray(delta), pre)
        out["rms_uncertainty_pre"] = _rms(delta, pre)
        err = np.asarray(delta_hat) - np.asarray(delta)
        learn_w, frozen_w = learning_windows(t, learning, onset, settle)
        for name, w in (("learning", learn_w), ("frozen", frozen_w)):
            if w is None or not w[1] > w[0]:
                out[f"nn_window_{name}_s"] = None
                for key in ("rms_uncertainty_error", "rms_uncertainty", "rel_uncertainty_error"):
                    out[f"{key}_{name}"] = [None] * n
                continue
            mask = (t >= w[0]) & (t < w[1])
            out[f"nn_window_{name}_s"] = [float(w[0]), float(w[1])]
            out[f"rms_uncertainty_error_{name}"] = _rms(err, mask)
            out[f"rms_uncertainty_{name}"] = _rms(delta, mask)
            out[f"rel_uncertainty_error_{name}"] = _ratio(
                out[f"rms_uncertainty_error_{name}"], out[f"rms_uncertainty_{name}"]
            )
    if fault is not None and fault_hat is not None:
        fault, fault_hat = np.asarray(fault), np.asarray(fault_hat)
        out["rms_fault_error_post"] = _rms(fault_hat - fault, post)
        out["rms_fault_post"] = _rms(fault, post)
        out["rms_fault_estimate_pre"] = _rms(fault_hat, pre)
        faulty = [
            bool(np.abs(fault[during, i]).max() > 0.0) if during.any() else False for i in range(n)
        ]
        out["fault_class"] = fault_class(fault_shape)
        # The joints the true fault accelerates: the truth of an acceleration fault only.
        out["faulty_joints"] = [i + 1 for i in range(n) if faulty[i]]
        if out["fault_class"] == "torque":
            out["faulty_actuators"] = faulty_actuators(fault_joints, fault_magnitude)
    if status is not None:
        status = np.asarray(status)
        flagged = [bool(status[:, i].max() > 0) for i in range(n)]
        out["flagged_joints"] = [i + 1 for i in range(n) if flagged[i]]
        out["false_alarm_joints"] = [i + 1 for i in range(n) if (status[~during, i] > 0).any()]
        if detection_time is not None:
            out["onset_estimate"] = _times(np.asarray(detection_time, dtype=float))
            out["onset_error"] = _after(out["onset_estimate"], onset)
        out["flag_time_recorded"] = flag_time is not None
        out["flag_time"] = _times(flag_time)
        out["flag_delay"] = _after(out["flag_time"], onset) if flag_time is not None else None
        if actuator_flag_time is not None:
            a_flag = _times(actuator_flag_time)
            out["flagged_actuators"] = [i + 1 for i in range(n) if a_flag[i] is not None]
            out["false_alarm_actuators"] = [
                i + 1 for i in range(n) if a_flag[i] is not None and a_flag[i] < tf - 1e-9
            ]
            out["actuator_flag_time"] = a_flag
            out["actuator_flag_delay"] = _after(a_flag, onset)
            if actuator_onset is not None:
                out["actuator_onset_estimate"] = _times(actuator_onset)
                out["actuator_onset_error"] = _after(out["actuator_onset_estimate"], onset)
        if "faulty_joints" in out:
            isolation(out, fault_shape, bool(out["faulty_joints"]))
    return out


def of_series(
    s, settle: float = 1.0, fault_shape=None, fault_joints=None, fault_magnitude=None
) -> dict:
    """:func:`compute` on a :class:`ftc_analysis.headless.Series` (or anything with its fields).

    From ``s.info`` (when there): ``flag_time`` (a headless run's diagnoser, a bag's
    ``/ftc_observers/fault_flag_time``; absent = not recorded), ``actuator_flag_time`` and
    ``actuator_onset`` (the actuator view, absent = none), and ``fault_shape``,
    ``fault_joints`` and ``fault_magnitude`` (a bag's ``/fault_injector/state``), which the
    arguments override.
    """
    info = getattr(s, "info", None) or {}
    return compute(
        s.t,
        s.q,
        s.q_ref,
        s.qd,
        s.x2_hat,
        s.delta,
        s.delta_hat,
        s.fault,
        s.fault_hat,
        s.status,
        s.detection_time,
        s.fault_onset,
        settle,
        learning=getattr(s, "learning", None),
        flag_time=info.get("flag_time"),
        fault_shape=fault_shape if fault_shape is not None else info.get("fault_shape"),
        fault_joints=fault_joints if fault_joints is not None else info.get("fault_joints"),
        actuator_flag_time=info.get("actuator_flag_time"),
        actuator_onset=info.get("actuator_onset"),
        fault_magnitude=(
            fault_magnitude if fault_magnitude is not None else info.get("fault_magnitude")
        ),
    )


def targets(by_mode: dict) -> list:
    """The issue's targets on joints 2 and 3 as rows (name, joint, value, limit, passed).

    1. ``ftc`` RMS error with the fault active <= 10 % of ``ctc_nn``'s (ratio <= 0.1);
    2. ``ftc`` RMS error with the fault active <= 2 x its own pre-fault RMS error.
    """
    rows = []
    ftc, nn = by_mode.get("ftc"), by_mode.get("ctc_nn")
    if ftc is None:
        return rows
    for j in (1, 2):
        if j >= len(ftc["rms_error_post"]):  # an arm without the paper's joints 2 and 3
            break
        if nn is not None:
            r = ftc["rms_error_post"][j] / nn["rms_error_post"][j]
            rows.append(("ftc post / ctc_nn post", j + 1, r, 0.10, r <= 0.10))
        r = ftc["rms_error_post"][j] / ftc["rms_error_pre"][j]
        rows.append(("ftc post / ftc pre", j + 1, r, 2.0, r <= 2.0))
    return rows
