"""fault_injector node (real rclpy, in-process): services, state reports, lockstep publishing."""

import math
from pathlib import Path

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rcl_interfaces.srv import SetParametersAtomically
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from fault_injector.injector import FAULT_PARAMETERS
from fault_injector.injector_node import FaultInjectorNode
from ftc_common.parameters import load_node_parameters
from ftc_ros import messages, topics
from puma560_model.akb_model import JOINT_NAMES

from rosutil import Collector, spin_until

TICK_NS = 1_000_000  # 1 kHz graph
Q, QD, TAU = [0.3, -0.6, 0.9], [0.5, -0.2, 0.1], [5.0, 30.0, -2.0]
CONFIG = Path(__file__).parents[2] / "src/fault_injector/config/injector.yaml"


class Driver:
    """Plays the plant and the controller: publishes ground truth and torque stamped t_k."""

    def __init__(self, ctx, executor, injector):
        self.ex, self.inj = executor, injector
        self.node = Node("injector_driver", context=ctx)
        executor.add_node(self.node)
        self.pub_tau = self.node.create_publisher(JointState, topics.TORQUE, topics.DATA_QOS)
        self.pub_truth = self.node.create_publisher(
            JointState, topics.GROUND_TRUTH, topics.DATA_QOS
        )
        self.faults = Collector(self.node, Float64MultiArray, topics.FAULT)
        self.states = Collector(
            self.node, DiagnosticStatus, topics.FAULT_STATE, topics.LATCHED_QOS
        )
        self.diagnostics = Collector(self.node, DiagnosticArray, topics.DIAGNOSTICS)
        self.set_params = self.node.create_client(
            SetParametersAtomically, "/fault_injector/set_parameters_atomically"
        )
        self.inject_srv = self.node.create_client(Trigger, "/fault_injector/inject")
        self.clear_srv = self.node.create_client(Trigger, "/fault_injector/clear")
        self.k = 0
        spin_until(
            executor,
            lambda: (
                self.pub_tau.get_subscription_count() >= 1
                and self.pub_truth.get_subscription_count() >= 1
                and injector.pub_fault.get_subscription_count() >= 1
                and len(self.states) >= 1
            ),
            what="injector and driver to discover each other",
        )
        for c in (self.set_params, self.inject_srv, self.clear_srv):
            assert c.wait_for_service(timeout_sec=10.0)

    def call(self, client, request):
        future = client.call_async(request)
        spin_until(self.ex, future.done, what=f"answer of {client.srv_name}")
        return future.result()

    def request(self, **fields):
        """Set the whole fault description (defaults + fields) and call ~/inject.

        Returns (success, message) of the parameter service if it refused, else of ~/inject.
        """
        values = {p.name: p.default for p in FAULT_PARAMETERS}
        values.update({"fault." + k: v for k, v in fields.items()})
        req = SetParametersAtomically.Request(
            parameters=[Parameter(k, value=v).to_parameter_msg() for k, v in values.items()]
        )
        result = self.call(self.set_params, req).result
        if not result.successful:
            return False, result.reason
        answer = self.call(self.inject_srv, Trigger.Request())
        return answer.success, answer.message

    def clear(self):
        answer = self.call(self.clear_srv, Trigger.Request())
        return answer.success, answer.message

    def msg(self, ns, field_values, names=JOINT_NAMES):
        m = JointState(name=list(names))
        m.header.stamp = messages.stamp(ns)
        for f, v in field_values.items():
            setattr(m, f, list(v))
        return m

    def step(self, tau=TAU):
        """Publish step k (truth, then torque) and wait for its one fault message."""
        n, ns = len(self.faults), self.k * TICK_NS
        self.pub_truth.publish(self.msg(ns, {"position": Q, "velocity": QD, "effort": [0.0] * 3}))
        self.pub_tau.publish(self.msg(ns, {"effort": tau}))
        spin_until(self.ex, lambda: len(self.faults) > n, what=f"fault of step {self.k}")
        self.k += 1
        return tuple(self.faults.last.data)

    def state(self):
        """The latest latched state as a dict of its key/values."""
        return {kv.key: kv.value for kv in self.states.last.values}


