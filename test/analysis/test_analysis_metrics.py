"""Diagnosis metrics of ftc_analysis on hand-made series with known answers: the onset
estimate and the flag delay named apart, and isolation judged against the right truth
(faulty actuators for torque faults, on the actuator flags when the method has them; faulty
joints for acceleration faults)."""

import math
import warnings
from types import SimpleNamespace

import numpy as np
import pytest

from ftc_analysis import bag_series, metrics, report
from ftc_ros import topics

H, ONSET, END = 1e-3, 1.0, 1.5
NAN = math.nan


def series(fault_on, flag_ticks):
    """t, q, fault and status of a run: the fault acceleration ``fault_on`` (3,) from ONSET
    on, joint i flagged from ONSET + flag_ticks[i] ticks (None: never)."""
    t = np.arange(int(round(END / H)) + 1) * H
    q = np.zeros((len(t), 3))
    fault = np.where((t >= ONSET)[:, None], np.asarray(fault_on, dtype=float), 0.0)
    status = np.zeros((len(t), 3), dtype=int)
    for i, k in enumerate(flag_ticks):
        if k is not None:
            status[t >= ONSET + k * H - 1e-12, i] = 1
    return t, q, fault, status


#: A torque bias on actuator 2 couples through M(q)⁻¹: it accelerates every joint.
COUPLED = (0.4, 4.5, -1.3)


def torque_run(shape, joint_flags, actuator_flags, magnitude=(0.0, 20.0, 0.0)):
    t, q, fault, status = series(COUPLED, joint_flags)
    onsets = [ONSET + (k - 4) * H if k is not None else NAN for k in joint_flags]
    flags = [ONSET + k * H if k is not None else NAN for k in joint_flags]
    a_flag = None
    if actuator_flags is not None:
        a_flag = [ONSET + k * H if k is not None else NAN for k in actuator_flags]
    return metrics.compute(
        t,
        q,
        q,
        fault=fault,
        fault_hat=fault,
        status=status,
        detection_time=onsets,
        flag_time=flags,
        fault_shape=shape,
        fault_joints=[2],
        fault_magnitude=list(magnitude),
        actuator_flag_time=a_flag,
        actuator_onset=None if a_flag is None else [x - 3 * H for x in a_flag],
    )


def test_a_torque_bias_isolated_to_its_actuator_is_correct():
    # The actuator view flags actuator 2 alone; the joint view flags joints 2 and 3.
    m = torque_run("torque_bias", (None, 5, 7), (None, 3, None))
    assert m["fault_class"] == "torque" and m["faulty_actuators"] == [2]
    assert m["faulty_joints"] == [1, 2, 3]  # the joints it accelerates: not the truth
    assert m["isolation_view"] == "actuator"
    assert m["isolation_truth"] == {"kind": "actuators", "set": [2]}
    assert m["isolation_flagged"] == [2] and m["isolation_false_alarms"] == []
    assert m["isolation_correct"] is True
    assert m["actuator_flag_delay"] == [None, pytest.approx(3 * H), None]
    assert m["actuator_onset_error"] == [None, pytest.approx(0.0, abs=1e-12), None]
    text = report.isolation_text(m)
    assert text == "actuator flags [2], faulty actuators [2], false alarms []: correct"


def test_a_torque_fault_flagging_more_actuators_or_judged_on_joints_is_wrong():
    # Actuators 1 and 2 flagged: wrong, on the actuator view.
    m = torque_run("torque_bias", (None, 5, 7), (9, 3, None))
    assert m["isolation_view"] == "actuator" and m["isolation_flagged"] == [1, 2]
    assert m["isolation_correct"] is False
    assert report.isolation_text(m).endswith(": WRONG")
    # A loss of effectiveness on actuator 2 whose joint view flags joints 1, 2, 3 (the
    # joints it accelerates): wrong, and the method's view (joint flags) is named.
    m = torque_run("loss_of_effectiveness", (6, 5, 7), None, magnitude=(0.0, 0.3, 0.0))
    assert m["isolation_view"] == "joint" and m["isolation_flagged"] == [1, 2, 3]
    assert m["isolation_truth"] == {"kind": "actuators", "set": [2]}
    assert m["isolation_correct"] is False
    assert "joint flags judged (the method gives no actuator flags)" in m["isolation_note"]
    # An actuator flag before the onset is a false alarm, even on the right actuator.
    m = torque_run("torque_bias", (None, 5, 7), (None, -100, None))
    assert m["isolation_false_alarms"] == [2] and m["isolation_correct"] is False


