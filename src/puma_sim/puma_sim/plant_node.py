"""plant: the PUMA 560 simulation as a ROS 2 node, and the graph's clock.

Publishes ``/joint_states`` (the measurement: positions only), ``/puma_sim/ground_truth``
(true q, qd and applied torque, for evaluation only), ``/clock`` and, once per simulated
second, ``/diagnostics``.  Subscribes to the torque command (JointState, effort in N*m,
stamped with the measurement it answers) and the fault acceleration (Float64MultiArray,
rad/s^2).  Services: ``~/start`` (std_srvs/Trigger) starts a lockstep run that was not
auto-started; ``~/reset`` is not offered: a run is one process.

Timing modes (parameter ``timing``):

* ``lockstep``: the plant publishes step k, then advances to k+1 only when the torque
  stamped t_k has arrived (and, with ``wait_for_fault``, one fault message sent after
  clock k).  Deterministic whatever the machine's load.
* ``realtime``: a wall-clock timer at ``rate`` Hz publishes each step, as a real robot's
  sampling would.  The step is integrated as soon as its inputs are here (the torque of
  the last measurement, and with ``wait_for_fault`` one fault message), so the tick itself
  only publishes; a tick whose command had not arrived is counted late and integrates
  with the newest valid inputs.  Either way step k+1 applies the torque answering
  measurement k over [t_k, t_k+1] when it came in time.

``/diagnostics`` reports the command latency (wall clock from publishing a measurement to
receiving the command that answers it) and the time spent in callbacks.
"""

from __future__ import annotations

# First: Ctrl-C during the slow imports below ends the process quietly.
import ftc_ros.interrupt  # noqa: F401

# isort: split
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, Header
from std_srvs.srv import Trigger

from ftc_common.lockstep import StampGate
from ftc_common.timebase import seconds, tick_ns
from ftc_ros import cdr, instrumentation, messages, params, runtime, topics, validation
from puma_sim.plant import NODE_PARAMETERS, PumaPlant, params_from_values, warm_up


