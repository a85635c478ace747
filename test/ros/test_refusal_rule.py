"""One rule for every receiver: bad stamps and bad faults refused, counted and reported on
/diagnostics; lockstep never stalls on a refused fault and says what it waits for."""

import math
import os
import subprocess
import sys

import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from hypothesis import given, settings
from hypothesis import strategies as st
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from fault_injector.faults import FaultSpec
from fault_injector.injector import FaultInjector
from fault_injector.injector_node import FaultInjectorNode
from ftc_common.lockstep import WAIT_REPORT_AFTER
from ftc_controller.controller_node import ControllerNode
from ftc_observers.observer_node import ObserverNode
from ftc_ros import instrumentation, messages, topics, validation
from puma560_model.akb_model import JOINT_NAMES, inertia_matrix
from puma560_model.limits import MIN_INERTIA_EIGENVALUE
from puma_sim.plant_node import PlantNode

from rosutil import Collector, spin_until

FAR_FUTURE_NS = (2**31 - 1) * 1_000_000_000  # 2^31 - 1 s


# --- the refusal status: builder and parser (the runner parses exactly this) -----------------
def test_refusal_status_contract_and_parser_round_trip():
    counts = {("/ftc_controller/torque", "future_stamp"): 3, ("/joint_states", "malformed"): 1}
    status = instrumentation.refusal_status("ftc_observers", counts)
    assert status.name == "ftc_observers: refused input"
    assert status.level == DiagnosticStatus.WARN
    assert {kv.key: kv.value for kv in status.values} == {
        "/ftc_controller/torque: future_stamp": "3",
        "/joint_states: malformed": "1",
    }
    assert instrumentation.parse_refusal_status(status) == ("ftc_observers", counts)
    ok = instrumentation.refusal_status("puma_sim", {})
    assert ok.level == DiagnosticStatus.OK and not ok.values
    assert instrumentation.parse_refusal_status(ok) == ("puma_sim", {})
    assert instrumentation.parse_refusal_status(DiagnosticStatus(name="puma_sim: plant")) is None
    bad = DiagnosticStatus(
        name="x: refused input", values=[KeyValue(key="/t: reason", value="many")]
    )
    with pytest.raises(ValueError):
        instrumentation.parse_refusal_status(bad)


def test_a_refusal_never_echoes_a_huge_value_whole():
    msg = JointState(name=["x" * 1_000_000, "joint_2", "joint_3"], effort=[0.0] * 3)
    with pytest.raises(validation.BadMessage) as err:
        validation.joint_vector(msg, "effort")
    assert err.value.reason == "wrong_names"
    assert len(str(err.value)) < 500 and "1000" in str(err.value)  # says how long it was


# --- limits agreed across the graph -------------------------------------------------------
def test_smallest_inertia_eigenvalue_bound_holds_over_the_workspace():
    import numpy as np

    grid = np.linspace(-math.pi, math.pi, 61)
    low = min(np.linalg.eigvalsh(inertia_matrix((0.0, a, b))).min() for a in grid for b in grid)
    assert MIN_INERTIA_EIGENVALUE <= low < MIN_INERTIA_EIGENVALUE * 1.01


def test_oversized_torque_bias_is_refused_by_the_core_with_the_reason():
    inj = FaultInjector(max_fault=1000.0)
    spec = FaultSpec(shape="torque_bias", joints=(3,), magnitude=(0.0, 0.0, 2000.0))
    with pytest.raises(ValueError, match="max_fault"):
        inj.arm(spec, now=0.0)
    assert inj.state == "idle"


@settings(max_examples=200, deadline=None)
@given(
    st.lists(st.floats(-3000.0, 3000.0), min_size=3, max_size=3),
    st.lists(st.floats(-math.pi, math.pi), min_size=3, max_size=3),
    st.sampled_from(["torque_bias", "loss_of_effectiveness"]),
    st.lists(st.floats(-500.0, 500.0), min_size=3, max_size=3),
)
def test_a_torque_fault_the_injector_accepts_is_one_the_plant_applies(mag, q, shape, tau):
    if shape == "loss_of_effectiveness":
        mag = [min(abs(m) / 3000.0, 1.0) for m in mag]
    inj = FaultInjector(max_fault=100.0)  # a tight bound, so that both outcomes occur
    try:
        inj.arm(FaultSpec(shape=shape, joints=(1, 2, 3), magnitude=tuple(mag)), now=0.0)
    except ValueError as err:
        assert "max_fault" in str(err)
        return
    acc = inj.acceleration(0.0, tuple(q), (0.0, 0.0, 0.0), tuple(tau))
    assert max(abs(a) for a in acc) <= 100.0  # what the plant (max_fault 100) accepts


def _call(executor, node, srv_type, name, request=None):
    client = node.create_client(srv_type, name)
    assert client.wait_for_service(timeout_sec=10.0)
    future = client.call_async(request or srv_type.Request())
    spin_until(executor, future.done, what=name)
    return future.result()