def test_an_acceleration_fault_is_judged_on_the_joint_flags():
    t, q, fault, status = series((0.0, 6.0, 4.0), (None, 5, 7))
    common = dict(fault=fault, fault_hat=fault, status=status, fault_shape="paper")
    onsets = [NAN, ONSET + H, ONSET + 3 * H]
    flags = [NAN, ONSET + 5 * H, ONSET + 7 * H]
    # robust's actuator flags (an acceleration fault is a torque M e_j φ_j on several
    # actuators) are not the truth's view: the joint flags are judged.
    m = metrics.compute(
        t,
        q,
        q,
        detection_time=onsets,
        flag_time=flags,
        fault_joints=[2, 3],
        actuator_flag_time=[ONSET + 0.3, ONSET + 2 * H, ONSET + 4 * H],
        **common,
    )
    assert m["fault_class"] == "acceleration" and m["faulty_joints"] == [2, 3]
    assert m["isolation_view"] == "joint" and m["isolation_flagged"] == [2, 3]
    assert m["isolation_truth"] == {"kind": "joints", "set": [2, 3]}
    assert m["isolation_correct"] is True
    # onset estimate and flag delay, named apart
    assert m["onset_error"] == [None, pytest.approx(H), pytest.approx(3 * H)]
    assert m["flag_delay"] == [None, pytest.approx(5 * H), pytest.approx(7 * H)]
    assert m["flag_time_recorded"] is True
    # joint 1 flagged too: wrong
    t, q, fault, status = series((0.0, 6.0, 4.0), (8, 5, 7))
    m = metrics.compute(t, q, q, fault=fault, fault_hat=fault, status=status, fault_shape="paper")
    assert m["isolation_flagged"] == [1, 2, 3] and m["isolation_correct"] is False


def test_flag_times_not_recorded_are_said_so_and_unknown_class_is_not_judged():
    t, q, fault, status = series((0.0, 6.0, 0.0), (None, 5, None))
    m = metrics.compute(
        t, q, q, fault=fault, fault_hat=fault, status=status, detection_time=[NAN, 1.001, NAN]
    )
    assert m["flag_time_recorded"] is False and m["flag_time"] is None and m["flag_delay"] is None
    assert m["onset_error"] == [None, pytest.approx(H), None]
    assert m["isolation_correct"] is None and "not known" in m["isolation_note"]
    table = report.results_table({"ftc": m}, None)
    assert "| onset estimate after T_f (s) | – / 0.001 / – |" in table
    assert "| flag delay after T_f (s) | not recorded |" in table
    assert "detection delay" not in table
    assert "not judged: the fault class is not known" in table
    # a fault-free run needs no class: any flag is wrong
    t, q, fault, status = series((0.0, 0.0, 0.0), (None, None, None))
    m = metrics.compute(t, q, q, fault=fault, fault_hat=fault, status=status)
    assert m["isolation_correct"] is True and m["isolation_truth"]["set"] == []


