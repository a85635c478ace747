"""The observer node over real topics: lockstep matching, outputs once per tick, stamps."""

import math

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from ftc_common.timebase import seconds
from ftc_observers.observer_node import ObserverNode
from ftc_observers.pipeline import ObserverParams, ObserverPipeline
from ftc_ros import messages, topics
from puma560_model.akb_model import JOINT_NAMES, inertia_matrix

from rosutil import Collector, spin_until

TICK_NS = 1_000_000
ERROR = DiagnosticStatus.ERROR


def _js(ns, field, values):
    msg = JointState(name=list(JOINT_NAMES))
    msg.header.stamp = messages.stamp(ns)
    setattr(msg, field, list(values))
    return msg


def test_node_publishes_every_output_once_per_tick(ros_context, executor, tmp_path):
    """The paper preset (``method: paper``); the robust default's own outputs below."""
    obs = ObserverNode(
        context=ros_context,
        parameter_overrides=[
            Parameter("save_weights_file", value=str(tmp_path / "w.npz")),
            Parameter("method", value="paper"),
        ],
    )
    drv = Node("observer_test_driver", context=ros_context)
    executor.add_node(obs)
    executor.add_node(drv)
    qos = topics.DATA_QOS
    pub_meas = drv.create_publisher(JointState, topics.JOINT_STATES, qos)
    pub_tau = drv.create_publisher(JointState, topics.TORQUE, qos)
    vel = Collector(drv, JointState, topics.VELOCITY_ESTIMATE)
    unc = Collector(drv, Float64MultiArray, topics.UNCERTAINTY_ESTIMATE)
    fault = Collector(drv, Float64MultiArray, topics.FAULT_ESTIMATE)
    diag = Collector(drv, DiagnosticArray, topics.DIAGNOSTICS)
    status = Collector(drv, Float64MultiArray, topics.FAULT_STATUS, topics.LATCHED_QOS)
    torque_fault = Collector(drv, Float64MultiArray, topics.TORQUE_FAULT_ESTIMATE)
    flag_time = Collector(drv, Float64MultiArray, topics.FAULT_FLAG_TIME, topics.LATCHED_QOS)
    a_status = Collector(drv, Float64MultiArray, topics.ACTUATOR_STATUS, topics.LATCHED_QOS)
    a_onset = Collector(drv, Float64MultiArray, topics.ACTUATOR_ONSET, topics.LATCHED_QOS)
    spin_until(
        executor,
        lambda: (
            pub_meas.get_subscription_count() >= 1
            and pub_tau.get_subscription_count() >= 1
            and obs.pub_vel.get_subscription_count() >= 1
            and obs.pub_fault.get_subscription_count() >= 1
            and obs.pub_unc.get_subscription_count() >= 1
            and obs.pub_torque_fault.get_subscription_count() >= 1
        ),
        what="discovery",
    )

    n = 30
    for k in range(n):
        y = (0.01 * k, -0.02 * k, 0.5)
        if k % 2:  # odd ticks: torque first, then the measurement
            pub_tau.publish(_js((k - 1) * TICK_NS, "effort", (1.0, -30.0, 2.0)))
            pub_meas.publish(_js(k * TICK_NS, "position", y))
        else:  # even ticks: the measurement first; the step waits for the torque
            pub_meas.publish(_js(k * TICK_NS, "position", y))
            if k:
                spin_until(executor, lambda: bool(obs.matcher.pending), what="pending measurement")
                assert len(vel) == k  # not stepped without its torque
                pub_tau.publish(_js((k - 1) * TICK_NS, "effort", (1.0, -30.0, 2.0)))
        spin_until(
            executor,
            lambda: (
                len(vel) == k + 1
                and len(unc) == k + 1
                and len(fault) == k + 1
                and len(torque_fault) == k + 1
            ),
            what=f"outputs of tick {k}",
        )
        if k == 5:  # a duplicate measurement is ignored
            pub_meas.publish(_js(k * TICK_NS, "position", y))

    spin_until(
        executor,
        lambda: (
            obs.ignored >= 1
            and len(diag) >= 1
            and len(status) >= 1
            and len(flag_time) >= 1
            and len(a_status) >= 1
            and len(a_onset) >= 1
        ),
        what="duplicate ignored, diagnostics, latched diagnosis topics",
    )
    assert [messages.stamp_ns(m.header.stamp) for m in vel.msgs] == [k * TICK_NS for k in range(n)]
    assert len(vel) == len(unc) == len(fault) == n
    first = vel.msgs[0]
    assert list(first.position) == [0.0, 0.0, 0.5] and list(first.velocity) == [0.0] * 3
    assert all(
        len(m.data) == 3 and all(math.isfinite(x) for x in m.data) for m in unc.msgs + fault.msgs
    )
    # the node computes exactly what the headless pipeline computes from the same inputs
    pipe = ObserverPipeline(ObserverParams(method="paper"))
    est = pipe.reset((0.0, 0.0, 0.5))
    for k in range(1, n):
        est = pipe.update((0.01 * k, -0.02 * k, 0.5), (1.0, -30.0, 2.0), seconds(k * TICK_NS))
        assert tuple(vel.msgs[k].velocity) == est.x2_hat
        assert tuple(vel.msgs[k].position) == est.x1_hat
        assert tuple(unc.msgs[k].data) == est.delta_hat
        assert tuple(fault.msgs[k].data) == est.fault_hat
        # the paper method's torque-space estimate: M(x̂1) φ̂ (no actuator test of its own)
        assert tuple(torque_fault.msgs[k].data) == est.torque_fault_hat
        m = inertia_matrix(est.x1_hat)
        np.testing.assert_allclose(est.torque_fault_hat, m @ est.fault_hat, rtol=1e-12)
    last = [m for m in diag.msgs if any(s.name == "ftc_observers: observer" for s in m.status)]
    names = [s.name for s in last[-1].status]
    assert names == [f"ftc_observers: {j} fault" for j in JOINT_NAMES] + [
        "ftc_observers: observer"
    ]
    assert list(status.last.data) == [0.0, 0.0, 0.0]
    # no alarm: NaN flag times; no actuator-space test in the paper method: NaN, no status
    assert all(math.isnan(x) for x in flag_time.last.data) and len(flag_time.last.data) == 3
    assert all(math.isnan(x) for x in a_status.last.data + a_onset.last.data)
    assert not any("actuator" in s.name for m in diag.msgs for s in m.status)

    # ~/save_weights writes a file the pipeline can load
    from std_srvs.srv import Trigger

    cli = drv.create_client(Trigger, "/ftc_observers/save_weights")
    spin_until(executor, cli.service_is_ready, what="save_weights service")
    fut = cli.call_async(Trigger.Request())
    spin_until(executor, fut.done, what="save_weights response")
    assert fut.result().success, fut.result().message
    assert (tmp_path / "w.npz").exists()