def make(ctx, executor, overrides=()):
    inj = FaultInjectorNode(context=ctx, parameter_overrides=list(overrides))
    executor.add_node(inj)
    return inj, Driver(ctx, executor, inj)


# The table: run in order against one injector that has an active constant fault on joint 2.
# Each row: the fields of the request, expected success, a text its answer must contain
# (the field named by a refusal), the state after it, and the fault of the next tick.
ACTIVE_FAULT = dict(shape="constant", joints=[2], magnitude=[0.0, 6.0, 0.0])
KEPT = (0.0, 6.0, 0.0)
TABLE = [
    (dict(joints=[4]), False, "fault.joints", "active", KEPT),
    (dict(joints=[0, 1]), False, "fault.joints", "active", KEPT),
    (
        dict(shape="constant", magnitude=[0.0, math.nan, 0.0]),
        False,
        "fault.magnitude",
        "active",
        KEPT,
    ),
    (
        dict(shape="constant", magnitude=[0.0, math.inf, 0.0]),
        False,
        "fault.magnitude",
        "active",
        KEPT,
    ),
    (dict(shape="constant", magnitude=[1.0, 2.0]), False, "fault.magnitude", "active", KEPT),
    (dict(shape="constant", magnitude="big"), False, "fault.magnitude", "active", KEPT),
    (
        dict(profile="incipient", evolution_rate=[1.0, -1.0, 1.0]),
        False,
        "fault.evolution_rate",
        "active",
        KEPT,
    ),
    (
        dict(profile="incipient", evolution_rate=[1.0, 0.0, 1.0]),
        False,
        "fault.evolution_rate",
        "active",
        KEPT,
    ),
    (dict(shape="square"), False, "fault.shape", "active", KEPT),
    (dict(shape="none"), False, "fault.shape", "active", KEPT),
    (dict(profile="sudden"), False, "fault.profile", "active", KEPT),
    (dict(onset=math.inf), False, "fault.onset", "active", KEPT),
    (dict(onset=0.005), False, "fault.onset", "active", KEPT),  # now is >= 0.01 s: the past
    (
        dict(shape="loss_of_effectiveness", magnitude=[0.0, 1.5, 0.0]),
        False,
        "fault.magnitude",
        "active",
        KEPT,
    ),
    (dict(shape="constant", magnitude=[0.0, 5e3, 0.0]), False, "max_fault", "active", KEPT),
    # good requests: each replaces the fault
    (dict(shape="paper", onset=5.0), True, "armed: paper", "armed", (0.0, 0.0, 0.0)),
    (
        dict(shape="constant", joints=[3], magnitude=[0.0, 0.0, -2.0]),
        True,
        "active: constant",
        "active",
        (0.0, 0.0, -2.0),
    ),
    (
        dict(shape="torque_bias", joints=[1], magnitude=[0.0, 9.0, 0.0]),
        True,
        "active: torque_bias",
        "active",
        (0.0, 0.0, 0.0),
    ),  # joint 1's bias is 0 N*m: no acceleration
]


def test_request_table_answers_and_states(ros_context, executor):
    inj, d = make(ros_context, executor)
    assert d.state()["state"] == "idle"
    assert d.step() == (0.0, 0.0, 0.0)
    ok, text = d.request(**ACTIVE_FAULT)
    assert ok and text.startswith("active"), text
    spin_until(executor, lambda: d.state()["state"] == "active", what="state active")
    for _ in range(10):
        assert d.step() == KEPT
    for fields, success, text, state, fault in TABLE:
        before = d.state()
        ok, message = d.request(**fields)
        assert ok == success and text in message, (fields, message)
        if success:
            spin_until(executor, lambda: d.state() != before, what="new state")
        assert d.state()["state"] == inj.core.state == state, (fields, message)
        if not success:  # refused: the fault goes on exactly as before
            assert d.state() == before
        assert d.step() == fault, fields