def test_oversized_bias_refused_at_inject(ros_context, executor):
    inj = FaultInjectorNode(
        context=ros_context,
        parameter_overrides=[
            Parameter("fault.shape", value="torque_bias"),
            Parameter("fault.joints", value=[3]),
            Parameter("fault.magnitude", value=[0.0, 0.0, 2000.0]),
        ],
    )
    caller = rclpy.create_node("inject_caller", context=ros_context)
    executor.add_node(inj)
    executor.add_node(caller)
    answer = _call(executor, caller, Trigger, "/fault_injector/inject")
    assert answer.success is False and "max_fault" in answer.message, answer.message
    assert inj.core.state == "idle"
    # within the bound it is accepted, and the plant will apply it
    from rcl_interfaces.srv import SetParameters

    req = SetParameters.Request(
        parameters=[Parameter("fault.magnitude", value=[0.0, 0.0, 900.0]).to_parameter_msg()]
    )
    assert (
        _call(executor, caller, SetParameters, "/fault_injector/set_parameters", req)
        .results[0]
        .successful
    )
    answer = _call(executor, caller, Trigger, "/fault_injector/inject")
    assert answer.success, answer.message


# --- the plant: a refused fault does not stall lockstep; a wait is reported -------------------
def _js(ns, **fields):
    msg = JointState(name=list(JOINT_NAMES), **fields)
    msg.header.stamp = messages.stamp(ns)
    return msg


def test_refused_fault_message_does_not_stall_lockstep(ros_context, executor):
    plant = PlantNode(
        context=ros_context,
        parameter_overrides=[
            Parameter("wait_for_fault", value=True),
            Parameter("start_nodes", value=""),
        ],
    )
    drv = rclpy.create_node("fault_driver", context=ros_context)
    pub_tau = drv.create_publisher(JointState, topics.TORQUE, topics.DATA_QOS)
    pub_fault = drv.create_publisher(Float64MultiArray, topics.FAULT, topics.DATA_QOS)
    meas = Collector(drv, JointState, topics.JOINT_STATES)
    executor.add_node(plant)
    executor.add_node(drv)
    spin_until(executor, lambda: len(meas) >= 1, what="step 0")
    faults = [[0.0, 1.0, 0.0], [5e3, 0.0, 0.0], [0.0, 2.0, 0.0]]  # the second above max_fault
    for k, fault in enumerate(faults):
        pub_fault.publish(Float64MultiArray(data=fault))
        pub_tau.publish(_js(k * plant.tick_ns, effort=[0.0, 0.0, 0.0]))
        spin_until(executor, lambda k=k: len(meas) >= k + 2, what=f"step {k + 1}")
        if k == 1:
            assert plant.fault == (0.0, 1.0, 0.0)  # the last valid fault held
    assert plant.refused_fault.counts == {"out_of_range": 1}
    assert plant.plant.k == 3 and plant.fault == (0.0, 2.0, 0.0)


def test_lockstep_wait_is_reported_with_topic_and_stamp(ros_context, executor):
    plant = PlantNode(
        context=ros_context,
        parameter_overrides=[
            Parameter("start_nodes", value=""),
            Parameter(WAIT_REPORT_AFTER.name, value=0.3),
        ],
    )
    obs = ObserverNode(
        context=ros_context,
        parameter_overrides=[Parameter(WAIT_REPORT_AFTER.name, value=0.3)],
    )
    probe = rclpy.create_node("wait_probe", context=ros_context)
    diag = Collector(probe, DiagnosticArray, topics.DIAGNOSTICS)
    pub_meas = probe.create_publisher(JointState, "/probe/joint_states", topics.DATA_QOS)
    for n in (plant, obs, probe):
        executor.add_node(n)

    def waits():
        return {
            s.name: {kv.key: kv.value for kv in s.values}
            for m in diag.msgs
            for s in m.status
            if s.name.endswith(": lockstep wait") and s.level == DiagnosticStatus.WARN
        }

    # The plant published step 0 and waits for its command; nobody answers.
    spin_until(executor, lambda: "puma_sim: lockstep wait" in waits(), what="plant's wait")
    w = waits()["puma_sim: lockstep wait"]
    assert w["topic"] == topics.TORQUE and w["stamp_ns"] == "0" and float(w["waited_s"]) >= 0.3
    # The observer stepped t_0 and holds t_1, waiting for the torque stamped t_0.
    spin_until(executor, lambda: obs.steps == 0 and obs.last_ns == 0, what="observer reset")
    obs.on_measurement(_js(plant.tick_ns, position=[0.0, 0.0, 0.0]))
    spin_until(executor, lambda: "ftc_observers: lockstep wait" in waits(), what="observer wait")
    w = waits()["ftc_observers: lockstep wait"]
    assert w["topic"] == topics.TORQUE and w["stamp_ns"] == "0"
    del pub_meas


