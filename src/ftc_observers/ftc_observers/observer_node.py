"""observer: NN uncertainty observer, super-twisting observer and fault diagnosis as a node.

Subscribes to ``/joint_states`` (measured positions, rad) and ``/ftc_controller/torque``
(JointState effort, N·m, stamped with the measurement it answers).  Per tick publishes
``/ftc_observers/uncertainty`` (Δ̂), ``/ftc_observers/fault`` (φ̂ = z̄_eq), both
Float64MultiArray in rad/s², then ``/ftc_observers/velocity`` (JointState: position = x̂1,
velocity = x̂2, stamped t_k) last.  Diagnosis: ``/ftc_observers/fault_status`` (0/1 per
joint) and ``/ftc_observers/fault_onset`` (onset estimate in s, NaN if none), both latched,
and ``/diagnostics`` (one status per joint plus one for the node), at most every 0.1 s of
simulation time and on every change.  Service ``~/save_weights`` (std_srvs/Trigger) writes
the NN weights to ``save_weights_file``.

Timing (parameter ``timing``, docs/graph_contract.md):

* ``lockstep``: step k runs when both ``/joint_states`` t_k and the torque stamped t_{k-1}
  have arrived (in either order); the first measurement initialises (x̂1 = y_0, x̂2 = 0).
* ``realtime``: step on every new measurement with the newest torque, never waiting.

Messages whose stamp is not newer than the last one used are ignored.
"""

from __future__ import annotations

import math
import sys

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from ftc_common.timebase import seconds, tick_ns
from ftc_observers.pipeline import (
    NODE_PARAMETERS,
    PRETRAINED_WEIGHTS,
    ObserverPipeline,
    params_from_values,
)
from ftc_ros import instrumentation, messages, params, runtime, topics, validation
from puma560_model import akb_model
from puma560_model.akb_model import JOINT_NAMES

DIAG_PERIOD = 0.1  # s of simulation time between /diagnostics messages
MAX_TORQUE = 1e6  # N*m: finite but absurd commands are refused
MAX_POSITION = 1e3  # rad


class ObserverNode(Node):
    def __init__(self, **kwargs):
        super().__init__("ftc_observers", **kwargs)
        v = params.declare_table(self, NODE_PARAMETERS)
        self.timing = v["timing"]
        self.save_path = v["save_weights_file"] or v["weights_file"]
        self.save_on_exit = v["save_weights_on_exit"]
        self.params = params_from_values(v)
        self.pipe = ObserverPipeline(self.params)  # ValueError/OSError on bad values or file
        akb_model.warm_up()  # the compiled model, before the first tick
        self.tick_ns = tick_ns(v["rate"])

        self.last_ns = None  # stamp of the measurement of the last step
        self.pending = None  # (stamp, y) of a measurement waiting for its torque
        self.torque, self.torque_ns = (0.0, 0.0, 0.0), -1
        self.ignored = 0  # messages with non-newer stamps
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
        self.pub_vel = self.create_publisher(JointState, topics.VELOCITY_ESTIMATE, qos)
        self.pub_status = self.create_publisher(
            Float64MultiArray, topics.FAULT_STATUS, topics.LATCHED_QOS
        )
        self.pub_onset = self.create_publisher(
            Float64MultiArray, topics.FAULT_ONSET, topics.LATCHED_QOS
        )
        self.pub_diag = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, qos)
        self.match_report = instrumentation.MatchReport(
            self,
            self.pub_diag,
            (self.pub_unc, self.pub_fault, self.pub_vel, self.pub_status, self.pub_onset),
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
            y = validation.joint_vector(msg, "position", limit=MAX_POSITION)
        except validation.BadMessage as err:
            self.refused_meas.refuse(err)
            return
        ns = messages.stamp_ns(msg.header.stamp)
        newest = self.pending[0] if self.pending else self.last_ns
        if newest is not None and ns <= newest:
            self.ignored += 1
            return
        if self.last_ns is None:
            self.last_ns = ns
            self.publish(self.pipe.reset(y, seconds(ns)), ns)
            return
        self.pending = (ns, y)
        self.try_step()

    def on_torque(self, msg: JointState) -> None:
        try:
            tau = validation.joint_vector(msg, "effort", limit=MAX_TORQUE)
        except validation.BadMessage as err:
            self.refused_torque.refuse(err)
            return
        ns = messages.stamp_ns(msg.header.stamp)
        if ns <= self.torque_ns:
            self.ignored += 1
            return
        self.torque, self.torque_ns = tau, ns
        if self.timing == "lockstep":
            self.try_step()

    def try_step(self) -> None:
        if self.pending is None:
            return
        if self.timing == "lockstep" and self.torque_ns < self.last_ns:
            return  # the torque applied over [t_{k-1}, t_k] is not here yet
        # torque_ns > last_ns: the loop went on without this observer (it was restarted, the
        # controller held safe): the torque it waits for will never come; catch up with the
        # newest, as in real time.  In an ordinary lockstep run this never happens.
        ns, y = self.pending
        self.pending = None
        est = self.pipe.update(y, self.torque, seconds(ns))
        self.last_ns = ns
        self.steps += 1
        self.publish(est, ns)

    # --- outputs -------------------------------------------------------------------
    def publish(self, est, ns: int) -> None:
        messages.publish_array(self.pub_unc, est.delta_hat)
        messages.publish_array(self.pub_fault, est.fault_hat)
        t = seconds(ns)
        key = (est.status, self.pipe.diag.phase, est.learning)
        if key != self.last_diag_key or t - self.last_diag_t >= DIAG_PERIOD - 1e-9:
            self.publish_diagnosis(est, ns, key != self.last_diag_key)
            self.last_diag_key, self.last_diag_t = key, t
        # The velocity goes last: the controller steps on it.
        messages.publish_joint_state(self.pub_vel, ns, est.x1_hat, est.x2_hat)

    def publish_diagnosis(self, est, ns: int, changed: bool) -> None:
        diag = self.pipe.diag
        if changed:
            self.pub_status.publish(Float64MultiArray(data=[float(s) for s in est.status]))
            self.pub_onset.publish(Float64MultiArray(data=list(est.detection_time)))
        statuses = []
        for i, joint in enumerate(JOINT_NAMES):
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
        refused = self.refused_meas.total + self.refused_torque.total
        node_kv = [
            KeyValue(key="time_s", value=f"{seconds(ns):.6f}"),
            KeyValue(key="scheme", value=self.params.scheme),
            KeyValue(key="learning", value=str(est.learning)),
            KeyValue(key="steps", value=str(self.steps)),
            KeyValue(key="ignored_stale", value=str(self.ignored)),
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