def test_inject_then_clear(ros_context, executor):
    inj, d = make(ros_context, executor)
    assert d.clear() == (False, "nothing to clear: no fault armed or active (state idle)")
    d.step()
    ok, text = d.request(
        shape="sinusoid",
        joints=[1],
        magnitude=[2.0, 0.0, 0.0],
        frequency=[10.0, 0.0, 0.0],
        phase=[0.5, 0.0, 0.0],
    )
    assert ok and text.startswith("active: sinusoid on joints [1]")
    got = d.step()  # t = 1 ms
    assert got == pytest.approx((2.0 * math.sin(2 * math.pi * 10.0 * 1e-3 + 0.5), 0.0, 0.0))
    ok, text = d.clear()
    assert ok and "cleared" in text
    spin_until(executor, lambda: d.state()["state"] == "cleared", what="state cleared")
    s = d.state()
    assert s["state"] == "cleared" and float(s["cleared_s"]) == pytest.approx(1e-3)
    assert s["shape"] == "sinusoid" and float(s["onset_s"]) == 0.0
    assert d.step() == (0.0, 0.0, 0.0)
    assert d.clear()[0] is False
    # /diagnostics saw the same story: WARN while active, OK once cleared
    spin_until(
        executor,
        lambda: any("cleared" in a.status[0].message for a in d.diagnostics.msgs),
        what="cleared on /diagnostics",
    )
    # (the matched-subscriptions and refused-input reports share the topic)
    fault_msgs = [a for a in d.diagnostics.msgs if a.status[0].name == "fault_injector: fault"]
    levels = {a.status[0].values[0].value: a.status[0].level for a in fault_msgs}
    assert levels == {
        "idle": DiagnosticStatus.OK,
        "active": DiagnosticStatus.WARN,
        "cleared": DiagnosticStatus.OK,
    }
    assert {a.status[0].name for a in d.diagnostics.msgs} <= {
        "fault_injector: fault",
        "fault_injector: matched subscriptions",
        "fault_injector: refused input",
    }


def test_scheduled_onset_fires_at_the_right_simulation_time(ros_context, executor):
    inj, d = make(ros_context, executor)
    ok, text = d.request(
        shape="constant",
        joints=[2],
        magnitude=[0.0, 6.0, 0.0],
        profile="incipient",
        evolution_rate=[1.0, 200.0, 1.0],
        onset=0.02,
    )
    assert ok and text.startswith("armed"), text
    spin_until(executor, lambda: d.state()["state"] == "armed", what="state armed")
    assert d.state()["state"] == "armed" and float(d.state()["onset_s"]) == 0.02
    for k in range(30):
        f = d.step()
        t = k * 1e-3
        if k < 20:
            assert f == (0.0, 0.0, 0.0) and inj.core.state == "armed", k
        else:
            assert f == pytest.approx(
                (0.0, 6.0 * (1.0 - math.exp(-200.0 * (t - 0.02))), 0.0), rel=1e-12, abs=1e-15
            ), k
        if k == 20:
            spin_until(executor, lambda: d.state()["state"] == "active", what="state active")
            assert float(d.state()["time_s"]) == pytest.approx(0.02)
    assert f[1] > 0.5  # it really grew


def test_arm_on_start_with_the_paper_config(ros_context, executor):
    values = load_node_parameters(CONFIG, "fault_injector")
    values.update({"arm_on_start": True, "fault.onset": 0.003})  # 10 s would be 10^4 ticks
    inj, d = make(ros_context, executor, [Parameter(k, value=v) for k, v in values.items()])
    assert d.state()["state"] == "armed" and d.state()["shape"] == "paper"
    out = [d.step() for _ in range(6)]
    assert out[:3] == [(0.0, 0.0, 0.0)] * 3
    for k in range(3, 6):
        assert out[k] == pytest.approx((0.0, 6.0, 4.0 * math.sin(k * 1e-3)), rel=1e-12)


def test_one_fault_per_step_duplicates_and_bad_messages_ignored(ros_context, executor):
    inj, d = make(ros_context, executor)
    d.step()
    d.step()
    n = len(d.faults)
    # a stale stamp, and a torque for another arm, produce nothing
    d.pub_truth.publish(d.msg(0, {"position": Q, "velocity": QD}))
    d.pub_tau.publish(d.msg(0, {"effort": TAU}))
    d.pub_truth.publish(d.msg(d.k * TICK_NS, {"position": Q, "velocity": QD}))
    d.pub_tau.publish(d.msg(d.k * TICK_NS, {"effort": TAU}, names=("a", "b", "c")))
    spin_until(executor, lambda: inj.refused_torque.total == 2, what="refusals")
    assert len(d.faults) == n
    d.step()  # the valid torque for the same stamp answers it
    assert len(d.faults) == n + 1 and inj.published == 3
    # The stale stamps are refused too (counted with their reason), the foreign arm's names.
    assert inj.refused_torque.counts == {"stale_stamp": 1, "wrong_names": 1}
    assert inj.refused_truth.counts["stale_stamp"] == 1  # (d.step resends t_k: a duplicate)
    assert set(inj.refused_truth.counts) <= {"stale_stamp", "duplicate_stamp"}


