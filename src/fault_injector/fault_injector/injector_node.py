"""fault_injector: the fault of Van & Kang eq. 1-2 as a ROS 2 node of the simulated world.

Publishes ``/fault_injector/fault`` (std_msgs/Float64MultiArray, one fault acceleration per
joint in rad/s^2, zeros while no fault is active): exactly one message per step k, once it
has the ground truth stamped t_k (``/puma_sim/ground_truth``) and, for a fault that depends
on the command (loss of effectiveness), the torque stamped t_k (``/ftc_controller/torque``),
in either timing mode (docs/graph_contract.md, step 4).  It is part of the simulated world,
so it may read the ground truth.

The fault is described by the ``fault.*`` parameters, which may be set at run time (each
value is checked as it is set) and take effect only on ``~/inject`` (std_srvs/Trigger):
onset in the future -> armed, otherwise active now.  ``~/clear`` removes it.  A refused
request answers ``success: false`` with the reason naming the field and changes nothing.
The state (idle, armed, active, cleared, with onset) goes on ``/fault_injector/state``
(diagnostic_msgs/DiagnosticStatus, latched) on every change, and on ``/diagnostics``.
"""

from __future__ import annotations

# First: Ctrl-C during the slow imports below ends the process quietly.
import ftc_ros.interrupt  # noqa: F401

# isort: split
import sys

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from arm_model import dynamics as dyn
from fault_injector.faults import check_field
from fault_injector.faults import warm_up as faults_warm_up
from fault_injector.injector import (
    ACTIVE,
    ARMED,
    FAULT_PARAMETERS,
    NODE_PARAMETERS,
    FaultInjector,
    spec_from_values,
)
from ftc_common.lockstep import Horizon, StampGate, TickMatcher
from ftc_common.parameters import joint_default
from ftc_common.timebase import seconds
from ftc_ros import instrumentation, messages, params, runtime, topics, validation

#: Unmatched stamps kept per input: enough for one input to run a few ticks ahead.
PENDING = 100
LEVEL = {ARMED: DiagnosticStatus.WARN, ACTIVE: DiagnosticStatus.WARN}


def _plain(value):
    """Parameter values as plain Python (array.array -> list)."""
    return list(value) if hasattr(value, "typecode") else value


