"""observer: the fault diagnosis of the graph as a node (:mod:`ftc_observers.pipeline`).

By default (``method: robust``) an extended-state observer designed for the sensor's noise,
a network trained once on fault-free operation and a diagnosis with stated false-alarm
rates and actuator-space isolation; ``method: paper`` runs the paper's NN uncertainty
observer, super-twisting observer and fault diagnosis (docs/observers.md).

Subscribes to ``/joint_states`` (measured positions, rad) and ``/ftc_controller/torque``
(JointState effort, N·m, stamped with the measurement it answers).  Per tick publishes
``/ftc_observers/uncertainty`` (Δ̂), ``/ftc_observers/fault`` (the fault estimate φ̂: the
extended-state observer's with ``robust``, z̄_eq with ``paper``), both Float64MultiArray in
rad/s², ``/ftc_observers/torque_fault`` (the torque-space fault estimate, N·m), then
``/ftc_observers/velocity`` (JointState: position = x̂1, velocity = x̂2, stamped t_k) last.

Diagnosis, latched (transient local), each published when its content changes:

* joint view: ``/ftc_observers/fault_status`` (0/1 per joint), ``/ftc_observers/fault_onset``
  (onset estimate, s, NaN if none) and ``/ftc_observers/fault_flag_time`` (the time the
  alarm was raised, s, NaN if none), for both methods;
* actuator view: ``/ftc_observers/actuator_status`` (0/1 per actuator) and
  ``/ftc_observers/actuator_onset`` (onset estimate, s, NaN if none) of the robust method's
  actuator-space test; the paper method has no such test and publishes NaN in both.

``/diagnostics``: one status per joint, with the robust method one per actuator too, plus
one for the node, at most every 0.1 s of simulation time and on every change.  Service
``~/save_weights`` (std_srvs/Trigger) writes the NN weights to ``save_weights_file``.

The torque-space estimate is, with ``method: robust``, the statistic of its actuator-space
test (``Estimate.torque_fault_hat``: 0 until the test is armed at ``diag_startup_time``);
with ``method: paper`` it is M(x̂1)φ̂ of the same tick, computed by the pipeline.

Timing (parameter ``timing``, docs/graph_contract.md):

* ``lockstep``: step k runs when both ``/joint_states`` t_k and the torque stamped t_{k-1}
  have arrived (in either order); the first measurement initialises (x̂1 = y_0, x̂2 = 0).
* ``realtime``: step on every new measurement with the newest torque, never waiting.

Stamps follow the one rule of every receiver (:mod:`ftc_common.lockstep`): not newer than
the last on that input, or a torque stamped ahead of the newest measurement seen, refused
and counted (``/diagnostics``, ``ftc_observers: refused input``); lockstep ticks are matched
by stamp, a tick whose input never comes is given up and counted, never filled in.
"""

from __future__ import annotations

# First: Ctrl-C during the slow imports below ends the process quietly.
import ftc_ros.interrupt  # noqa: F401

# isort: split
import math
import sys

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from arm_model import dynamics as dyn
from ftc_common.lockstep import Horizon, StampGate, TickMatcher
from ftc_common.timebase import seconds, tick_ns
from ftc_observers.pipeline import (
    NODE_PARAMETERS,
    PRETRAINED_WEIGHTS,
    ObserverPipeline,
    params_from_values,
)
from ftc_observers.pipeline import (
    warm_up as pipeline_warm_up,
)
from ftc_ros import instrumentation, messages, params, runtime, topics, validation

DIAG_PERIOD = 0.1  # s of simulation time between /diagnostics messages
MAX_TORQUE = 1e6  # N*m: finite but absurd commands are refused
MAX_POSITION = 1e3  # rad


def _same(a, b) -> bool:
    """Equal value by value, NaN equal to NaN (what a latched topic last said)."""
    return b is not None and all(x == y or (x != x and y != y) for x, y in zip(a, b, strict=True))


