"""The README's start by hand: five processes, one ``ros2 run`` each, in the README's order.

The plant, started last, must wait for the nodes its tick needs (observer, controller and,
with ``wait_for_fault``, the injector) and for their publishers to match every
subscription, so that step 0 reaches them and the run advances; Ctrl-C then ends every
process cleanly, without a traceback, each node sending its last refusal report.
"""

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from ftc_analysis.headless import scenario_file
from ftc_bringup.processes import NodeProcess, ros_args
from ftc_ros import instrumentation, messages, topics

from rosutil import Collector, spin_until

#: The README's order (section "Each node with ros2 run"): recorder, injector, observer,
#: controller, plant.
README_ORDER = (
    ("ftc_recording", "recorder"),
    ("fault_injector", "injector"),
    ("ftc_observers", "observer"),
    ("ftc_controller", "controller"),
    ("puma_sim", "plant"),
)


def test_readme_hand_start_of_five_processes_advances_and_step_0_reaches_everyone(
    ros_context, executor, ros_env, tmp_path
):
    import rclpy

    probe = rclpy.create_node("hand_start_probe", context=ros_context)
    clock = Collector(probe, Clock, topics.CLOCK)
    vel = Collector(probe, JointState, topics.VELOCITY_ESTIMATE)
    tau = Collector(probe, JointState, topics.TORQUE)
    diag = Collector(probe, DiagnosticArray, topics.DIAGNOSTICS)
    executor.add_node(probe)
    s = scenario_file()
    procs = []
    for pkg, exe in README_ORDER:
        params = {"output": str(tmp_path / "bag")} if exe == "recorder" else None
        args = ros_args(params, params_files=() if exe == "recorder" else (s,))
        procs.append(
            NodeProcess(pkg, exe, args, env=ros_env, log_path=tmp_path / f"{exe}.log").start()
        )
    try:
        spin_until(
            executor,
            lambda: (
                clock.msgs
                and messages.stamp_ns(clock.last.clock) >= 300_000_000
                and len(vel.msgs) >= 10
                and len(tau.msgs) >= 10
            ),  # the probe, not waited for, may match after step 0
            timeout=180,
            what="the run to reach t = 0.3 s and the probe to receive 10 ticks",
        )
        # In lockstep the plant advances past step k only with the command answering it, and
        # the controller commands only on the observer's estimate of the same step: t = 0.3 s
        # means steps 0..299 reached the observer and the controller.  What this probe, which
        # the plant does not wait for, received after it matched: every tick, in order.
        stamps = [messages.stamp_ns(m.header.stamp) for m in tau.msgs]
        first = stamps[0]
        assert stamps == [first + k * 1_000_000 for k in range(len(stamps))]  # none lost
        assert "refused" not in procs[-1].output()  # the plant applied every command
    finally:
        codes = {p.executable: p.stop() for p in reversed(procs)}  # Ctrl-C, plant first
    logs = {p.executable: p.output() for p in procs}
    assert codes == dict.fromkeys(codes, 0), logs
    for exe, log in logs.items():
        assert "Traceback" not in log and "KeyboardInterrupt" not in log, (exe, log)
    # Each graph node's refusal report went out (the last one at its clean shutdown): none.
    spin_until(executor, lambda: len(_refusals(diag)) == 4, what="refusal reports")
    assert _refusals(diag) == {
        n: (DiagnosticStatus.OK, {})
        for n in ("fault_injector", "ftc_observers", "ftc_controller", "puma_sim")
    }


def _refusals(diag) -> dict:
    out = {}
    for m in diag.msgs:
        for st in m.status:
            parsed = instrumentation.parse_refusal_status(st)
            if parsed:
                out[parsed[0]] = (st.level, parsed[1])
    return out
