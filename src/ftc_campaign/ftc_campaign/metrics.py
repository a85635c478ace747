"""Scoring of one run and of a set, in the conventions of fault-diagnosis benchmarks.

Per run and method (pure functions of the series, no simulation here):

* **alarm**: joint i is flagged when its statistic exceeds its threshold on ``persistence``
  consecutive ticks; the flag latches.  The *flag time* is the tick the alarm is raised
  (the end of the persistent run); the *onset estimate* is its first tick.  Both are
  reported, named apart: ``flag_delay_s`` = flag time − true onset, ``onset_error_s`` =
  onset estimate − true onset.
* **false alarm**: a joint flagged while no fault is present (a fault-free run, or before
  the onset of a faulty one), counted once per joint (the flag latches).  The time at
  risk (``monitored_fault_free_s``) is the time from the diagnosis being armed to the end of
  the run (fault-free) or to the onset (faulty).
* **detection**: a faulty run with at least one joint flagged at or after the onset.
* **isolation**: the set of joints flagged by the end of the run against the true set —
  the faulty actuators for torque faults (torque_bias, loss_of_effectiveness), the faulty
  joints for acceleration faults; empty for a fault-free run.  Correct iff equal.  The
  confusion matrix counts runs with at most one true faulty joint/actuator over
  {none, 1, ..., n} and predicted {none, 1, ..., n, multiple} for an arm of n joints
  ({none, 1, 2, 3} and {none, 1, 2, 3, multiple} on the PUMA preset).
* **persistent peak**: max over t of min over ``persistence`` consecutive ticks of
  statistic/threshold — the largest threshold scale at which the method would still alarm.
  From it the false-alarm against threshold curve is drawn without rerunning anything.
"""

from __future__ import annotations

import math

import numpy as np

from ftc_analysis import metrics as analysis_metrics

NAN = float("nan")


def confusion_axes(n: int) -> tuple[tuple, tuple]:
    """(true, predicted) labels of the confusion matrix of an n-joint arm."""
    true = ("none", *(str(i) for i in range(1, n + 1)))
    return true, (*true, "multiple")


#: The confusion matrix's labels on the PUMA preset (3 joints).
CONFUSION_TRUE, CONFUSION_PRED = confusion_axes(3)


def persistent_runs(ratio: np.ndarray, persistence: int) -> np.ndarray:
    """Per sample, min of ``ratio`` over the window of ``persistence`` samples ending there
    (N x n; the first persistence-1 rows are -inf)."""
    ratio = np.asarray(ratio, dtype=float)
    n = ratio.shape[0]
    out = np.full(ratio.shape, -np.inf)
    if n < persistence:
        return out
    w = np.lib.stride_tricks.sliding_window_view(ratio, persistence, axis=0)
    out[persistence - 1 :] = w.min(axis=-1)
    return out


def first_alarm(t, stat, thresholds, persistence: int, start_time: float):
    """Flag and onset-estimate times (s, nan = none) per joint of a latched threshold rule:
    |stat_i| > thresholds_i on ``persistence`` consecutive ticks at t >= start_time."""
    t = np.asarray(t, dtype=float)
    a = np.abs(np.asarray(stat, dtype=float))
    n = a.shape[1]
    flag, onset = [NAN] * n, [NAN] * n
    live = t >= start_time - 1e-9
    for i in range(n):
        above = (a[:, i] > thresholds[i]) & live
        run = 0
        for k in np.flatnonzero(above):
            run = run + 1 if run and above[k - 1] else 1
            if run >= persistence:
                flag[i], onset[i] = float(t[k]), float(t[k - persistence + 1])
                break
    return flag, onset


def first_alarm_fast(t, stat, thresholds, persistence: int, start_time: float):
    """:func:`first_alarm` vectorised (same results; the campaign uses this one)."""
    t = np.asarray(t, dtype=float)
    a = np.abs(np.asarray(stat, dtype=float))
    live = (t >= start_time - 1e-9)[:, None]
    above = (a > np.asarray(thresholds, dtype=float)[None, :]) & live
    m = persistent_runs(above.astype(float), persistence) > 0.5
    n = a.shape[1]
    flag, onset = [NAN] * n, [NAN] * n
    for i in range(n):
        idx = np.flatnonzero(m[:, i])
        if idx.size:
            k = int(idx[0])
            flag[i], onset[i] = float(t[k]), float(t[k - persistence + 1])
    return flag, onset


