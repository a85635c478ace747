"""controller: the fault tolerant control law (eq. 24-26) as a ROS 2 node.

Subscribes to ``/joint_states`` (measured q), ``/ftc_observers/velocity`` (x1_hat, x2_hat,
stamped t_k), ``/ftc_observers/uncertainty`` (Delta_hat) and ``/ftc_observers/fault``
(phi_hat).  Publishes ``/ftc_controller/reference`` (q_d, qd_d, effort = qdd_d) and then
``/ftc_controller/torque`` (effort = tau_k in N*m, stamped t_k, the measurement it
answers), and ``/diagnostics`` (10 Hz of simulation time, and at once on a state change).

A measurement t_k is answered with the law when its estimates are here: the velocity
stamped t_k and one uncertainty and one fault message since the last command
(docs/graph_contract.md, lockstep step 3).  Missing estimates (parameters
``stale_ticks`` = N, ``stale_timeout`` = T):

* a measurement counts as a *missed tick* when a newer measurement arrives before its
  estimates (real time: the plant keeps ticking), or when it has waited T s of wall
  time (lockstep: the plant waits for this torque, so simulation time stands still);
  a timed-out measurement is answered with the newest estimates, at most N ticks old;
* from the N-th consecutive missed tick on, the controller is in *safe hold*
  (:class:`ftc_controller.law.SafeHold`): every measurement is answered at once with
  PD + gravity compensation about the position where the hold began, and
  ``/diagnostics`` says so (level ERROR);
* fresh estimates for the newest measurement end the hold: the reference blends back
  to q_d(t) over ``resume_blend`` s and ``/diagnostics`` returns to OK.

The decisions are :class:`ftc_controller.supervisor.Supervisor`'s (ROS-free, tested on
its own); this node checks the inputs, feeds it the events and carries out its actions.
Every stamp is checked against the newest measurement (:mod:`ftc_common.lockstep`): a
velocity estimate stamped ahead of it is refused.  The node never reads the plant's true
state.
"""

from __future__ import annotations

# First: Ctrl-C during the slow imports below ends the process quietly.
import ftc_ros.interrupt  # noqa: F401

# isort: split
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory

from arm_model import dynamics as dyn
from ftc_common.lockstep import Horizon, StampGate
from ftc_common.timebase import seconds
from ftc_controller import joint_trajectory as jt
from ftc_controller.law import NODE_PARAMETERS, FTCController, SafeHold, params_from_values
from ftc_controller.law import warm_up as law_warm_up
from ftc_controller.supervisor import ANSWER, HOLDING, SAFE, TRACKING, Supervisor
from ftc_ros import instrumentation, messages, params, runtime, topics, validation

#: The trajectory input, the joint_trajectory_controller's topic (``~/joint_trajectory``).
TRAJECTORY_TOPIC = "~/joint_trajectory"
#: The status of the trajectory input on /diagnostics: one per event.
TRAJECTORY_STATUS = "ftc_controller: trajectory"
#: Events and their levels: accepted (waiting for its start), active (took effect at the
#: tick ``tick_ns``), done (the reference reached the last point), refused, superseded
#: (replaced by a newer one before it took effect).
EVENT_LEVEL = {
    "accepted": DiagnosticStatus.OK,
    "active": DiagnosticStatus.OK,
    "done": DiagnosticStatus.OK,
    "refused": DiagnosticStatus.WARN,
    "superseded": DiagnosticStatus.WARN,
}
__all__ = ["ControllerNode", "HOLDING", "SAFE", "TRACKING"]


