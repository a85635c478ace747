"""The plant node over real topics: rate and sim time, determinism, bad input, processes."""

import math
import subprocess

import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from ftc_bringup.processes import NodeProcess, executable_path, ros_args
from ftc_ros import messages, topics
from puma560_model.akb_model import JOINT_NAMES, gravity_torque
from puma_sim.plant_node import PlantNode

from rosutil import Collector, spin_until


class Driver:
    """Answers each measurement with gravity compensation plus a PD pull towards q_goal."""

    def __init__(self, ctx, steps, name="driver", q_goal=(0.2, 0.1, -0.3)):
        self.node = rclpy.create_node(name, context=ctx)
        self.pub = self.node.create_publisher(JointState, topics.TORQUE, topics.DATA_QOS)
        self.meas = []
        self.node.create_subscription(
            JointState, topics.JOINT_STATES, self.on_meas, topics.DATA_QOS
        )
        self.steps, self.q_goal = steps, q_goal

    def on_meas(self, msg):
        self.meas.append(msg)
        if len(self.meas) > self.steps:
            return
        g = gravity_torque(msg.position)
        tau = [g[i] + 50.0 * (self.q_goal[i] - msg.position[i]) for i in range(3)]
        self.pub.publish(JointState(header=msg.header, name=list(JOINT_NAMES), effort=tau))


def plant(ctx, **params):
    params.setdefault("start_nodes", "")  # the Driver stands in for observer and controller
    return PlantNode(
        context=ctx, parameter_overrides=[Parameter(k, value=v) for k, v in params.items()]
    )


def run_lockstep(ctx, executor, steps, **params):
    node = plant(ctx, **params)
    drv = Driver(ctx, steps)
    executor.add_node(node)
    executor.add_node(drv.node)
    spin_until(executor, lambda: len(drv.meas) > steps, timeout=30, what=f"{steps} steps")
    return node, drv


def test_lockstep_publishes_every_step_in_sim_time(ros_context, executor):
    node, drv = run_lockstep(ros_context, executor, 200, rate=500.0)
    clock = Collector(drv.node, Clock, topics.CLOCK)
    stamps = [messages.stamp_ns(m.header.stamp) for m in drv.meas]
    assert stamps[:201] == [k * 2_000_000 for k in range(201)]  # 500 Hz: 2 ms per tick
    assert all(len(m.position) == 3 and not m.velocity and not m.effort for m in drv.meas)
    assert list(drv.meas[0].name) == list(JOINT_NAMES)
    # it advances only on commands: after the driver stops answering, time stands still
    executor.spin_once(timeout_sec=0.05)
    assert node.plant.k == 200 and len(clock) == 0


def test_lockstep_runs_repeat_bit_for_bit(ros_context, executor):
    def positions():
        node, drv = run_lockstep(
            ros_context, executor, 300, noise_std=1e-4, noise_seed=3, q0=[0.1, -0.2, 0.3]
        )
        out = [tuple(m.position) for m in drv.meas[:301]]
        for n in (node, drv.node):
            executor.remove_node(n)
            n.destroy_node()
        return out

    first, second = positions(), positions()
    assert first == second
    assert len(set(first)) > 250  # the arm moved (not a trivially equal run)


def test_realtime_mode_ticks_on_wall_clock(ros_context, executor):
    node = plant(ros_context, timing="realtime", rate=200.0)
    probe = rclpy.create_node("probe", context=ros_context)
    meas = Collector(probe, JointState, topics.JOINT_STATES)
    executor.add_node(node)
    executor.add_node(probe)
    spin_until(executor, lambda: len(meas) >= 50, timeout=20, what="50 real-time ticks")
    stamps = [messages.stamp_ns(m.header.stamp) for m in meas.msgs]
    assert all(
        b - a == 5_000_000 for a, b in zip(stamps, stamps[1:], strict=False)
    )  # 200 Hz sim time
    assert node.late_ticks >= 40  # no controller: (almost) every tick was late


def test_realtime_step_applies_the_answer_to_its_measurement_or_counts_it_late(
    ros_context, executor
):
    """A responder answers every measurement k with a torque stamped t_k: step k+1 applies
    it (integrated on arrival, published at the tick), or, for a tick it missed, the one
    before, and exactly those ticks are counted late."""
    node = plant(ros_context, timing="realtime", rate=200.0)
    probe = rclpy.create_node("responder", context=ros_context)
    pub = probe.create_publisher(JointState, topics.TORQUE, topics.DATA_QOS)

    def answer(m):
        k = messages.stamp_ns(m.header.stamp) // 5_000_000
        pub.publish(
            JointState(header=m.header, name=list(JOINT_NAMES), effort=[0.01 * k, 0.0, 0.0])
        )

    probe.create_subscription(JointState, topics.JOINT_STATES, answer, topics.DATA_QOS)
    truth = Collector(probe, JointState, topics.GROUND_TRUTH)
    executor.add_node(probe)
    spin_until(executor, lambda: pub.get_subscription_count() >= 1, what="responder matched")
    executor.add_node(node)
    spin_until(executor, lambda: len(truth) >= 100, timeout=30, what="100 real-time ticks")
    late = node.late_ticks
    applied = {
        messages.stamp_ns(m.header.stamp) // 5_000_000: round(m.effort[0] / 0.01)
        for m in truth.msgs
    }
    ks = sorted(applied)[1:]
    missed = [k for k in ks if applied[k] != k - 1]
    # a missed tick holds the newest command: the answer to an earlier measurement
    assert all(applied[k] < k - 1 for k in missed)
    assert len(missed) <= late and node.published_ns // 5_000_000 >= ks[-1]
    assert len(missed) < len(ks)  # answers did arrive in time (not all held)