class PlantNode(Node):
    def __init__(self, **kwargs):
        super().__init__("puma_sim", **kwargs)
        v = params.declare_table(self, NODE_PARAMETERS)
        rate = v["rate"]
        self.timing = v["timing"]
        self.duration = v["duration"]
        self.wait_for_fault = v["wait_for_fault"]
        self.max_fault = v["max_fault"]
        autostart = v["autostart"]
        self.start_subscribers = v["start_subscribers"]
        names = "" if v["start_nodes"].strip() == "none" else v["start_nodes"]
        self.start_nodes = tuple(n.strip() for n in names.split(",") if n.strip())
        if self.start_nodes and self.wait_for_fault and "fault_injector" not in self.start_nodes:
            self.start_nodes += ("fault_injector",)  # the tick waits for its fault as well
        self.match_reports: dict[str, dict] = {}  # start node -> {topic: matched count}
        plant_params = params_from_values(v)
        self.plant = PumaPlant(plant_params)  # raises ValueError naming a bad parameter
        warm_up(plant_params.robot)  # the compiled step, before the first tick
        self.tick_ns = tick_ns(rate)
        self.max_torque = 1e6  # finite but absurd commands are refused, not clipped

        self.names = validation.robot_joint_names(plant_params.robot)  # JointState names
        self.n = len(self.names)
        self.torque = (0.0,) * self.n  # last valid command (held when one is refused)
        self.fault = (0.0,) * self.n
        self.torque_stamp_ns = -1
        self.published_ns = -1  # stamp of the last step published
        self.stepped = False  # integrated past it, not yet published
        self.truth_sent = True  # ground truth of the published step sent
        self.faults_since_clock = 0
        self.late_ticks = 0
        # Real time: gaps in the plant's own timer (wall time between ticks beyond a period).
        self.timer_gap_limit = v["timer_gap_limit"]
        self.tick_wall = None  # monotonic time of the last real-time tick (s)
        self.timer_gaps, self.timer_gap_longest, self.timer_gap_at = 0, 0.0, None
        # Wall time from publishing measurement k to receiving the torque that answers it.
        self.command_latency = instrumentation.LatencyHistogram("command_latency")
        self.sent_ns = 0
        self.old_torque = 0  # torque commands not newer than the last
        # The plant is the clock: a command may answer the last step published, no later.
        self.torque_gate = StampGate(lead_ns=0)
        self.running = False
        self.finished = False
        self.refused_torque = validation.Refusals(self.get_logger(), topics.TORQUE)
        self.refused_fault = validation.Refusals(self.get_logger(), topics.FAULT)

        self.callback_time = instrumentation.CallbackTime()  # reported on /diagnostics
        timed = self.callback_time.wrap
        qos = topics.DATA_QOS
        self.pub_meas = self.create_publisher(JointState, topics.JOINT_STATES, qos)
        self.pub_truth = self.create_publisher(JointState, topics.GROUND_TRUTH, qos)
        self.pub_clock = self.create_publisher(Clock, topics.CLOCK, qos)
        self.pub_diag = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, qos)
        self.match_report = instrumentation.MatchReport(
            self, self.pub_diag, (self.pub_meas, self.pub_truth, self.pub_clock)
        )
        messages.subscribe(
            self, JointState, topics.TORQUE, self.on_torque, self.refused_torque, qos, timed
        )
        messages.subscribe(
            self, Float64MultiArray, topics.FAULT, self.on_fault, self.refused_fault, qos, timed
        )
        self.create_service(Trigger, "~/start", self.on_start)
        # Until step 0: the start nodes' own matched counts (instrumentation.MatchReport).
        self.diag_sub = None
        if self.start_nodes:
            self.diag_sub = self.create_subscription(
                DiagnosticArray, topics.DIAGNOSTICS, self.on_match_report, 50
            )
        self.refusal_report = instrumentation.RefusalReport(
            self, self.pub_diag, (self.refused_torque, self.refused_fault)
        )
        self.shutdown_hooks = (self.refusal_report.final,)  # runtime.run_nodes
        self.wait_report = instrumentation.WaitReport(
            self,
            self.pub_diag,
            lambda: (self.plant.k, self.running),
            self.waiting_for,
            v["wait_report_after"],
        )
        self.diag_every = max(1, int(round(rate)))  # once per simulated second

        self.period = 1.0 / rate
        self.start_poll = None
        if autostart:
            self.request_start()
        self.get_logger().info(
            f"PUMA 560 plant: {rate:g} Hz {self.timing}, RK4 {plant_params.internal_step:g} s, "
            f"uncertainty x{plant_params.uncertainty_scale:g}, "
            f"noise {plant_params.noise_std:g} rad, "
            f"quantization {plant_params.quantization:g} rad"
        )

    # --- inputs --------------------------------------------------------------------
    def on_torque(self, msg: JointState) -> None:
        try:
            tau = validation.joint_vector(msg, "effort", limit=self.max_torque, names=self.names)
        except validation.BadMessage as err:
            self.refused_torque.refuse(err)
            return
        ns = messages.stamp_ns(msg.header.stamp)
        # A command answering a step not yet published is refused (kept, it would hide the
        # real command for this step); one not newer than the last is refused too: the
        # newest command stays.
        refusal = self.torque_gate.admit(ns, horizon_ns=self.published_ns)
        if refusal is not None:
            if refusal.reason != "future_stamp":
                self.old_torque += 1
            self.refused_torque.refuse_stamp(refusal)
            return
        self.torque = tau
        self.torque_stamp_ns = ns
        if ns == self.published_ns:
            self.command_latency.add(time.perf_counter_ns() - self.sent_ns)
            self.publish_truth()
        self.try_advance()

    def on_fault(self, msg: Float64MultiArray) -> None:
        try:
            self.fault = validation.array_vector(msg, limit=self.max_fault, n=self.n)
        except validation.BadMessage as err:
            # The fault of this step came, but is refused: the last valid one is applied
            # and the refusal counted, the tick is not held up.
            self.refused_fault.refuse(err)
        self.faults_since_clock += 1
        self.try_advance()

    def on_start(self, request, response):
        if self.running:  # idempotent: a resent request finds the run going
            response.success, response.message = (
                True,
                f"already running (t = {self.plant.time:g} s)",
            )
        else:
            self.request_start()
            response.success = True
            response.message = (
                "started at t = 0"
                if self.running
                else "starting: step 0 goes out once every subscriber is matched"
            )
        return response

    # --- stepping --------------------------------------------------------------------
    def start(self) -> None:
        self.running = True
        self.publish_step()
        if self.timing == "realtime":
            self.create_timer(self.period, self.callback_time.wrap(self.realtime_tick))

    def request_start(self) -> None:
        """Start once ``/joint_states`` has ``start_subscribers`` matched subscriptions and
        every publisher has matched every subscription the ROS graph shows for its topic.

        A message published before a subscription is matched is lost to it: step 0 would be
        missing from a bag, and a lockstep loop would never begin.  Discovery is per
        participant, so a subscription seen in the graph may still be unmatched here.
        """
        if self.start_poll is None:
            self.start_poll = self.create_timer(0.02, self.start_when_matched)
        self.start_when_matched()

    def start_when_matched(self) -> None:
        if self.running:
            self.start_poll.cancel()
            return
        if self.pub_meas.get_subscription_count() < self.start_subscribers:
            return
        if self.missing_start_nodes():
            return
        for pub in (self.pub_meas, self.pub_truth, self.pub_clock, self.pub_diag):
            if pub.get_subscription_count() < self.count_subscribers(pub.topic_name):
                return
        self.start_poll.cancel()
        if self.diag_sub is not None:
            self.destroy_subscription(self.diag_sub)
            self.diag_sub = None
        self.start()

    def on_match_report(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            node, _, what = status.name.partition(": ")
            if what == instrumentation.MATCHED_STATUS and node in self.start_nodes:
                self.match_reports[node] = {kv.key: int(kv.value) for kv in status.values}

    def missing_start_nodes(self) -> list:
        """What the ``start_nodes`` still lack before step 0, one phrase each: a subscription
        to the plant's measurement (or ground truth) in this node's graph, their own report
        of matched subscriptions, or a publisher that has not matched every subscription the
        graph shows for its topic (what it published first would be lost to it)."""
        if not self.start_nodes:
            return []
        present = {
            i.node_name
            for topic in (topics.JOINT_STATES, topics.GROUND_TRUTH)
            for i in self.get_subscriptions_info_by_topic(topic)
        }
        missing = []
        for n in self.start_nodes:
            report = self.match_reports.get(n)
            if n not in present:
                missing.append(f"{n} (no subscription to the plant yet)")
            elif report is None:
                missing.append(f"{n} (no report of its matched subscriptions yet)")
            else:
                short = [t for t, c in report.items() if c < self.count_subscribers(t)]
                if short:
                    missing.append(f"{n} (its publisher on {short[0]} not matched yet)")
        return missing

    def waiting_for(self):
        """(topic, stamp ns, text) of what the plant waits for, or None (WaitReport)."""
        if self.finished:
            return None
        if not self.running:
            if self.start_poll is None:
                return None  # not asked to start
            missing = self.missing_start_nodes()
            if missing:
                return (topics.JOINT_STATES, None, f"{'; '.join(missing)} before step 0")
            have = self.pub_meas.get_subscription_count()
            if have < self.start_subscribers:
                return (
                    topics.JOINT_STATES,
                    None,
                    f"{self.start_subscribers} matched subscriptions on {topics.JOINT_STATES} "
                    f"(start_subscribers; {have} so far) before step 0",
                )
            return (topics.JOINT_STATES, None, "every subscription matched before step 0")
        if self.timing != "lockstep" or self.stepped:
            return None
        ns = self.published_ns
        if self.torque_stamp_ns != ns:
            return (topics.TORQUE, ns, f"{topics.TORQUE} stamped {ns} ns (t = {seconds(ns):g} s)")
        if self.wait_for_fault and self.faults_since_clock == 0:
            return (
                topics.FAULT,
                ns,
                f"{topics.FAULT} for the step stamped {ns} ns (t = {seconds(ns):g} s)",
            )
        return None

    def try_advance(self) -> None:
        """Integrate step k -> k+1 once the command for step k (and its fault) is here:
        lockstep publishes step k+1 at once, real time at its tick."""
        if not self.running or self.finished or self.stepped:
            return
        if self.torque_stamp_ns != self.published_ns:
            return
        if self.wait_for_fault and self.faults_since_clock == 0:
            return
        self.plant.step(self.torque, self.fault)
        self.stepped = True
        if self.timing == "lockstep":
            self.publish_step()

    def realtime_tick(self) -> None:
        if self.finished:
            return
        now = time.monotonic()
        if self.tick_wall is not None:
            gap = now - self.tick_wall - self.period
            if gap > self.timer_gap_limit:
                self.timer_gap(gap)
        self.tick_wall = now
        if not self.stepped:
            if self.torque_stamp_ns != self.published_ns:
                self.late_ticks += 1  # the command for this step has not arrived
            self.publish_truth()
            self.plant.step(self.torque, self.fault)
        self.publish_step()

    def timer_gap(self, gap: float) -> None:
        """The timer could not tick for ``gap`` s beyond its period (the process did not run:
        stopped, starved, swapped): logged and reported on /diagnostics at once."""
        self.timer_gaps += 1
        self.timer_gap_longest = max(self.timer_gap_longest, gap)
        self.timer_gap_at = t = self.plant.time
        self.get_logger().warning(
            f"timer gap of {gap:.3f} s at t = {t:.3f} s: {gap / self.period:.0f} periods not "
            f"kept in a row (timer_gap_limit {self.timer_gap_limit:g} s)"
        )
        status = DiagnosticStatus(
            level=DiagnosticStatus.WARN,
            name="puma_sim: timer gap",
            message=f"the plant's timer did not run for {gap:.3f} s",
            values=[
                KeyValue(key="gap_s", value=f"{gap:.6f}"),
                KeyValue(key="at_time_s", value=f"{t:.6f}"),
                KeyValue(key="timer_gaps", value=str(self.timer_gaps)),
                KeyValue(key="timer_gap_longest_s", value=f"{self.timer_gap_longest:.6f}"),
            ],
        )
        stamp = messages.stamp(self.published_ns)
        self.pub_diag.publish(DiagnosticArray(header=Header(stamp=stamp), status=[status]))
        self.publish_diagnostics(stamp)

    def publish_step(self) -> None:
        p = self.plant
        ns = p.k * self.tick_ns
        self.published_ns, self.stepped, self.faults_since_clock = ns, False, 0
        # The measurement first: it starts the observers and the controller.
        self.sent_ns = time.perf_counter_ns()
        messages.publish_joint_state(self.pub_meas, ns, p.measure(), names=self.names)
        self.truth_sent = False
        if self.duration and p.time >= self.duration - 0.5 * p.params.tick:
            self.finished = True
            self.get_logger().info(f"reached duration {self.duration:g} s; holding")
        if self.timing == "lockstep" or self.finished:
            self.publish_truth()
        if p.k % self.diag_every == 0 or p.diverged or self.finished:
            self.publish_diagnostics(messages.stamp(ns))

    def publish_truth(self) -> None:
        """Ground truth and clock of the step just published; in real time once its command
        is here (at the latest at the next tick), so that the fault injector they start is
        off the loop's critical path: measurement -> observers -> controller -> plant."""
        if self.truth_sent:
            return
        self.truth_sent = True
        p = self.plant
        messages.publish_joint_state(
            self.pub_truth, self.published_ns, p.q, p.qd, p.applied_torque, names=self.names
        )
        self.pub_clock.publish(cdr.encode_clock(self.published_ns))

    def publish_diagnostics(self, t) -> None:
        p = self.plant
        if p.diverged:
            level, text = DiagnosticStatus.ERROR, "diverged: integration stopped, state held"
        elif any(p.saturated):
            level, text = DiagnosticStatus.WARN, "torque saturated"
        elif self.refused_torque.total or self.refused_fault.total:
            level, text = DiagnosticStatus.WARN, "inputs refused"
        elif self.timer_gaps:
            level = DiagnosticStatus.WARN
            text = f"timer gaps: {self.timer_gaps}, longest {self.timer_gap_longest:.3f} s"
        elif self.finished:
            level, text = DiagnosticStatus.OK, f"finished: holding at t = {p.time:g} s"
        else:
            level, text = DiagnosticStatus.OK, "running"
        kv = [
            KeyValue(key="time_s", value=f"{p.time:.6f}"),
            KeyValue(key="timing", value=self.timing),
            KeyValue(key="saturated", value=str(list(p.saturated))),
            KeyValue(key="late_ticks", value=str(self.late_ticks)),
            KeyValue(key="timer_gaps", value=str(self.timer_gaps)),
            KeyValue(key="timer_gap_longest_s", value=f"{self.timer_gap_longest:.6f}"),
            KeyValue(
                key="timer_gap_at_s",
                value="" if self.timer_gap_at is None else f"{self.timer_gap_at:.6f}",
            ),
            KeyValue(key="old_torque", value=str(self.old_torque)),
            KeyValue(key="refused_torque", value=str(self.refused_torque.counts)),
            KeyValue(key="refused_fault", value=str(self.refused_fault.counts)),
            *self.callback_time.key_values(p.k),
            *self.command_latency.key_values(),
        ]
        status = DiagnosticStatus(
            level=level, name="puma_sim: plant", message=text, hardware_id="puma560_sim", values=kv
        )
        self.pub_diag.publish(DiagnosticArray(header=Header(stamp=t), status=[status]))
        if p.diverged:
            self.get_logger().error(text, throttle_duration_sec=1.0)


def main(args=None):
    return runtime.run_node(PlantNode, "puma_sim plant", args)


if __name__ == "__main__":
    sys.exit(main())