def test_bad_parameter_set_at_run_time_is_refused(ros_context, executor):
    inj, d = make(ros_context, executor)
    results = inj.set_parameters(
        [
            Parameter("fault.joints", value=[1, 7]),
            Parameter("fault.onset", value=12),
            Parameter("max_fault", value=1.0),
        ]
    )
    assert not results[0].successful and "fault.joints" in results[0].reason
    assert results[1].successful and inj.requested_spec().validate().onset == 12.0
    assert not results[2].successful  # start-up parameters are read-only
    assert inj.get_parameter("fault.joints").value == [1, 2, 3]


def test_torque_is_awaited_only_by_a_fault_that_needs_it(ros_context, executor):
    inj, d = make(ros_context, executor)
    truth = lambda k: d.msg(
        k * TICK_NS,
        {
            "position": Q,
            "velocity": QD,  # noqa: E731
            "effort": [0.0] * 3,
        },
    )
    # idle, then the paper's fault: the fault of step k follows from t_k (and q_k) alone, so it
    # is published on the ground truth, off the critical path of the loop
    for fields in ({}, dict(shape="paper", onset=-1.0)):
        if fields:
            assert d.request(**fields)[0]
        n = len(d.faults)
        d.pub_truth.publish(truth(d.k))
        spin_until(executor, lambda: len(d.faults) > n, what="a fault from the truth alone")
        d.k += 1
    assert d.faults.last.data.tolist() == [0.0, 6.0, 4.0 * math.sin((d.k - 1) * 1e-3)]
    # a loss of effectiveness depends on tau_k: nothing until the torque of the step is here
    assert d.request(shape="loss_of_effectiveness", joints=[2], magnitude=[0.0, 0.5, 0.0])[0]
    n = len(d.faults)
    d.pub_truth.publish(truth(d.k))
    executor.spin_once(timeout_sec=0.2)
    for _ in range(20):
        executor.spin_once(timeout_sec=0.01)
    assert len(d.faults) == n
    d.pub_tau.publish(d.msg(d.k * TICK_NS, {"effort": TAU}))
    spin_until(executor, lambda: len(d.faults) > n, what="the fault once the torque arrived")
    assert d.faults.last.data[1] != 0.0


def test_node_on_another_robot_sizes_its_lists_and_checks_joints_against_it(ros_context):
    from arm_model.robot import load_robot

    limits = list(load_robot("panda").effort_limit)
    inj = FaultInjectorNode(
        context=ros_context,
        parameter_overrides=[
            Parameter("robot", value="panda"),
            Parameter("torque_limits", value=limits),
        ],
    )
    assert inj.core.n == 7 and inj.core.robot == "panda"
    for name in ("fault.magnitude", "fault.frequency", "fault.phase", "fault.evolution_rate"):
        assert len(inj.get_parameter(name).value) == 7
    refused = inj.set_parameters(
        [Parameter("fault.joints", value=[8]), Parameter("fault.magnitude", value=[1.0, 2.0, 3.0])]
    )
    assert not refused[0].successful and "fault.joints" in refused[0].reason
    assert "1..7" in refused[0].reason
    assert not refused[1].successful and "fault.magnitude" in refused[1].reason
    ok = inj.set_parameters(
        [
            Parameter("fault.shape", value="torque_bias"),
            Parameter("fault.joints", value=[7]),
            Parameter("fault.magnitude", value=[0.0] * 6 + [0.5]),
            Parameter("fault.onset", value=3.0),
        ]
    )
    assert all(r.successful for r in ok)
    text = inj.core.arm(inj.requested_spec(), now=0.0)
    assert text.startswith("armed: torque_bias on joints [7]")
    inj.destroy_node()