BAD_TORQUES = [
    ("non_finite", JointState(name=list(JOINT_NAMES), effort=[float("nan"), 0.0, 0.0])),
    ("non_finite", JointState(name=list(JOINT_NAMES), effort=[0.0, float("inf"), 0.0])),
    ("wrong_length", JointState(name=list(JOINT_NAMES), effort=[1.0, 2.0])),
    ("wrong_length", JointState(name=list(JOINT_NAMES), effort=[])),
    ("wrong_names", JointState(name=["a", "b", "c"], effort=[1.0, 2.0, 3.0])),
    ("wrong_names", JointState(name=[], effort=[1.0, 2.0, 3.0])),
    ("out_of_range", JointState(name=list(JOINT_NAMES), effort=[1e300, 0.0, 0.0])),
]
BAD_FAULTS = [
    ("non_finite", Float64MultiArray(data=[0.0, float("nan"), 0.0])),
    ("wrong_length", Float64MultiArray(data=[1.0, 2.0, 3.0, 4.0])),
    ("wrong_length", Float64MultiArray(data=[])),
    ("out_of_range", Float64MultiArray(data=[0.0, 5e3, 0.0])),
]


def test_bad_messages_are_refused_counted_and_held(ros_context, executor):
    node = plant(ros_context, q0=[0.0, 0.3, 0.2])
    drv = rclpy.create_node("bad_driver", context=ros_context)
    tpub = drv.create_publisher(JointState, topics.TORQUE, topics.DATA_QOS)
    fpub = drv.create_publisher(Float64MultiArray, topics.FAULT, topics.DATA_QOS)
    diag = Collector(drv, DiagnosticArray, topics.DIAGNOSTICS)
    meas = Collector(drv, JointState, topics.JOINT_STATES)
    executor.add_node(node)
    executor.add_node(drv)
    spin_until(executor, lambda: len(meas) == 1, what="step 0")
    good = list(gravity_torque((0.0, 0.3, 0.2)))
    fpub.publish(Float64MultiArray(data=[0.0, 1.0, 0.0]))
    spin_until(executor, lambda: node.fault == (0.0, 1.0, 0.0), what="a valid fault")
    expected = {}
    for reason, msg in BAD_TORQUES:
        msg.header.stamp = meas.last.header.stamp  # right stamp, bad content
        tpub.publish(msg)
        expected[reason] = expected.get(reason, 0) + 1
    spin_until(
        executor,
        lambda: node.refused_torque.counts == expected,
        what=f"torque refusals {expected}",
    )
    assert node.plant.k == 0 and node.torque == (0.0, 0.0, 0.0)  # held, no step taken
    expected_f = {}
    for reason, msg in BAD_FAULTS:
        fpub.publish(msg)
        expected_f[reason] = expected_f.get(reason, 0) + 1
    spin_until(
        executor,
        lambda: node.refused_fault.counts == expected_f,
        what=f"fault refusals {expected_f}",
    )
    assert node.fault == (0.0, 1.0, 0.0)  # last valid one held
    # the plant keeps running on the next valid command, with a finite state
    for k in range(5):
        tpub.publish(JointState(header=meas.last.header, name=list(JOINT_NAMES), effort=good))
        spin_until(executor, lambda: len(meas) == k + 2, what=f"step {k + 1}")
    assert node.plant.k == 5 and all(math.isfinite(x) for x in node.plant.q + node.plant.qd)
    # reordered names are accepted (values follow the names)
    tpub.publish(
        JointState(
            header=meas.last.header, name=list(reversed(JOINT_NAMES)), effort=list(reversed(good))
        )
    )
    spin_until(executor, lambda: len(meas) == 7, what="step 6")
    assert node.torque == tuple(good)
    # the refusals are reported on /diagnostics
    node.publish_diagnostics(meas.last.header.stamp)
    spin_until(
        executor,
        lambda: any("refused" in s.message for m in diag.msgs for s in m.status),
        what="refusals on /diagnostics",
    )


def test_out_of_range_parameter_is_refused_with_reason(ros_context):
    with pytest.raises(Exception, match="rate"):
        plant(ros_context, rate=1e6)
    with pytest.raises(ValueError, match="q0"):
        plant(ros_context, q0=[0.0, 0.0])
    with pytest.raises(ValueError, match="timing"):
        plant(ros_context, timing="fast")


def test_executable_resolves_through_ament_index_and_runs_as_a_process(
    ros_context, executor, ros_env, tmp_path
):
    path = executable_path("puma_sim", "plant")
    assert path.parts[-3:] == ("lib", "puma_sim", "plant")
    proc = NodeProcess(
        "puma_sim",
        "plant",
        ros_args({"rate": 250.0, "start_nodes": "none"}),
        env=ros_env,
        log_path=tmp_path / "plant.log",
    ).start()
    try:
        drv = Driver(ros_context, 100, name="process_driver")
        executor.add_node(drv.node)
        spin_until(
            executor,
            lambda: len(drv.meas) > 100,
            timeout=30,
            what="100 lockstep steps from the plant process",
        )
        stamps = [messages.stamp_ns(m.header.stamp) for m in drv.meas[:101]]
        assert stamps == [k * 4_000_000 for k in range(101)]
    finally:
        code = proc.stop()
    assert code == 0, proc.output()  # SIGINT: clean shutdown
    assert "PUMA 560 plant: 250 Hz lockstep" in proc.output()


def test_bad_parameter_process_exits_with_reason(ros_env):
    cmd = [str(executable_path("puma_sim", "plant")), *ros_args({"q0": [0.0, 1.0]})]
    out = subprocess.run(
        cmd,
        env={**__import__("os").environ, **ros_env},
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert out.returncode == 2
    assert "q0 must have 3 values" in out.stderr
    assert "Traceback" not in out.stderr
