"""With the plant node in lockstep: an injected fault changes the true acceleration by it."""

import numpy as np
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from fault_injector.injector_node import FaultInjectorNode
from ftc_ros import messages, topics
from puma560_model import akb_model as akb
from puma_sim.plant import PlantParams, PumaPlant
from puma_sim.plant_node import PlantNode

from rosutil import Collector, spin_until

TAU = (2.0, 25.0, 3.0)  # N*m, constant: within the limits, the arm moves under gravity


def test_injected_fault_is_the_change_of_the_plants_true_acceleration(ros_context, executor):
    ctx = ros_context
    plant = PlantNode(
        context=ctx,
        parameter_overrides=[
            Parameter("rate", value=1000.0),
            Parameter("wait_for_fault", value=True),
            Parameter("autostart", value=False),
            Parameter("start_nodes", value=""),
        ],
    )
    inj = FaultInjectorNode(
        context=ctx,
        parameter_overrides=[
            Parameter("fault.shape", value="torque_bias"),
            Parameter("fault.joints", value=[2, 3]),
            Parameter("fault.magnitude", value=[0.0, 10.0, -4.0]),
            Parameter("fault.profile", value="incipient"),
            Parameter("fault.evolution_rate", value=[1.0, 100.0, 100.0]),
        ],
    )
    test = Node("stand_in_controller", context=ctx)
    for n in (plant, inj, test):
        executor.add_node(n)
    pub = test.create_publisher(JointState, topics.TORQUE, topics.DATA_QOS)

    def answer(msg):  # the controller's place in the tick: tau_k for y_k
        pub.publish(JointState(header=msg.header, name=list(msg.name), effort=list(TAU)))

    test.create_subscription(JointState, topics.JOINT_STATES, answer, topics.DATA_QOS)
    truth = Collector(test, JointState, topics.GROUND_TRUTH)
    faults = Collector(test, Float64MultiArray, topics.FAULT)
    inject = test.create_client(Trigger, "/fault_injector/inject")
    start = test.create_client(Trigger, "/puma_sim/start")
    assert inject.wait_for_service(timeout_sec=10.0) and start.wait_for_service(timeout_sec=10.0)
    # Start once every link of the loop is matched, so step 0 reaches everyone.
    spin_until(
        executor,
        lambda: (
            plant.pub_truth.get_subscription_count() >= 2
            and plant.pub_meas.get_subscription_count() >= 1
            and pub.get_subscription_count() >= 2
            and inj.pub_fault.get_subscription_count() >= 2
        ),
        what="the graph to connect",
    )
    started = start.call_async(Trigger.Request())
    spin_until(executor, started.done, what="plant start")

    spin_until(executor, lambda: len(truth) >= 30, what="30 fault-free steps")
    future = inject.call_async(Trigger.Request())  # while the loop runs
    spin_until(executor, future.done, what="inject answer")
    assert future.result().success, future.result().message
    spin_until(executor, lambda: len(truth) >= 130, what="100 more steps")

    # Step k takes (q_k, qd_k) to step k+1 under tau and fault k (one fault message per step).
    # Replay each step fault-free in a plant core: the difference of the true velocity after it,
    # over the tick, is the fault acceleration the plant received (to the accuracy with which
    # M(q)^-1 b, evaluated at q_k, stays constant over 1 ms).
    n = len(truth) - 1
    stamps = [messages.stamp_ns(m.header.stamp) for m in truth.msgs[: n + 1]]
    assert stamps == [k * 1_000_000 for k in range(n + 1)]
    applied = np.array([m.data for m in faults.msgs[:n]])
    measured = []
    for k in range(n):
        core = PumaPlant(
            PlantParams(q0=tuple(truth.msgs[k].position), qd0=tuple(truth.msgs[k].velocity))
        )
        core.step(TAU)
        measured.append((np.array(truth.msgs[k + 1].velocity) - core.qd) / 1e-3)
    measured = np.array(measured)
    faulty = np.abs(applied).max(axis=1) > 0.0
    assert faulty[:30].sum() == 0 and faulty[-50:].all()  # zeros, then the fault
    # what was applied is eq. 2's beta times M(q_k)^-1 b, evaluated at the true q_k
    t_f = inj.core.onset
    for k in range(n):
        beta = (
            [0.0] + [1.0 - np.exp(-100.0 * max(k * 1e-3 - t_f, 0.0))] * 2
            if k * 1e-3 >= t_f
            else [0.0, 0.0, 0.0]
        )
        bias = np.array(beta) * [0.0, 10.0, -4.0]
        expected = akb.solve_inertia(akb.inertia_terms(truth.msgs[k].position), bias)
        np.testing.assert_allclose(applied[k], expected, rtol=1e-9, atol=1e-12)
    assert np.abs(applied[-1]).max() > 3.0  # grown in: beta(0.07 s) > 0.99
    print(
        "max |measured - applied| =",
        np.abs(measured - applied).max(),
        "rad/s^2; max |applied| =",
        np.abs(applied).max(),
    )
    np.testing.assert_allclose(measured, applied, atol=2e-3 * np.abs(applied).max() + 1e-9)
    assert np.abs(measured[~faulty]).max() < 1e-9  # no fault, no difference