def test_of_series_reads_flag_times_actuator_view_and_fault_from_info():
    t, q, fault, status = series(COUPLED, (None, 5, 7))
    info = {
        "flag_time": [NAN, ONSET + 5 * H, ONSET + 7 * H],
        "actuator_flag_time": [NAN, ONSET + 3 * H, NAN],
        "actuator_onset": [NAN, ONSET, NAN],
        "fault_shape": "torque_bias",
        "fault_joints": [2],
        "fault_magnitude": [0.0, 20.0, 0.0],
    }
    s = SimpleNamespace(
        t=t,
        q=q,
        q_ref=q,
        qd=None,
        x2_hat=None,
        delta=None,
        delta_hat=None,
        fault=fault,
        fault_hat=fault,
        status=status,
        detection_time=np.array([NAN, ONSET + H, ONSET + 3 * H]),
        fault_onset=ONSET,
        info=info,
    )
    m = metrics.of_series(s)
    assert m["isolation_view"] == "actuator" and m["isolation_correct"] is True
    assert m["flag_delay"][1] == pytest.approx(5 * H)
    # without the actuator view (the paper method, or headless series): the joint flags
    s.info = {k: v for k, v in info.items() if not k.startswith("actuator")}
    m = metrics.of_series(s)
    assert m["isolation_view"] == "joint" and m["isolation_correct"] is False
    table = report.results_table({"ftc": m}, None)
    assert "| isolation | joint flags [2, 3], faulty actuators [2], false alarms []: WRONG |" in (
        table
    )


def _kv(**values):
    return [SimpleNamespace(key=k, value=v) for k, v in values.items()]


def _received(ns, msg):
    return bag_series.Received(ns, ns, msg)


def test_bag_readers_of_the_flag_times_actuator_view_and_injected_fault():
    flag = [
        _received(1, SimpleNamespace(data=[NAN, NAN, NAN])),
        _received(3, SimpleNamespace(data=[NAN, 10.005, 10.007])),
        _received(2, SimpleNamespace(data=[NAN, 10.005, NAN])),
    ]
    last = bag_series.last_array(flag)
    assert math.isnan(last[0]) and last[1:] == [10.005, 10.007]
    assert bag_series.last_array([]) is None  # a bag without the topic: not recorded

    def diag(ns, detected):
        stamp = SimpleNamespace(sec=0, nanosec=ns)
        statuses = [
            SimpleNamespace(
                name=f"ftc_observers: actuator_{i} fault",
                values=_kv(onset_s="nan" if d == "nan" else "0.200000", detected_at_s=d),
            )
            for i, d in zip((1, 2, 3), detected, strict=True)
        ]
        return (ns, SimpleNamespace(header=SimpleNamespace(stamp=stamp), status=statuses))

    a_flag, a_onset = bag_series.actuator_view(
        [diag(5, ("nan", "0.203000", "nan")), diag(2, ("nan", "nan", "nan"))]
    )
    assert math.isnan(a_flag[0]) and a_flag[1] == 0.203 and a_onset[1] == 0.2
    assert bag_series.actuator_view([]) == (None, None)  # the paper method: no actuator view

    state = [
        _received(1, SimpleNamespace(values=_kv(state="idle"))),
        _received(
            2,
            SimpleNamespace(
                values=_kv(
                    state="armed", shape="torque_bias", joints="[2]", magnitude="[0.0, 20.0, 0.0]"
                )
            ),
        ),
    ]
    assert bag_series.injected_fault(state) == {
        "shape": "torque_bias",
        "joints": [2],
        "magnitude": [0.0, 20.0, 0.0],
    }
    assert bag_series.injected_fault([]) == {}
    assert topics.FAULT_FLAG_TIME != topics.FAULT_ONSET  # named apart


def test_the_one_rms_per_joint_over_a_mask_or_over_every_value():
    x = np.array([[3.0, -1.0], [4.0, 1.0], [np.nan, 2.0]])
    rows = np.array([True, True, False])
    assert metrics.rms(x, rows).tolist() == [math.sqrt(12.5), 1.0]
    assert metrics.rms(x[:2], axis=None) == math.sqrt(27.0 / 4.0)
    assert np.isnan(metrics.rms(x)[0]) and metrics.rms(x)[1] == math.sqrt(2.0)
    # nothing to average: nan in the shape of the result, no warning
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        none = metrics.rms(x, np.zeros(3, dtype=bool))
        assert none.shape == (2,) and np.isnan(none).all()
        assert np.isnan(metrics.rms([], axis=None))
