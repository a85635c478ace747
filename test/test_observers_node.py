"""The observer node over real topics: lockstep matching, outputs once per tick, stamps."""

import math

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from ftc_common.timebase import seconds
from ftc_observers.observer_node import ObserverNode
from ftc_observers.pipeline import ObserverParams, ObserverPipeline
from ftc_ros import messages, topics
from puma560_model.akb_model import JOINT_NAMES

from rosutil import Collector, spin_until

TICK_NS = 1_000_000


def _js(ns, field, values):
    msg = JointState(name=list(JOINT_NAMES))
    msg.header.stamp = messages.stamp(ns)
    setattr(msg, field, list(values))
    return msg


def test_node_publishes_every_output_once_per_tick(ros_context, executor, tmp_path):
    obs = ObserverNode(
        context=ros_context,
        parameter_overrides=[Parameter("save_weights_file", value=str(tmp_path / "w.npz"))],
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
    spin_until(
        executor,
        lambda: (
            pub_meas.get_subscription_count() >= 1
            and pub_tau.get_subscription_count() >= 1
            and obs.pub_vel.get_subscription_count() >= 1
            and obs.pub_fault.get_subscription_count() >= 1
            and obs.pub_unc.get_subscription_count() >= 1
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
            lambda: len(vel) == k + 1 and len(unc) == k + 1 and len(fault) == k + 1,
            what=f"outputs of tick {k}",
        )
        if k == 5:  # a duplicate measurement is ignored
            pub_meas.publish(_js(k * TICK_NS, "position", y))

    spin_until(
        executor,
        lambda: obs.ignored >= 1 and len(diag) >= 1 and len(status) >= 1,
        what="duplicate ignored, diagnostics",
    )
    assert [messages.stamp_ns(m.header.stamp) for m in vel.msgs] == [k * TICK_NS for k in range(n)]
    assert len(vel) == len(unc) == len(fault) == n
    first = vel.msgs[0]
    assert list(first.position) == [0.0, 0.0, 0.5] and list(first.velocity) == [0.0] * 3
    assert all(
        len(m.data) == 3 and all(math.isfinite(x) for x in m.data) for m in unc.msgs + fault.msgs
    )
    # the node computes exactly what the headless pipeline computes from the same inputs
    pipe = ObserverPipeline(ObserverParams())
    est = pipe.reset((0.0, 0.0, 0.5))
    for k in range(1, n):
        est = pipe.update((0.01 * k, -0.02 * k, 0.5), (1.0, -30.0, 2.0), seconds(k * TICK_NS))
        assert tuple(vel.msgs[k].velocity) == est.x2_hat
        assert tuple(vel.msgs[k].position) == est.x1_hat
        assert tuple(unc.msgs[k].data) == est.delta_hat
        assert tuple(fault.msgs[k].data) == est.fault_hat
    last = [m for m in diag.msgs if any(s.name == "ftc_observers: observer" for s in m.status)]
    names = [s.name for s in last[-1].status]
    assert names == [f"ftc_observers: {j} fault" for j in JOINT_NAMES] + [
        "ftc_observers: observer"
    ]
    assert list(status.last.data) == [0.0, 0.0, 0.0]

    # ~/save_weights writes a file the pipeline can load
    from std_srvs.srv import Trigger

    cli = drv.create_client(Trigger, "/ftc_observers/save_weights")
    spin_until(executor, cli.service_is_ready, what="save_weights service")
    fut = cli.call_async(Trigger.Request())
    spin_until(executor, fut.done, what="save_weights response")
    assert fut.result().success, fut.result().message
    assert (tmp_path / "w.npz").exists()
