"""The controller node in-process: lockstep answers, staleness -> safe hold -> resume."""

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from ftc_controller.controller_node import ControllerNode
from ftc_controller.law import FTCController, SafeHold
from ftc_ros import messages, topics
from puma560_model.akb_model import JOINT_NAMES

from rosutil import Collector, spin_until

TICK_NS = 1_000_000
NAME = "ftc_controller: controller"


class Graph:
    """A test node standing in for the plant and the observers, plus collectors."""

    def __init__(self, ctx, executor, **params):
        overrides = [Parameter(k, value=v) for k, v in params.items()]
        self.ctrl = ControllerNode(context=ctx, parameter_overrides=overrides)
        from rclpy.node import Node

        self.node = Node("controller_test_peer", context=ctx)
        executor.add_node(self.ctrl)
        executor.add_node(self.node)
        self.ex = executor
        qos = topics.DATA_QOS
        n = self.node
        self.pub_y = n.create_publisher(JointState, topics.JOINT_STATES, qos)
        self.pub_v = n.create_publisher(JointState, topics.VELOCITY_ESTIMATE, qos)
        self.pub_d = n.create_publisher(Float64MultiArray, topics.UNCERTAINTY_ESTIMATE, qos)
        self.pub_f = n.create_publisher(Float64MultiArray, topics.FAULT_ESTIMATE, qos)
        self.tau = Collector(n, JointState, topics.TORQUE)
        self.ref = Collector(n, JointState, topics.REFERENCE)
        self.diag = Collector(n, DiagnosticArray, topics.DIAGNOSTICS)
        pubs = (
            self.pub_y,
            self.pub_v,
            self.pub_d,
            self.pub_f,
            self.ctrl.pub_tau,
            self.ctrl.pub_ref,
            self.ctrl.pub_diag,
        )
        spin_until(
            executor,
            lambda: all(p.get_subscription_count() >= 1 for p in pubs),
            what="topics matched",
        )

    def measure(self, k, y):
        self.pub_y.publish(
            JointState(header=self._hdr(k), name=list(JOINT_NAMES), position=list(y))
        )

    def estimate(self, k, y, x2, delta, fault):
        self.pub_d.publish(Float64MultiArray(data=list(delta)))
        self.pub_f.publish(Float64MultiArray(data=list(fault)))
        self.pub_v.publish(
            JointState(
                header=self._hdr(k), name=list(JOINT_NAMES), position=list(y), velocity=list(x2)
            )
        )

    @staticmethod
    def _hdr(k):
        msg = JointState()
        msg.header.stamp = messages.stamp(k * TICK_NS)
        return msg.header

    def torque_for(self, k):
        """Spin until the torque stamped t_k arrives; return its effort."""
        want = k * TICK_NS
        found = lambda: [m for m in self.tau.msgs if messages.stamp_ns(m.header.stamp) == want]
        spin_until(self.ex, lambda: found(), what=f"torque stamped t_{k}")
        return tuple(found()[-1].effort)

    def ref_for(self, k):
        """Spin until the reference stamped t_k arrives; return the message."""
        want = k * TICK_NS
        found = lambda: [m for m in self.ref.msgs if messages.stamp_ns(m.header.stamp) == want]
        spin_until(self.ex, lambda: found(), what=f"reference stamped t_{k}")
        return found()[-1]

    def status(self):
        """Newest controller status (level, state)."""
        for m in reversed(self.diag.msgs):
            for s in m.status:
                if s.name == NAME:
                    return s.level, {kv.key: kv.value for kv in s.values}["state"]
        return None

    def wait_state(self, state):
        spin_until(
            self.ex,
            lambda: self.status() is not None and self.status()[1] == state,
            what=f"controller state {state}",
        )
        return self.status()[0]


def y_at(k):
    return (0.001 * k, -0.002 * k, 0.0015 * k)


EST = ((0.1, -0.2, 0.15), (0.3, -0.1, 0.2), (0.0, 6.0, 0.5))  # x2_hat, Delta_hat, phi_hat