class ObserverNode(Node):
    def __init__(self, **kwargs):
        super().__init__("ftc_observers", **kwargs)
        v = params.declare_table(self, NODE_PARAMETERS)
        self.timing = v["timing"]
        self.save_path = v["save_weights_file"] or v["weights_file"]
        self.save_on_exit = v["save_weights_on_exit"]
        self.params = params_from_values(v)
        self.pipe = ObserverPipeline(self.params)  # ValueError/OSError on bad values or file
        dyn.warm_up(self.pipe.model)  # the compiled model, before the first tick
        pipeline_warm_up(self.params)  # the compiled observer tick
        self.tick_ns = tick_ns(v["rate"])

        self.last_ns = None  # stamp of the measurement of the last step
        self.horizon = Horizon()  # newest measurement seen: the observer's view of graph time
        self.names = validation.robot_joint_names(self.params.robot)  # what JointStates name
        self.torque, self.torque_ns = (0.0,) * self.pipe.n, -1
        self.ignored = 0  # messages with non-newer stamps
        self.missed = 0  # lockstep ticks given up: an input never came (or was refused)
        self.meas_gate = StampGate()
        self.torque_gate = StampGate()
        # Lockstep: step k needs the measurement t_k and the torque t_{k-1}.
        self.matcher = TickMatcher({"y": 0, "tau": self.tick_ns})
        self.steps = 0
        self.refused_meas = validation.Refusals(self.get_logger(), topics.JOINT_STATES)
        self.refused_torque = validation.Refusals(self.get_logger(), topics.TORQUE)
        self.last_diag_t = -math.inf
        self.last_diag_key = None

        self.callback_time = instrumentation.CallbackTime()  # reported on /diagnostics
        timed = self.callback_time.wrap
        qos = topics.DATA_QOS
        self.pub_unc = self.create_publisher(Float64MultiArray, topics.UNCERTAINTY_ESTIMATE, qos)
        self.pub_fault = self.create_publisher(Float64MultiArray, topics.FAULT_ESTIMATE, qos)
        self.pub_torque_fault = self.create_publisher(
            Float64MultiArray, topics.TORQUE_FAULT_ESTIMATE, qos
        )
        self.pub_vel = self.create_publisher(JointState, topics.VELOCITY_ESTIMATE, qos)
        self.pub_status = self.create_publisher(
            Float64MultiArray, topics.FAULT_STATUS, topics.LATCHED_QOS
        )
        self.pub_onset = self.create_publisher(
            Float64MultiArray, topics.FAULT_ONSET, topics.LATCHED_QOS
        )
        self.pub_flag_time = self.create_publisher(
            Float64MultiArray, topics.FAULT_FLAG_TIME, topics.LATCHED_QOS
        )
        self.pub_actuator_status = self.create_publisher(
            Float64MultiArray, topics.ACTUATOR_STATUS, topics.LATCHED_QOS
        )
        self.pub_actuator_onset = self.create_publisher(
            Float64MultiArray, topics.ACTUATOR_ONSET, topics.LATCHED_QOS
        )
        # What each latched topic last published (it publishes again on a change only).
        self.latched = {
            pub: None
            for pub in (
                self.pub_status,
                self.pub_onset,
                self.pub_flag_time,
                self.pub_actuator_status,
                self.pub_actuator_onset,
            )
        }
        self.pub_diag = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, qos)
        self.match_report = instrumentation.MatchReport(
            self,
            self.pub_diag,
            (
                self.pub_unc,
                self.pub_fault,
                self.pub_torque_fault,
                self.pub_vel,
                *self.latched,
            ),
        )
        messages.subscribe(
            self,
            JointState,
            topics.JOINT_STATES,
            self.on_measurement,
            self.refused_meas,
            qos,
            timed,
        )
        messages.subscribe(
            self, JointState, topics.TORQUE, self.on_torque, self.refused_torque, qos, timed
        )
        self.create_service(Trigger, "~/save_weights", self.on_save_weights)
        self.refusal_report = instrumentation.RefusalReport(
            self, self.pub_diag, (self.refused_meas, self.refused_torque)
        )
        self.shutdown_hooks = (self.refusal_report.final,)  # runtime.run_nodes
        self.wait_report = instrumentation.WaitReport(
            self,
            self.pub_diag,
            lambda: self.steps,
            self.waiting_for,
            v["wait_report_after"],
        )
        p = self.params
        method = (
            f"robust (ESO bandwidths {', '.join(f'{w:.0f}' for w in self.pipe.eso_bandwidths)}"
            f" rad/s, thresholds {', '.join(f'{x:.3g}' for x in self.pipe.diag.thresholds)}"
            " rad/s^2)"
            if self.pipe.robust
            else f"paper, {p.scheme} super-twisting (alpha {p.alpha:g}, lambda {p.lam:g}, "
            f"a {p.filter_time_constant:g} s)"
        )
        self.get_logger().info(
            f"observers: {1.0 / p.tick:g} Hz {self.timing}, {method}, NN "
            + (
                f"loaded from {p.weights_file or PRETRAINED_WEIGHTS.name} (frozen)"
                if self.pipe.trained
                else f"learning {p.learning_start:g}..{p.learning_start + p.learning_duration:g} s"
            )
        )

    # --- inputs --------------------------------------------------------------------
    def on_measurement(self, msg: JointState) -> None:
        try:
            y = validation.joint_vector(msg, "position", limit=MAX_POSITION, names=self.names)
        except validation.BadMessage as err:
            self.refused_meas.refuse(err)
            return
        ns = messages.stamp_ns(msg.header.stamp)
        refusal = self.meas_gate.admit(ns)
        if refusal is not None:
            self.ignored += 1
            self.refused_meas.refuse_stamp(refusal)
            return
        self.horizon.see(ns)
        if self.last_ns is None:
            self.last_ns = ns
            self.matcher.start_after(ns)  # the first measurement initialises
            self.publish(self.pipe.reset(y, seconds(ns)), ns)
            return
        if self.timing == "lockstep":
            self.feed("y", ns, y)
        else:
            self.step(ns, y, self.torque)

    def on_torque(self, msg: JointState) -> None:
        try:
            tau = validation.joint_vector(msg, "effort", limit=MAX_TORQUE, names=self.names)
        except validation.BadMessage as err:
            self.refused_torque.refuse(err)
            return
        ns = messages.stamp_ns(msg.header.stamp)
        # Not newer than the last, or ahead of the newest measurement seen: refused.
        refusal = self.torque_gate.admit(ns, horizon_ns=self.horizon)
        if refusal is not None:
            self.ignored += refusal.reason != "future_stamp"
            self.refused_torque.refuse_stamp(refusal)
            return
        self.torque, self.torque_ns = tau, ns
        if self.timing == "lockstep":
            self.feed("tau", ns, tau)

    def feed(self, name: str, ns: int, value) -> None:
        """Lockstep: match measurement t_k with the torque t_{k-1}, then step.

        A tick whose input never came (the loop went on without this observer: it was
        restarted, the controller held safe) is given up and counted, never filled in; the
        next complete tick steps from the last estimate.  In an ordinary run this never
        happens.
        """
        ready = self.matcher.put(name, ns, value)
        if not isinstance(ready, list):
            self.ignored += 1  # its tick is done (already stepped or given up)
            return
        for match in ready:
            if match.complete:
                self.step(match.key_ns, match.values["y"], match.values["tau"])
            else:
                self.missed += 1
                self.get_logger().warning(
                    f"lockstep tick t = {seconds(match.key_ns):.3f} s given up: no "
                    + " and no ".join(
                        {"y": topics.JOINT_STATES, "tau": topics.TORQUE}[n] for n in match.missing
                    ),
                    throttle_duration_sec=1.0,
                )

    def step(self, ns: int, y, tau) -> None:
        est = self.pipe.update(y, tau, seconds(ns))
        self.last_ns = ns
        self.steps += 1
        self.publish(est, ns)

    def waiting_for(self):
        """(topic, stamp ns, text) of the input the next lockstep step waits for, or None."""
        if self.timing != "lockstep":
            return None
        wait = self.matcher.waiting()
        if wait is None or not wait[1]:
            return None
        key, missing = wait
        if "tau" in missing:
            ns = key - self.tick_ns
            return (topics.TORQUE, ns, f"{topics.TORQUE} stamped {ns} ns (t = {seconds(ns):g} s)")
        return (topics.JOINT_STATES, key, f"{topics.JOINT_STATES} stamped {key} ns")

    # --- outputs -------------------------------------------------------------------
    def flag_time(self) -> tuple:
        """Per joint the time the alarm was raised (s, NaN if none): the diagnoser's flag
        time on the node's clock (``flag_time`` is relative to the first measurement)."""
        t0 = self.pipe.t0
        return tuple(f + t0 for f in self.pipe.diag.flag_time)

    def actuator_view(self, est) -> tuple:
        """(status, onset estimate, flag time) per actuator; NaN for the paper method."""
        if not self.pipe.robust:  # no actuator-space test
            nan = (math.nan,) * self.pipe.n
            return nan, nan, nan
        t0 = self.pipe.t0
        return (
            tuple(float(s) for s in est.actuator_status),
            tuple(est.actuator_detection_time),
            tuple(f + t0 for f in self.pipe.diag.actuator_flag_time),
        )

    def publish(self, est, ns: int) -> None:
        messages.publish_array(self.pub_unc, est.delta_hat)
        messages.publish_array(self.pub_fault, est.fault_hat)
        messages.publish_array(self.pub_torque_fault, est.torque_fault_hat)
        t = seconds(ns)
        key = (est.status, est.actuator_status, self.pipe.diag.phase, est.learning)
        if key != self.last_diag_key or t - self.last_diag_t >= DIAG_PERIOD - 1e-9:
            self.publish_diagnosis(est, ns)
            self.last_diag_key, self.last_diag_t = key, t
        # The velocity goes last: the controller steps on it.
        messages.publish_joint_state(self.pub_vel, ns, est.x1_hat, est.x2_hat, names=self.names)

    def publish_latched(self, pub, values) -> None:
        """Publish ``values`` on a latched topic if they differ from what it last said."""
        values = tuple(float(v) for v in values)
        if not _same(values, self.latched[pub]):
            messages.publish_array(pub, values)  # the bytes rclpy would send, cheaper
            self.latched[pub] = values

    def publish_diagnosis(self, est, ns: int) -> None:
        diag = self.pipe.diag
        a_status, a_onset, a_flag = self.actuator_view(est)
        self.publish_latched(self.pub_status, est.status)
        self.publish_latched(self.pub_onset, est.detection_time)
        self.publish_latched(self.pub_flag_time, self.flag_time())
        self.publish_latched(self.pub_actuator_status, a_status)
        self.publish_latched(self.pub_actuator_onset, a_onset)
        statuses = []
        for i, joint in enumerate(self.names):
            if est.status[i]:
                level = DiagnosticStatus.ERROR
                text = (
                    f"fault detected: onset {est.detection_time[i]:.3f} s, estimate "
                    f"{est.fault_hat[i]:.3f} rad/s^2"
                )
            else:
                level = DiagnosticStatus.OK
                text = {
                    "startup": "starting up",
                    "calibrating": "calibrating threshold",
                    "armed": "normal",
                }[diag.phase]
                if est.learning:
                    text = "NN learning"
            kv = [
                KeyValue(key="fault_estimate", value=f"{est.fault_hat[i]:.6g}"),
                KeyValue(key="threshold", value=f"{diag.thresholds[i]:.6g}"),
                KeyValue(key="onset_s", value=f"{est.detection_time[i]:.6f}"),
                KeyValue(key="detected_at_s", value=f"{diag.flag_time[i] + self.pipe.t0:.6f}"),
                KeyValue(key="phase", value=diag.phase),
            ]
            statuses.append(
                DiagnosticStatus(
                    level=level,
                    name=f"ftc_observers: {joint} fault",
                    message=text,
                    hardware_id="puma560_sim",
                    values=kv,
                )
            )
        if self.pipe.robust:
            statuses += self.actuator_statuses(est, a_onset, a_flag)
        refused = self.refused_meas.total + self.refused_torque.total
        node_kv = [
            KeyValue(key="time_s", value=f"{seconds(ns):.6f}"),
            KeyValue(key="scheme", value=self.params.scheme),
            KeyValue(key="learning", value=str(est.learning)),
            KeyValue(key="steps", value=str(self.steps)),
            KeyValue(key="ignored_stale", value=str(self.ignored)),
            KeyValue(key="missed_ticks", value=str(self.missed)),
            KeyValue(key="refused_joint_states", value=str(self.refused_meas.counts)),
            KeyValue(key="refused_torque", value=str(self.refused_torque.counts)),
            *self.callback_time.key_values(self.steps),
        ]
        statuses.append(
            DiagnosticStatus(
                level=DiagnosticStatus.WARN if refused else DiagnosticStatus.OK,
                name="ftc_observers: observer",
                message="inputs refused" if refused else "running",
                hardware_id="puma560_sim",
                values=node_kv,
            )
        )
        msg = DiagnosticArray(status=statuses)
        msg.header.stamp = messages.stamp(ns)
        self.pub_diag.publish(msg)

    def actuator_statuses(self, est, onset, flag) -> list:
        """One status per actuator of the robust method's actuator-space test (N·m)."""
        diag, out = self.pipe.diag, []
        for i in range(self.pipe.n):
            if est.actuator_status[i]:
                level = DiagnosticStatus.ERROR
                text = (
                    f"fault detected: onset {onset[i]:.3f} s, torque estimate "
                    f"{est.torque_fault_hat[i]:.3f} N*m"
                )
            else:
                level = DiagnosticStatus.OK
                text = "starting up" if diag.phase == "startup" else "normal"
            kv = [
                KeyValue(key="torque_fault_estimate", value=f"{est.torque_fault_hat[i]:.6g}"),
                KeyValue(key="threshold", value=f"{diag.torque_thresholds[i]:.6g}"),
                KeyValue(key="onset_s", value=f"{onset[i]:.6f}"),
                KeyValue(key="detected_at_s", value=f"{flag[i]:.6f}"),
                KeyValue(key="phase", value=diag.phase),
            ]
            out.append(
                DiagnosticStatus(
                    level=level,
                    name=f"ftc_observers: actuator_{i + 1} fault",
                    message=text,
                    hardware_id="puma560_sim",
                    values=kv,
                )
            )
        return out

    # --- weights -------------------------------------------------------------------
    def save_if_asked(self) -> None:
        """At shutdown: save the NN weights when ``save_weights_on_exit`` is set."""
        if not self.save_on_exit:
            return
        try:
            # The context may be shut down already (signal): print rather than log.
            print(
                f"ftc_observers observer: weights saved to {self.save_weights()}", file=sys.stderr
            )
        except (ValueError, OSError) as err:
            print(f"ftc_observers observer: could not save weights: {err}", file=sys.stderr)

    def save_weights(self) -> str:
        if not self.save_path:
            raise ValueError("no save_weights_file (or weights_file) set")
        self.pipe.save_weights(self.save_path)
        return self.save_path

    def on_save_weights(self, request, response):
        try:
            path = self.save_weights()
        except (ValueError, OSError) as err:
            response.success, response.message = False, str(err)
        else:
            response.success = True
            response.message = f"saved to {path}" + (
                " (still learning)" if self.pipe.learning else ""
            )
        return response


def main(args=None):
    return runtime.run_node(
        ObserverNode, "ftc_observers observer", args, on_exit=ObserverNode.save_if_asked
    )


if __name__ == "__main__":
    sys.exit(main())