# --- a future-stamped torque against a running graph ---------------------------------------------
DURATION = 0.4  # s simulated


def _graph(ctx, rogue_at=None):
    """The four graph nodes in-process (lockstep, a fault at 0.2 s); with ``rogue_at`` (s),
    one valid-looking torque stamped 2^31 - 1 s is sent once the plant passes that time, by a
    second writer of the controller's own node name: what the stamp rule alone must refuse (a
    publisher of another name is refused before its stamp is read: test_senders.py,
    test_foreign_publishers.py).  Returns (torques by stamp, refusal counts by node)."""
    ex = SingleThreadedExecutor(context=ctx)
    common = [Parameter("rate", value=1000.0)]
    nodes = [
        PlantNode(
            context=ctx,
            parameter_overrides=common
            + [Parameter("duration", value=DURATION), Parameter("wait_for_fault", value=True)],
        ),
        FaultInjectorNode(
            context=ctx,
            parameter_overrides=[
                Parameter("arm_on_start", value=True),
                Parameter("fault.joints", value=[2, 3]),
                Parameter("fault.onset", value=0.2),
            ],
        ),
        ObserverNode(context=ctx, parameter_overrides=common),
        ControllerNode(context=ctx, parameter_overrides=[Parameter("stale_timeout", value=0.0)]),
    ]
    probe = rclpy.create_node("rogue", context=ctx)
    torques = Collector(probe, JointState, topics.TORQUE)
    diag = Collector(probe, DiagnosticArray, topics.DIAGNOSTICS)
    rogue = nodes[3].create_publisher(JointState, topics.TORQUE, topics.DATA_QOS)
    for n in nodes + [probe]:
        ex.add_node(n)
    plant = nodes[0]
    try:
        if rogue_at is not None:
            spin_until(ex, lambda: plant.plant.time >= rogue_at, timeout=60, what="rogue time")
            rogue.publish(_js(FAR_FUTURE_NS, effort=[50.0, -80.0, 30.0]))
        spin_until(ex, lambda: plant.finished, timeout=120, what=f"{DURATION} s simulated")
        for n in nodes:
            n.refusal_report.send()

        def refusals():
            out = {}
            for m in diag.msgs:
                for s in m.status:
                    parsed = instrumentation.parse_refusal_status(s)
                    if parsed:
                        out[parsed[0]] = parsed[1]
            return out

        last = round(DURATION * 1000) * 1_000_000  # the command answering the last step

        spin_until(
            ex,
            lambda: (
                len(refusals()) == 4
                and any(messages.stamp_ns(m.header.stamp) == last for m in torques.msgs)
            ),
            what="refusal reports of the four nodes, the last command",
        )
        by_stamp = {
            messages.stamp_ns(m.header.stamp): tuple(m.effort)
            for m in torques.msgs
            if messages.stamp_ns(m.header.stamp) != FAR_FUTURE_NS
        }
        return by_stamp, refusals()
    finally:
        for n in nodes + [probe]:
            ex.remove_node(n)
            n.destroy_node()
        ex.shutdown()


def test_future_stamped_torque_is_refused_by_every_receiver_and_changes_nothing(ros_context):
    clean, clean_refusals = _graph(ros_context)
    assert all(counts == {} for counts in clean_refusals.values()), clean_refusals
    hit, refusals = _graph(ros_context, rogue_at=0.1)
    # The run completes with the true figures: every command bit for bit as without it.
    assert len(clean) == round(DURATION * 1000) + 1
    assert hit == clean
    one = {("/ftc_controller/torque", "future_stamp"): 1}
    assert refusals == {
        "puma_sim": one,
        "ftc_observers": one,
        "fault_injector": one,
        "ftc_controller": {},  # it does not subscribe to the torque
    }


# --- the command-line tool where a user types it ---------------------------------------------
def test_inject_fault_is_on_path_and_explains_the_domain():
    import shutil

    exe = shutil.which("inject_fault")
    assert exe and exe.endswith(os.path.join("fault_injector", "bin", "inject_fault")), exe
    out = subprocess.run([exe, "--help"], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0 and "ROS_DOMAIN_ID" in out.stdout


def test_inject_fault_time_out_names_the_likely_cause():
    from conftest import DOMAIN_ID

    from ftc_common.exit_codes import EXIT_UNREACHABLE

    env = {**os.environ, "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    out = subprocess.run(
        [sys.executable, "-m", "fault_injector.cli", "--timeout", "0.5", "--node", "/nobody"],
        capture_output=True,
        text=True,
        timeout=60,
        env=env,
    )
    assert out.returncode == EXIT_UNREACHABLE
    assert f"no injector /nobody answered on ROS_DOMAIN_ID={DOMAIN_ID}" in out.stderr
    assert "Traceback" not in out.stderr, out.stderr