def peaks(t, stat, thresholds, persistence, start_time, onset):
    """Persistent peak of |stat|/threshold per joint before the onset (from start_time) and
    from the onset on (nan where the window is empty)."""
    t = np.asarray(t, dtype=float)
    thr = np.asarray(thresholds, dtype=float)
    ratio = np.abs(np.asarray(stat, dtype=float)) / np.where(np.isfinite(thr), thr, np.inf)
    pr = persistent_runs(ratio, persistence)
    # A window ending at tick k started persistence-1 ticks earlier: it must lie inside.
    start_k = t - (persistence - 1) * (t[1] - t[0] if len(t) > 1 else 0.0)
    on = onset if math.isfinite(onset) else math.inf
    pre_mask = (start_k >= start_time - 1e-9) & (t < on - 1e-9)
    post_mask = start_k >= on - 1e-9
    out = []
    for mask in (pre_mask, post_mask):
        if mask.any():
            out.append([float(x) for x in pr[mask].max(axis=0)])
        else:
            out.append([NAN] * pr.shape[1])
    return out[0], out[1]


def true_joints(spec) -> tuple:
    """The joints/actuators a correct isolation names (empty for a fault-free run)."""
    return tuple(spec.joints) if spec.fault_class != "none" else ()


def score_alarms(
    flag_time, onset_estimate, onset: float, truth: tuple, armed_time, t_end, isolated=None
):
    """Detection, delays, false alarms and isolation from per-joint alarm times (one per
    joint of the arm, n = ``len(flag_time)``).

    ``isolated``: the alarm times of the view judged for isolation when it is not the one
    detection uses (a method with a joint and an actuator view detects on either, and
    isolates a torque fault in actuator space); default ``flag_time``.
    """
    on = onset if math.isfinite(onset) else math.inf
    iso = flag_time if isolated is None else isolated
    n = len(flag_time)
    if len(iso) != n:
        raise ValueError(f"isolated: {len(iso)} alarm times for an arm of {n} joints")
    flagged = [i + 1 for i in range(n) if math.isfinite(iso[i])]
    early = [i + 1 for i in range(n) if math.isfinite(flag_time[i]) and flag_time[i] < on - 1e-9]
    late = [i for i in range(n) if math.isfinite(flag_time[i]) and flag_time[i] >= on - 1e-9]
    detected = bool(truth) and bool(late)
    delay = min(flag_time[i] for i in late) - onset if detected else NAN
    onset_err = min(onset_estimate[i] for i in late) - onset if detected else NAN
    at_risk = max(0.0, min(on, t_end) - armed_time) if math.isfinite(armed_time) else 0.0
    return {
        "detected": detected,
        "flag_delay_s": delay,
        "onset_error_s": onset_err,
        "false_alarms": len(early),
        "monitored_fault_free_s": at_risk,
        "flagged": " ".join(str(j) for j in flagged),
        "isolation_correct": tuple(flagged) == tuple(truth),
    }


def confusion_labels(truth: tuple, flagged: str):
    """(true, predicted) labels of the confusion matrix, or None for multi-joint truths."""
    if len(truth) > 1:
        return None
    t = "none" if not truth else str(truth[0])
    f = flagged.split()
    p = "none" if not f else (f[0] if len(f) == 1 else "multiple")
    return t, p


def rms(x) -> float:
    """The RMS of every value of ``x`` (``ftc_analysis.metrics.rms``), nan if none."""
    return float(analysis_metrics.rms(x, axis=None))


def quantiles(x) -> dict:
    """p50, p95 and max of the finite values of x (nan if none)."""
    x = np.asarray([v for v in x if v is not None and math.isfinite(v)], dtype=float)
    if not x.size:
        return {"p50": NAN, "p95": NAN, "max": NAN, "n": 0}
    return {
        "p50": float(np.percentile(x, 50)),
        "p95": float(np.percentile(x, 95)),
        "max": float(x.max()),
        "n": int(x.size),
    }


def poisson_upper(k: int, confidence: float = 0.95) -> float:
    """One-sided upper confidence bound on a Poisson mean after observing k events
    (k = 0: -ln(1 - confidence), the 'rule of three' at 95 %)."""

    def cdf(lam):
        term = total = math.exp(-lam)
        for i in range(1, k + 1):
            term *= lam / i
            total += term
        return total

    lo, hi = 0.0, 10.0 + 10.0 * k
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if cdf(mid) > 1.0 - confidence:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)