class FaultInjectorNode(Node):
    def __init__(self, **kwargs):
        super().__init__("fault_injector", **kwargs)
        v = params.declare_table(self, NODE_PARAMETERS)
        self.core = FaultInjector(v["torque_limits"], v["max_fault"], v["robot"])
        dyn.warm_up(self.core.model)  # the compiled model (torque faults), before the first tick
        faults_warm_up(self.core.robot)  # the compiled fault evaluation
        self.names = validation.robot_joint_names(self.core.robot)  # what JointStates name
        # The fault description must be settable at run time, so it is declared here and not
        # with declare_table (read-only).  Dynamic typing: `ros2 param set ... fault.onset 10`
        # (an integer) is accepted and converted; check_field refuses what is not a number.
        # Per-joint lists default to one value per joint of the robot (uniform defaults).
        for p in FAULT_PARAMETERS:
            desc = ParameterDescriptor(
                description=p.description,
                dynamic_typing=True,
                additional_constraints=("one of: " + ", ".join(p.choices) if p.choices else ""),
            )
            default = joint_default(p, self.core.n)
            value = _plain(self.declare_parameter(p.name, default, desc).value)
            check_field(p.name[len("fault.") :], value, self.core.robot)  # bad: exit 2
        self.add_on_set_parameters_callback(self.on_set_parameters)

        self.last_ns = -1  # stamp of the last published fault
        # Tick k: the ground truth t_k, and the torque t_k when the fault needs it.
        self.matcher = TickMatcher({"truth": 0, "tau": 0}, window=PENDING)
        self.horizon = Horizon()  # the injector's view of graph time: the newest ground truth
        self.truth_gate, self.torque_gate = StampGate(), StampGate()
        self.missed = 0  # ticks given up: the torque of a torque-dependent fault never came
        self.published = 0
        self.diag_second = -1
        self.refused_torque = validation.Refusals(self.get_logger(), topics.TORQUE)
        self.refused_truth = validation.Refusals(self.get_logger(), topics.GROUND_TRUTH)

        self.callback_time = instrumentation.CallbackTime()  # reported on /diagnostics
        timed = self.callback_time.wrap
        qos = topics.DATA_QOS
        self.pub_fault = self.create_publisher(Float64MultiArray, topics.FAULT, qos)
        self.pub_state = self.create_publisher(
            DiagnosticStatus, topics.FAULT_STATE, topics.LATCHED_QOS
        )
        self.pub_diag = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, qos)
        self.match_report = instrumentation.MatchReport(
            self, self.pub_diag, (self.pub_fault, self.pub_state)
        )
        messages.subscribe(
            self, JointState, topics.TORQUE, self.on_torque, self.refused_torque, qos, timed
        )
        messages.subscribe(
            self, JointState, topics.GROUND_TRUTH, self.on_truth, self.refused_truth, qos, timed
        )
        self.create_service(Trigger, "~/inject", self.on_inject)
        self.create_service(Trigger, "~/clear", self.on_clear)
        self.refusal_report = instrumentation.RefusalReport(
            self, self.pub_diag, (self.refused_torque, self.refused_truth)
        )
        self.shutdown_hooks = (self.refusal_report.final,)  # runtime.run_nodes
        self.wait_report = instrumentation.WaitReport(
            self,
            self.pub_diag,
            lambda: self.published,
            self.waiting_for,
            v["wait_report_after"],
        )

        if v["arm_on_start"]:
            text = self.core.arm(self.requested_spec(), now=0.0)  # ValueError: exit 2
            self.get_logger().info(f"arm_on_start: {text}")
        self.publish_state()
        self.get_logger().info(f"fault injector ready, {self.core.summary()}")

    # --- fault description ---------------------------------------------------------------
    def on_set_parameters(self, params) -> SetParametersResult:
        for p in params:
            if p.name.startswith("fault."):
                try:
                    check_field(p.name[len("fault.") :], _plain(p.value), self.core.robot)
                except ValueError as err:
                    # (a refused value is echoed shortened: it may be a 1 MB string)
                    return SetParametersResult(
                        successful=False, reason=validation.shorten(str(err))
                    )
        return SetParametersResult(successful=True)

    def requested_spec(self):
        return spec_from_values(
            {p.name: _plain(self.get_parameter(p.name).value) for p in FAULT_PARAMETERS},
            self.core.n,
        )

    @property
    def now(self) -> float:
        """Simulation time (s) of the last published step; 0 before the first."""
        return seconds(max(self.last_ns, 0))

    def on_inject(self, request, response):
        try:
            response.message = self.core.arm(self.requested_spec(), self.now)
            response.success = True
        except ValueError as err:
            response.success, response.message = False, validation.shorten(str(err))
            self.get_logger().warning(f"inject refused: {response.message}")
            return response
        self.get_logger().info(f"inject at t = {self.now:g} s: {response.message}")
        self.publish_state()
        return response

    def on_clear(self, request, response):
        try:
            response.message = self.core.clear(self.now)
            response.success = True
        except ValueError as err:
            response.success, response.message = False, str(err)
            return response
        self.get_logger().info(response.message)
        self.publish_state()
        return response

    # --- lockstep inputs -------------------------------------------------------------------
    def on_torque(self, msg: JointState) -> None:
        try:
            tau = validation.joint_vector(msg, "effort", names=self.names)
        except validation.BadMessage as err:
            self.refused_torque.refuse(err)
            return
        ns = messages.stamp_ns(msg.header.stamp)
        refusal = self.torque_gate.admit(ns, self.horizon)
        if refusal is not None:
            self.refused_torque.refuse_stamp(refusal)
            return
        self.remember("tau", ns, tau)

    def on_truth(self, msg: JointState) -> None:
        try:
            q = validation.joint_vector(msg, "position", names=self.names)
            qd = validation.joint_vector(msg, "velocity", names=self.names)
        except validation.BadMessage as err:
            self.refused_truth.refuse(err)
            return
        ns = messages.stamp_ns(msg.header.stamp)
        refusal = self.truth_gate.admit(ns)
        if refusal is not None:
            self.refused_truth.refuse_stamp(refusal)
            return
        self.horizon.see(ns)
        self.remember("truth", ns, (q, qd))

    def remember(self, name: str, ns: int, value) -> None:
        # A fault that does not depend on the torque is published on the ground truth alone,
        # in parallel with the observer and the controller rather than one hop after them;
        # its tick's torque then comes after the tick is done, and is not needed.
        required = ("truth", "tau") if self.core.needs_torque() else ("truth",)
        ready = self.matcher.put(name, ns, value, required)
        if not isinstance(ready, list):
            return  # the tick of this torque is done already
        for match in ready:
            if match.complete:
                self.publish_fault(match.key_ns, match.values)
            elif "truth" in match.values:
                self.missed += 1
                self.get_logger().warning(
                    f"no fault for t = {seconds(match.key_ns):.3f} s: the torque it needs "
                    "never came",
                    throttle_duration_sec=1.0,
                )

    def waiting_for(self):
        """(topic, stamp ns, text) of what the next fault waits for, or None (WaitReport)."""
        required = ("truth", "tau") if self.core.needs_torque() else ("truth",)
        wait = self.matcher.waiting(required)
        if wait is None or not wait[1] or "truth" not in self.matcher.pending[wait[0]]:
            return None  # waiting for the next ground truth: the plant's business
        ns = wait[0]
        return (topics.TORQUE, ns, f"{topics.TORQUE} stamped {ns} ns (t = {seconds(ns):g} s)")

    def publish_fault(self, ns: int, values: dict) -> None:
        tau = values.get("tau", self.core.zero)  # unused unless the fault needs it
        q, qd = values["truth"]
        self.last_ns = ns
        before = self.core.state
        t = seconds(ns)
        messages.publish_array(self.pub_fault, self.core.acceleration(t, q, qd, tau))
        self.published += 1
        if self.core.state != before:
            self.get_logger().info(f"t = {t:g} s: {self.core.summary()}")
            self.publish_state()
        elif int(t) != self.diag_second:  # else once per simulated second
            self.publish_diagnostics(self.make_status())
        self.diag_second = int(t)

    # --- state reporting ---------------------------------------------------------------------
    def make_status(self) -> DiagnosticStatus:
        kv = dict(
            self.core.report(),
            time_s=f"{self.now:.9f}",
            published=str(self.published),
            refused_torque=str(self.refused_torque.counts),
            refused_ground_truth=str(self.refused_truth.counts),
        )
        level = LEVEL.get(self.core.state, DiagnosticStatus.OK)
        return DiagnosticStatus(
            level=level,
            name="fault_injector: fault",
            message=self.core.summary(),
            hardware_id="puma560_sim",
            values=[KeyValue(key=k, value=v) for k, v in kv.items()]
            + self.callback_time.key_values(self.published),
        )

    def publish_state(self) -> None:
        status = self.make_status()
        self.pub_state.publish(status)
        self.publish_diagnostics(status)

    def publish_diagnostics(self, status: DiagnosticStatus) -> None:
        array = DiagnosticArray(status=[status])
        array.header.stamp = messages.stamp(max(self.last_ns, 0))
        self.pub_diag.publish(array)


def main(args=None):
    return runtime.run_node(FaultInjectorNode, "fault_injector", args)


if __name__ == "__main__":
    sys.exit(main())