class ControllerNode(Node):
    def __init__(self, **kwargs):
        super().__init__("ftc_controller", **kwargs)
        v = params.declare_table(self, NODE_PARAMETERS)
        self.params = params_from_values(v)
        self.law = FTCController(self.params)  # raises ValueError naming a bad parameter
        self.hold = SafeHold(self.params)
        dyn.warm_up(self.law.model)  # the compiled model, before the first tick
        law_warm_up(self.params)  # the compiled law and reference
        self.stale_ticks = v["stale_ticks"]
        self.stale_timeout = v["stale_timeout"]
        self.gap_limit = v["gap_limit"]
        self.prev_meas = None  # (stamp ns, monotonic s) of the newest measurement
        self.gap_longest = 0.0
        self.max_estimate = v["max_estimate"]
        self.diag_period = v["diagnostics_period"]

        self.sup = Supervisor(self.stale_ticks, self.stale_timeout)
        # Newest measurement; newest valid estimates.
        self._zero = (0.0,) * self.law.n
        self.names = validation.joint_names(self.law.names)  # what JointStates name
        self.y, self.x2, self.delta, self.fault = None, self._zero, self._zero, self._zero
        self.horizon = Horizon()  # the controller's view of graph time
        self.meas_gate, self.vel_gate = StampGate(), StampGate()
        self.saturated = (False,) * self.law.n
        self.last_diag_t = None
        self._diag_state = TRACKING  # the state the last diagnostics reported
        self.refused = {
            t: validation.Refusals(self.get_logger(), t)
            for t in (
                topics.JOINT_STATES,
                topics.VELOCITY_ESTIMATE,
                topics.UNCERTAINTY_ESTIMATE,
                topics.FAULT_ESTIMATE,
            )
        }
        self.old_stamps = 0

        self.callback_time = instrumentation.CallbackTime()  # reported on /diagnostics
        timed = self.callback_time.wrap
        qos = topics.DATA_QOS
        self.pub_tau = self.create_publisher(JointState, topics.TORQUE, qos)
        self.pub_ref = self.create_publisher(JointState, topics.REFERENCE, qos)
        self.pub_diag = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, qos)
        self.match_report = instrumentation.MatchReport(
            self, self.pub_diag, (self.pub_tau, self.pub_ref)
        )
        for msg_type, topic, callback in (
            (JointState, topics.JOINT_STATES, self.on_measurement),
            (JointState, topics.VELOCITY_ESTIMATE, self.on_velocity),
            (Float64MultiArray, topics.UNCERTAINTY_ESTIMATE, self.on_uncertainty),
            (Float64MultiArray, topics.FAULT_ESTIMATE, self.on_fault),
        ):
            messages.subscribe(self, msg_type, topic, callback, self.refused[topic], qos, timed)
        for refusals in self.refused.values():
            refusals.on_sender_change.append(self.on_sender_change)
        # A user's input, as the JTC's: any publisher, reliable, the last 10 kept.
        self.trajectory_counts = dict.fromkeys(EVENT_LEVEL, 0)
        self.create_subscription(JointTrajectory, TRAJECTORY_TOPIC, timed(self.on_trajectory), 10)
        self._report_events()
        self.refusal_report = instrumentation.RefusalReport(
            self, self.pub_diag, self.refused.values()
        )
        self.shutdown_hooks = (self.refusal_report.final,)  # runtime.run_nodes
        self.wait_report = instrumentation.WaitReport(
            self,
            self.pub_diag,
            lambda: self.sup.commands,
            self.waiting_for,
            v["wait_report_after"],
        )
        if self.stale_timeout > 0.0:
            # Steady wall clock: in lockstep simulation time stops when the estimates do.
            self.create_timer(
                min(self.stale_timeout / 4.0, 0.05),
                timed(self.on_timer),
                clock=Clock(clock_type=ClockType.STEADY_TIME),
            )
        p = self.params
        self.get_logger().info(
            f"controller: mode {p.mode}, K_P {list(p.kp)}, K_V {list(p.kv)}, safe hold after "
            f"{self.stale_ticks} missed ticks (wall timeout {self.stale_timeout:g} s)"
        )

    # --- the supervisor's state, by name (diagnostics, tests) ------------------------------
    state = property(lambda self: self.sup.state)
    y_ns = property(lambda self: -1 if self.sup.y_ns is None else self.sup.y_ns)
    vel_ns = property(lambda self: self.sup.vel_ns)
    n_unc = property(lambda self: self.sup.n_unc)
    n_fault = property(lambda self: self.sup.n_fault)
    missed = property(lambda self: self.sup.missed)
    missed_total = property(lambda self: self.sup.missed_total)
    safe_entries = property(lambda self: self.sup.safe_entries)
    commands = property(lambda self: self.sup.commands)
    answered = property(lambda self: self.sup.answered)

    # --- inputs --------------------------------------------------------------------------
    def _admit(self, topic: str, gate: StampGate, ns: int, horizon=None) -> bool:
        refusal = gate.admit(ns, horizon)
        if refusal is None:
            return True
        if refusal.reason != "future_stamp":
            self.old_stamps += 1
        self.refused[topic].refuse_stamp(refusal)
        return False

    def on_measurement(self, msg: JointState) -> None:
        try:
            y = validation.joint_vector(msg, "position", names=self.names)
        except validation.BadMessage as err:
            self.refused[topics.JOINT_STATES].refuse(err)
            return
        ns = messages.stamp_ns(msg.header.stamp)
        if not self._admit(topics.JOINT_STATES, self.meas_gate, ns):
            return
        self.horizon.see(ns)
        self.y = y
        self.hold.update(seconds(ns), y)
        now = time.monotonic()
        if self.gap_limit > 0.0:
            self._check_gap(ns, now)
        self._do(self.sup.measurement(ns, now))

    def _check_gap(self, ns: int, now: float) -> None:
        """Real time: the measurement came later than its stamp says after the one before
        by more than ``gap_limit``: the ticks in between count as missed ticks."""
        prev, self.prev_meas = self.prev_meas, (ns, now)
        if prev is None or ns <= prev[0]:
            return
        step = (ns - prev[0]) * 1e-9
        late = now - prev[1] - step
        if late <= self.gap_limit:
            return
        ticks = max(1, round(late / step))
        self.gap_longest = max(self.gap_longest, late)
        self.sup.gap(ticks)
        self.get_logger().warning(
            f"measurement t = {seconds(ns):.3f} s came {late:.3f} s late (wall): a gap in real "
            f"time, counted as {ticks} missed ticks"
        )

    def on_sender_change(self) -> None:
        """An input's foreign publishers changed; an untrusted input: the safe hold for good."""
        untrusted = [t for t, r in self.refused.items() if r.guard and r.guard.untrusted]
        if untrusted and not self.sup.untrusted:
            self.get_logger().error(
                f"untrusted input {', '.join(untrusted)}: safe hold from now on"
            )
            self._do(self.sup.distrust())
            self.publish_diagnostics(seconds(max(self.y_ns, 0)))

    def on_velocity(self, msg: JointState) -> None:
        try:
            lim, names = self.max_estimate, self.names
            validation.joint_vector(msg, "position", limit=lim, names=names)
            x2 = validation.joint_vector(msg, "velocity", limit=lim, names=names)
        except validation.BadMessage as err:
            self.refused[topics.VELOCITY_ESTIMATE].refuse(err)
            return
        ns = messages.stamp_ns(msg.header.stamp)
        if not self._admit(topics.VELOCITY_ESTIMATE, self.vel_gate, ns, self.horizon):
            return
        self.x2 = x2
        self._do(self.sup.velocity(ns))

    def on_uncertainty(self, msg: Float64MultiArray) -> None:
        try:
            self.delta = validation.array_vector(msg, limit=self.max_estimate, n=self.law.n)
        except validation.BadMessage as err:
            self.refused[topics.UNCERTAINTY_ESTIMATE].refuse(err)
            return
        self._do(self.sup.uncertainty())

    def on_fault(self, msg: Float64MultiArray) -> None:
        try:
            self.fault = validation.array_vector(msg, limit=self.max_estimate, n=self.law.n)
        except validation.BadMessage as err:
            self.refused[topics.FAULT_ESTIMATE].refuse(err)
            return
        self._do(self.sup.fault())

    def on_trajectory(self, msg: JointTrajectory) -> None:
        """A trajectory replaces the rest of the current reference from its start (its
        stamp; zero: the next tick); no points: stop at the current reference position;
        refused: nothing changes (docs/graph_contract.md, "Trajectory input")."""
        names, tfs, pos, vel, acc, stamp = jt.message_fields(msg)
        dig = jt.digest(names, tfs, pos, vel, acc, stamp)
        pts = tfs
        start = None if stamp == 0 else seconds(stamp)
        if not pts:
            self.law.source.submit(None, dig, start)
            self._event("accepted", dig, "stop: hold the current reference position", start)
        else:
            try:
                traj = jt.check(jt.from_points(names, tfs, pos, vel, acc), self.law.names,
                                self.params.limits)  # fmt: skip
            except (jt.Refused, ValueError) as err:
                self._event("refused", dig, validation.shorten(str(err)), start)
            else:
                self.law.source.submit(traj, dig, start)
                self._event(
                    "accepted", dig, f"{len(pts)} points, {jt.INTERPOLATION[traj.mode]}, "
                    f"{traj.duration:g} s", start,
                )  # fmt: skip
        self._report_events()

    def _report_events(self, tick_ns: int | None = None) -> None:
        """Publish what the reference source did (activations, completions, refusals)."""
        events, self.law.source.events = self.law.source.events, []
        for kind, dig, _t, detail in events:
            start = None
            if kind == "active":
                start = self.law.source.active.start
            self._event(kind, dig, detail, start, tick_ns)

    def _event(self, kind: str, dig: str, detail: str, start=None, tick_ns=None) -> None:
        self.trajectory_counts[kind] += 1
        text = f"trajectory {dig} {kind}: {detail}"
        if kind in ("refused", "superseded"):
            self.get_logger().warning(text, throttle_duration_sec=0.2)
        else:
            self.get_logger().info(text)
        kv = [
            KeyValue(key="event", value=kind),
            KeyValue(key="digest", value=dig),
            KeyValue(key="detail", value=detail),
            # repr: the start's float exactly (a replay takes it as the node did).
            KeyValue(key="start_s", value="" if start is None else repr(float(start))),
            KeyValue(key="tick_ns", value="" if tick_ns is None else str(tick_ns)),
            *(KeyValue(key=f"{k}_count", value=str(v)) for k, v in self.trajectory_counts.items()),
        ]
        status = DiagnosticStatus(level=EVENT_LEVEL[kind], name=TRAJECTORY_STATUS,
                                  message=text, hardware_id="puma560_sim", values=kv)  # fmt: skip
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = messages.stamp(max(self.y_ns, 0))
        self.pub_diag.publish(msg)

    def on_timer(self) -> None:
        actions = self.sup.timer(time.monotonic())
        if actions:
            self.get_logger().warning(
                f"no estimates for t = {seconds(self.y_ns):.3f} s after {self.stale_timeout:g} s "
                f"(wall); {self.missed} consecutive missed ticks",
                throttle_duration_sec=1.0,
            )
        self._do(actions)

    def waiting_for(self):
        """(topic, stamp ns, text) of the estimate the newest measurement waits for, or None."""
        missing = self.sup.waiting_for()
        if not missing:
            return None
        topic = {
            "velocity": topics.VELOCITY_ESTIMATE,
            "uncertainty": topics.UNCERTAINTY_ESTIMATE,
            "fault": topics.FAULT_ESTIMATE,
        }[missing[0]]
        ns = self.y_ns
        text = f"{topic} for the measurement stamped {ns} ns (t = {seconds(ns):g} s)"
        return (topic, ns, text)

    # --- carrying out the supervisor's actions -------------------------------------------
    def _do(self, actions) -> None:
        for action in actions:
            if action.kind == ANSWER:
                self._answer(action)
            else:
                self._resume()

    def _resume(self) -> None:
        t = seconds(self.y_ns)
        self.law.resume_from(t, self.hold.q_hold)
        self.hold.release()
        self.get_logger().info(
            f"estimates are back at t = {t:.3f} s: leaving the safe hold, "
            f"blending to the reference over {self.params.resume_blend:g} s"
        )
        self._state_changed(t, True)

    def _answer(self, action) -> None:
        t = seconds(self.y_ns)
        if action.mode == SAFE:
            if action.engage:
                self.hold.engage(self.y)
                why = (
                    "an input untrusted"
                    if self.sup.untrusted
                    else f"estimates stale for {self.missed} ticks"
                )
                self.get_logger().error(
                    f"{why} at t = {t:.3f} s: safe hold at q = {[round(x, 4) for x in self.y]} rad"
                )
            tau = self.hold.torque(self.y)
            ref, saturated = (self.hold.q_hold, self._zero, self._zero), self.hold.saturated
        else:
            tau = self.law.torque(t, self.y, (self.x2, self.delta, self.fault))
            ref, saturated = self.law.reference, self.law.saturated
        # The torque first: the plant (and the injector) wait for it.
        messages.publish_joint_state(self.pub_tau, self.y_ns, effort=tau, names=self.names)
        messages.publish_joint_state(self.pub_ref, self.y_ns, *ref, names=self.names)
        if self.law.source.events:
            self._report_events(self.y_ns)
        changed = self._diag_state != self.state
        self.saturated = saturated
        self._state_changed(t, changed)

    # --- diagnostics ---------------------------------------------------------------------
    def _state_changed(self, t: float, changed: bool) -> None:
        if changed or self.last_diag_t is None or t - self.last_diag_t >= self.diag_period - 1e-9:
            self.publish_diagnostics(t)

    def publish_diagnostics(self, t: float) -> None:
        self.last_diag_t = t
        self._diag_state = self.state
        sat = self.saturated
        if self.state == SAFE and self.sup.untrusted:
            level = DiagnosticStatus.ERROR
            text = "safe hold: an input is untrusted (a foreign publisher)"
        elif self.state == SAFE:
            level = DiagnosticStatus.ERROR
            text = f"safe hold: estimates stale for {self.missed} ticks"
        elif self.state == HOLDING:
            level, text = (
                DiagnosticStatus.WARN,
                f"estimates late ({self.missed} ticks): newest used",
            )
        elif any(sat):
            level, text = DiagnosticStatus.WARN, "tracking, torque saturated"
        else:
            level, text = DiagnosticStatus.OK, f"tracking ({self.params.mode})"
        kv = [
            KeyValue(key="time_s", value=f"{t:.6f}"),
            KeyValue(key="state", value=self.state),
            KeyValue(key="mode", value=self.params.mode),
            KeyValue(key="missed_ticks", value=str(self.missed)),
            KeyValue(key="stale_ticks", value=str(self.stale_ticks)),
            KeyValue(key="missed_total", value=str(self.missed_total)),
            KeyValue(key="safe_entries", value=str(self.safe_entries)),
            KeyValue(key="commands", value=str(self.commands)),
            KeyValue(key="saturated", value=str(list(sat))),
            KeyValue(key="saturation_counts", value=str(self.law.saturation_counts)),
            KeyValue(key="old_stamps", value=str(self.old_stamps)),
            KeyValue(key="gaps", value=str(self.sup.gaps)),
            KeyValue(key="gap_longest_s", value=f"{self.gap_longest:.6f}"),
            KeyValue(
                key="refused", value=str({k: r.counts for k, r in self.refused.items() if r.total})
            ),
            *self.callback_time.key_values(self.commands),
        ]
        status = DiagnosticStatus(
            level=level,
            name="ftc_controller: controller",
            message=text,
            hardware_id="puma560_sim",
            values=kv,
        )
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = messages.stamp(max(self.y_ns, 0))
        self.pub_diag.publish(msg)


def main(args=None):
    return runtime.run_node(ControllerNode, "ftc_controller controller", args)


if __name__ == "__main__":
    sys.exit(main())