def test_lockstep_answers_then_safe_hold_on_timeout_then_resume(ros_context, executor):
    g = Graph(ros_context, executor, stale_ticks=3, stale_timeout=0.05)
    core = FTCController()
    # Ticks 0-3 with estimates (delivered before or after the measurement): the law, bit for bit.
    for k in range(4):
        if k % 2:
            g.estimate(k, y_at(k), *EST)
            g.measure(k, y_at(k))
        else:
            g.measure(k, y_at(k))
            g.estimate(k, y_at(k), *EST)
        assert g.torque_for(k) == core.torque(k * 1e-3, y_at(k), EST)
    assert g.wait_state("tracking") == DiagnosticStatus.OK
    ref = g.ref_for(3)
    assert tuple(ref.position) == core.reference[0] and tuple(ref.effort) == core.reference[2]

    # Estimates stop.  Lockstep: each measurement waits stale_timeout, then is answered with
    # the newest estimates (missed 1, 2), and from the 3rd missed tick on with the safe hold.
    for k in (4, 5):
        g.measure(k, y_at(k))
        assert g.torque_for(k) == core.torque(k * 1e-3, y_at(k), EST)
        assert g.wait_state("holding_estimates") == DiagnosticStatus.WARN
    g.measure(6, y_at(6))
    tau_safe = g.torque_for(6)
    assert g.wait_state("safe_hold") == DiagnosticStatus.ERROR
    hold = SafeHold()
    for k in range(7):
        hold.update(k * 1e-3, y_at(k))
    hold.engage(y_at(6))
    assert tau_safe == pytest.approx(hold.torque(y_at(6)), rel=1e-12)
    assert tuple(g.ref_for(6).position) == y_at(6) and tuple(g.ref_for(6).velocity) == (0.0,) * 3
    # In the hold, a measurement is answered without waiting for estimates; the arm holds y_6.
    g.measure(7, y_at(7))
    g.torque_for(7)
    assert tuple(g.ref_for(7).position) == y_at(6)

    # Estimates return: tracking again (blending from the held position), diagnostics OK.
    g.estimate(8, y_at(8), *EST)
    g.measure(8, y_at(8))
    g.torque_for(8)
    assert g.wait_state("tracking") == DiagnosticStatus.OK
    assert tuple(g.ref_for(8).position) == pytest.approx(y_at(6), abs=1e-9)  # blend starts at hold
    g.measure(9, y_at(9))
    g.estimate(9, y_at(9), *EST)
    g.torque_for(9)
    assert g.status() == (DiagnosticStatus.OK, "tracking")
    assert g.ctrl.safe_entries == 1


def test_realtime_missed_ticks_trigger_safe_hold_without_timer(ros_context, executor):
    # stale_timeout = 0: no wall clock at all; a newer measurement makes the older one missed.
    g = Graph(ros_context, executor, stale_ticks=3, stale_timeout=0.0)
    g.estimate(0, y_at(0), *EST)
    g.measure(0, y_at(0))
    g.torque_for(0)
    for k in range(1, 5):  # no estimates: ticks 1, 2, 3 missed when 2, 3, 4 arrive
        g.measure(k, y_at(k))
    g.torque_for(4)
    assert g.wait_state("safe_hold") == DiagnosticStatus.ERROR
    stamps = [messages.stamp_ns(m.header.stamp) // TICK_NS for m in g.tau.msgs]
    assert stamps == [0, 4]  # late ticks are not answered with old estimates
    # Estimates come back, delivered after the (already answered) measurement: resume.
    g.measure(5, y_at(5))
    g.torque_for(5)
    g.estimate(5, y_at(5), *EST)
    assert g.wait_state("tracking") == DiagnosticStatus.OK
    g.measure(6, y_at(6))
    g.estimate(6, y_at(6), *EST)
    g.torque_for(6)
    assert g.status() == (DiagnosticStatus.OK, "tracking")


def test_refuses_bad_and_old_messages(ros_context, executor):
    g = Graph(ros_context, executor, stale_ticks=3, stale_timeout=0.0)
    g.estimate(0, y_at(0), *EST)
    g.measure(0, y_at(0))
    first = g.torque_for(0)
    # NaN velocity estimate and a duplicate measurement: neither produces a command.
    g.pub_v.publish(
        JointState(
            header=g._hdr(1),
            name=list(JOINT_NAMES),
            position=[0.0] * 3,
            velocity=[float("nan"), 0.0, 0.0],
        )
    )
    g.measure(0, (1.0, 1.0, 1.0))
    spin_until(
        executor,
        lambda: g.ctrl.refused[topics.VELOCITY_ESTIMATE].total == 1 and g.ctrl.old_stamps == 1,
        what="refusal counted",
    )
    assert len(g.tau) == 1 and g.tau.last.effort.tolist() == list(first)