def _kv(status) -> dict:
    return {kv.key: kv.value for kv in status.values}


def test_robust_node_publishes_the_actuator_view_of_a_torque_fault(ros_context, executor):
    """``method: robust``, a 20 N·m torque bias on actuator 2 at 0.2 s: the actuator topics
    flag actuator 2 alone (the joint view flags joints 2 and 3), with onset and flag time
    named apart, and carry what the pipeline computes from the same inputs."""
    from ftc_analysis import headless

    onset, startup = 0.2, 0.1
    fault = {
        "arm_on_start": True,
        "fault.shape": "torque_bias",
        "fault.joints": [2],
        "fault.magnitude": [0.0, 20.0, 0.0],
        "fault.onset": onset,
    }
    observer = {"method": "robust", "diag_startup_time": startup}
    # The closed loop's measurements and torques, from the cores (headless, same fault).
    run = headless.run_mode(
        "ftc", duration=0.3, overrides={"fault_injector": fault, "ftc_observers": observer}
    )
    obs = ObserverNode(
        context=ros_context,
        parameter_overrides=[Parameter(k, value=v) for k, v in observer.items()],
    )
    drv = Node("observer_test_driver", context=ros_context)
    executor.add_node(obs)
    executor.add_node(drv)
    qos = topics.DATA_QOS
    pub_meas = drv.create_publisher(JointState, topics.JOINT_STATES, qos)
    pub_tau = drv.create_publisher(JointState, topics.TORQUE, qos)
    vel = Collector(drv, JointState, topics.VELOCITY_ESTIMATE)
    torque_fault = Collector(drv, Float64MultiArray, topics.TORQUE_FAULT_ESTIMATE)
    diag = Collector(drv, DiagnosticArray, topics.DIAGNOSTICS)
    latched = {
        name: Collector(drv, Float64MultiArray, name, topics.LATCHED_QOS)
        for name in (
            topics.FAULT_STATUS,
            topics.FAULT_ONSET,
            topics.FAULT_FLAG_TIME,
            topics.ACTUATOR_STATUS,
            topics.ACTUATOR_ONSET,
        )
    }
    spin_until(
        executor,
        lambda: (
            pub_meas.get_subscription_count() >= 1
            and pub_tau.get_subscription_count() >= 1
            and obs.pub_vel.get_subscription_count() >= 1
            and obs.pub_torque_fault.get_subscription_count() >= 1
            and all(p.get_subscription_count() >= 1 for p in obs.latched)
        ),
        what="discovery",
    )

    n = len(run.t)
    for k in range(n):
        if k:
            pub_tau.publish(_js((k - 1) * TICK_NS, "effort", run.tau[k - 1]))
        pub_meas.publish(_js(k * TICK_NS, "position", run.y[k]))
        spin_until(
            executor,
            lambda: len(vel) == k + 1 and len(torque_fault) == k + 1,
            what=f"outputs of tick {k}",
        )
    # The pipeline on the same inputs: what the node must have published.
    pipe = ObserverPipeline(ObserverParams(method="robust", diag_startup_time=startup))
    est = pipe.reset(tuple(run.y[0]))
    expected = [est.torque_fault_hat]
    for k in range(1, n):
        est = pipe.update(tuple(run.y[k]), tuple(run.tau[k - 1]), seconds(k * TICK_NS))
        expected.append(est.torque_fault_hat)
    assert [tuple(m.data) for m in torque_fault.msgs] == [tuple(map(float, e)) for e in expected]
    # Known answer: actuator 2 alone in the actuator view, joints 2 and 3 in the joint view.
    d = pipe.diag
    assert est.actuator_status == (0, 1, 0) and est.status == (0, 1, 1)
    a_on, a_flag = est.actuator_detection_time[1], d.actuator_flag_time[1]
    assert onset - 1e-9 <= a_on < a_flag < onset + 0.02
    assert abs(est.torque_fault_hat[1] - 20.0) < 2.0  # the bias, in N·m

    def last(name):
        return list(latched[name].last.data)

    spin_until(
        executor,
        lambda: all(len(c) and not math.isnan(c.last.data[1]) for c in latched.values()),
        what="the latched diagnosis topics after the flags",
    )
    assert last(topics.ACTUATOR_STATUS) == [0.0, 1.0, 0.0]
    a_onsets = last(topics.ACTUATOR_ONSET)
    assert math.isnan(a_onsets[0]) and math.isnan(a_onsets[2]) and a_onsets[1] == a_on
    assert last(topics.FAULT_STATUS) == [0.0, 1.0, 1.0]
    flags = last(topics.FAULT_FLAG_TIME)
    assert math.isnan(flags[0]) and flags[1:] == list(d.flag_time[1:])
    onsets = last(topics.FAULT_ONSET)
    assert onsets[1:] == list(est.detection_time[1:])
    assert all(o < f for o, f in zip(onsets[1:], flags[1:], strict=True))  # named apart
    # Each latched topic published on change only: the initial value, then the flags.
    assert len(latched[topics.ACTUATOR_STATUS]) == 2
    assert all(math.isnan(x) for x in latched[topics.FAULT_FLAG_TIME].msgs[0].data)

    # /diagnostics: one status per actuator with its flag time, ERROR on actuator 2.
    spin_until(
        executor,
        lambda: any(
            s.name == "ftc_observers: actuator_2 fault" and s.level == ERROR
            for m in diag.msgs
            for s in m.status
        ),
        what="actuator 2's error status",
    )
    # The newest diagnosis array: the node's other reports (refusals, matched subscriptions)
    # come every second of wall time, and on a loaded machine one may come after it.
    final = next(
        m
        for m in reversed(diag.msgs)
        if any(s.name == "ftc_observers: observer" for s in m.status)
    )
    names = [s.name for s in final.status]
    assert names == [f"ftc_observers: {j} fault" for j in JOINT_NAMES] + [
        f"ftc_observers: actuator_{i} fault" for i in (1, 2, 3)
    ] + ["ftc_observers: observer"]
    act = {s.name: s for s in final.status}
    a2 = _kv(act["ftc_observers: actuator_2 fault"])
    assert act["ftc_observers: actuator_2 fault"].level == ERROR
    assert a2["detected_at_s"] == f"{a_flag:.6f}" and a2["onset_s"] == f"{a_on:.6f}"
    assert float(a2["threshold"]) == d.torque_thresholds[1]
    assert act["ftc_observers: actuator_1 fault"].level == DiagnosticStatus.OK
    assert _kv(act["ftc_observers: actuator_1 fault"])["detected_at_s"] == "nan"
