"""A diverging plant, a dying observer, a killed recorder, two graphs.

Real node processes (resolved through the ament index), lockstep, polling with timeouts.
"""

import math
import os
import re
import signal
import subprocess
import sys
import time

import pytest
import rclpy
import yaml
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from ftc_bringup.graph import EDGES, NODES
from ftc_bringup.processes import NodeProcess, pids_with, ros_args, share_path
from ftc_bringup.watcher import Watcher
from ftc_ros import messages, services, topics
from puma560_model.akb_model import JOINT_NAMES
from puma_sim.plant_node import PlantNode

from rosutil import Collector, spin_until

pytestmark = pytest.mark.graph

TICK = 1_000_000


def stamps_of(msgs):
    return [messages.stamp_ns(m.header.stamp) for m in msgs]


# --- 4. a diverging plant -----------------------------------------------------------------
def test_diverging_plant_holds_a_finite_state_reports_error_and_stays_responsive(
    ros_context, executor
):
    node = PlantNode(
        context=ros_context,
        parameter_overrides=[
            Parameter("wait_for_fault", value=True),
            Parameter("max_speed", value=5.0),
            Parameter("start_nodes", value=""),
        ],
    )
    drv = rclpy.create_node("diverger", context=ros_context)
    tau = drv.create_publisher(JointState, topics.TORQUE, topics.DATA_QOS)
    fault = drv.create_publisher(Float64MultiArray, topics.FAULT, topics.DATA_QOS)
    diag = Collector(drv, DiagnosticArray, topics.DIAGNOSTICS)
    truth = Collector(drv, JointState, topics.GROUND_TRUTH)

    def answer(msg):  # huge torque (saturated) and the largest fault the plant accepts
        fault.publish(Float64MultiArray(data=[0.0, 1000.0, -1000.0]))
        tau.publish(JointState(header=msg.header, name=list(JOINT_NAMES), effort=[1e5] * 3))

    meas = []
    drv.create_subscription(
        JointState, topics.JOINT_STATES, lambda m: (meas.append(m), answer(m)), topics.DATA_QOS
    )
    executor.add_node(node)
    executor.add_node(drv)
    spin_until(executor, lambda: node.plant.diverged, timeout=30, what="divergence")
    k_div = node.plant.k
    spin_until(executor, lambda: len(meas) >= k_div + 50, timeout=30, what="50 more ticks")
    # the last finite state is held; nothing non-finite was ever published
    assert all(math.isfinite(x) for m in meas for x in m.position)
    assert all(math.isfinite(x) for m in truth.msgs for x in list(m.position) + list(m.velocity))
    held = [tuple(m.position) for m in meas[k_div:]]
    assert len(set(held)) == 1
    spin_until(
        executor,
        lambda: any(
            s.level == DiagnosticStatus.ERROR and "diverged" in s.message
            for m in diag.msgs
            for s in m.status
        ),
        what="ERROR on /diagnostics",
    )
    first_error = min(
        messages.stamp_ns(m.header.stamp)
        for m in diag.msgs
        if any(s.level == DiagnosticStatus.ERROR for s in m.status)
    )
    assert first_error == k_div * TICK  # flagged at the very tick it diverged
    # responsive: its service answers
    cli = drv.create_client(Trigger, "/puma_sim/start")
    assert cli.wait_for_service(timeout_sec=10)
    fut = cli.call_async(Trigger.Request())
    spin_until(executor, fut.done, what="~/start answer")
    assert fut.result().success is True and "already running" in fut.result().message


# --- 2 + 3. the observer dies and comes back; the recorder stops on SIGTERM -----------------
class Probe:
    def __init__(self, ctx, executor):
        self.node = rclpy.create_node("reliability_probe", context=ctx)
        executor.add_node(self.node)
        self.ex = executor
        self.meas = Collector(self.node, JointState, topics.JOINT_STATES)
        self.vel = Collector(self.node, JointState, topics.VELOCITY_ESTIMATE)
        self.ctrl = []  # (t, level, state, missed_ticks)
        self.recorded = {}  # the recorder's latest per-topic counts
        self.node.create_subscription(
            DiagnosticArray, topics.DIAGNOSTICS, self.on_diag, topics.DATA_QOS
        )

    def on_diag(self, msg):
        for s in msg.status:
            if s.name == "recorder":  # its per-topic counts, once a second
                self.recorded = {x.key: int(x.value) for x in s.values}
            if s.name == "ftc_controller: controller":
                kv = {x.key: x.value for x in s.values}
                self.ctrl.append(
                    (
                        float(kv["time_s"]),
                        s.level,
                        kv["state"],
                        int(kv["missed_ticks"]),
                        int(kv["stale_ticks"]),
                    )
                )

    def trigger(self, service):
        c = self.node.create_client(Trigger, service)
        return services.call_service(self.node, c, Trigger.Request(), 20.0, executor=self.ex)

    def ticks(self):
        return len(self.meas)


def test_observer_dies_controller_holds_restart_resumes_bag_shows_the_gap(
    ros_context, executor, ros_env, tmp_path
):
    scenario = share_path("ftc_analysis", "scenarios", "paper_scenario.yaml")
    weights = tmp_path / "weights.npz"
    bag = tmp_path / "bag"
    obs_params = {
        "learning_start": 0.02,
        "learning_duration": 0.1,
        "save_weights_file": str(weights),
    }
    params = {
        ("ftc_recording", "recorder"): {"output": str(bag)},
        ("fault_injector", "injector"): {"arm_on_start": False},
        ("ftc_observers", "observer"): obs_params,
        ("ftc_controller", "controller"): {"stale_timeout": 0.2},
        # /joint_states: observer, controller, recorder and the probe, matched by the plant's
        # own writer before step 0 (its view of the graph may lag behind the test's).
        ("puma_sim", "plant"): {"duration": 0.0, "autostart": False, "start_subscribers": 4},
    }
    logs = tmp_path / "logs"

    def proc(pkg, exe, extra=None):
        return NodeProcess(
            pkg,
            exe,
            ros_args({**params.get((pkg, exe), {}), **(extra or {})}, [scenario]),
            env=ros_env,
            log_path=logs / f"{exe}.log",
        )

    procs = {exe: proc(pkg, exe) for pkg, exe in NODES}
    watcher = Watcher(ros_context)
    restarted = None
    try:
        for p in procs.values():
            p.start()
        deadline = time.monotonic() + 60
        while watcher.missing_edges():
            assert time.monotonic() < deadline, watcher.missing_edges()
            assert all(p.alive() for p in procs.values()), {
                n: p.output() for n, p in procs.items()
            }
            watcher.spin(0.02)
        # the probe only now: its subscriptions must not count as the graph's own edges
        probe = Probe(ros_context, executor)
        spin_until(
            executor,
            lambda: (
                probe.meas.sub.get_publisher_count() >= 1
                and probe.vel.sub.get_publisher_count() >= 1
            ),
            what="probe matched",
        )
        assert probe.trigger("/puma_sim/start").success
        spin_until(executor, lambda: probe.ticks() > 300, timeout=60, what="300 ticks")
        saved = probe.trigger("/ftc_observers/save_weights")
        assert saved.success and weights.is_file(), saved.message

        # the observer dies (SIGKILL: no goodbye)
        procs["observer"].proc.kill()
        procs["observer"].proc.wait(10)
        spin_until(
            executor,
            lambda: any(c[2] == "safe_hold" for c in probe.ctrl),
            timeout=30,
            what="controller safe hold",
        )
        last_vel = max(stamps_of(probe.vel.msgs))
        t_safe, level, _, missed, stale = next(c for c in probe.ctrl if c[2] == "safe_hold")
        assert level == DiagnosticStatus.ERROR and missed == stale
        # noticed within its documented number of ticks (+1: the probe may have missed
        # the very last estimate the controller got)
        ticks_late = round(t_safe * 1e9 - last_vel) // TICK
        assert 1 <= ticks_late <= stale + 1, (t_safe, last_vel)
        n_safe = probe.ticks()
        spin_until(
            executor,
            lambda: probe.ticks() > n_safe + 300,
            timeout=60,
            what="the loop going on in the safe hold",
        )
        assert all(c[2] == "safe_hold" for c in probe.ctrl if c[0] > t_safe)

        # restarted with the saved weights: the loop comes back
        n_vel = len(probe.vel)
        k_restart = probe.ticks()  # no step before this one is answered again
        restarted = proc("ftc_observers", "observer", {"weights_file": str(weights)})
        restarted.log_path = logs / "observer_restarted.log"
        restarted.start()
        spin_until(
            executor,
            lambda: len(probe.vel) > n_vel + 300,
            timeout=60,
            what="estimates from the restarted observer",
        )
        spin_until(
            executor,
            lambda: probe.ctrl[-1][2] == "tracking" and probe.ctrl[-1][0] > t_safe,
            timeout=30,
            what="tracking again",
        )
        assert "loaded from" in restarted.output()
        # The recorder discovers the new observer process on its own, and under load later
        # than the probe does: stop only once the bag has 300 estimates beyond all the probe
        # had when tracking resumed (the sparse ones of the reconnection included, of which
        # the recorder has at most as many), so 300 continuous ones after the gap.
        n_track = len(probe.vel)
        spin_until(
            executor,
            lambda: probe.recorded.get(topics.VELOCITY_ESTIMATE, 0) > n_track + 310,
            timeout=60,
            what="the recorder to get the restarted estimates",
        )
        # stop: the plant first, the recorder last with SIGTERM
        assert procs["plant"].stop() == 0
        for name in ("injector", "controller"):
            procs[name].stop()
        restarted.stop()
        published = probe.ticks()
        procs["recorder"].proc.send_signal(signal.SIGTERM)
        assert procs["recorder"].proc.wait(30) == 0, procs["recorder"].output()
    finally:
        for p in list(procs.values()) + ([restarted] if restarted else []):
            p.stop()
        watcher.node.destroy_node()

    from test_recorder import rosbags_read

    msgs = rosbags_read(bag)
    by = {}
    for topic, _, m in msgs:
        by.setdefault(topic, []).append(m)
    js = [s // TICK for s in stamps_of(by["/joint_states"])]
    assert js == list(range(len(js))) and len(js) >= published  # SIGTERM: nothing lost
    tau = [s // TICK for s in stamps_of(by["/ftc_controller/torque"])]
    assert tau == list(range(len(tau))) and len(js) - 1 <= len(tau) <= len(js)
    vel = [s // TICK for s in stamps_of(by["/ftc_observers/velocity"])]
    gaps = [(a, b) for a, b in zip(vel, vel[1:], strict=False) if b != a + 1]
    # The outage, honest: estimates stop at the kill and are continuous again once the
    # restarted observer has caught up, while /joint_states has no gap.  In between, the
    # restarted observer publishes sparse estimates: the controller's safe hold does not
    # wait for it, so the loop runs on and the observer steps on the newest measurement it
    # has (as in real time) until one of its estimates is in time and the controller
    # resumes.  How many depends on the load; none of them predates the restart.
    assert gaps, "no gap in the velocity estimates"
    start, end = gaps[0][0], gaps[-1][1]
    inside = [v for v in vel if start < v < end]
    assert start <= last_vel // TICK + 1 and end - start > 300, gaps
    assert all(v >= k_restart - 1 for v in inside), (k_restart, inside[:5])
    assert vel[-1] - end >= 299 and end > n_safe, (vel[-1], end, n_safe)
    safe = [
        m
        for m in by["/diagnostics"]
        for s in m.status
        if s.name == "ftc_controller: controller"
        and s.level == 2  # rosbags: int
        and "safe hold" in s.message
    ]
    assert safe and start < messages.stamp_ns(safe[0].header.stamp) // TICK < end
    print(
        f"\nobserver outage in the bag: ticks {start}..{end} ({end - start - 1 - len(inside)} "
        f"missing estimates, {len(inside)} published while reconnecting), /joint_states {len(js)} "
        f"contiguous, safe hold {ticks_late} ticks after the last estimate"
    )


# --- 3. a recorder that stalls ---------------------------------------------------------------
def test_recorder_stalled_for_half_a_second_loses_nothing(tmp_path):
    """SIGSTOP the recorder process for 0.5 s (several hundred lockstep ticks) mid-run: the
    publishers keep the last 10,000 samples of each topic (DATA_QOS), and the recorder's
    subscriptions as many, so reliable delivery catches up once it resumes.  One process per
    node: in the default layout the recorder shares the graph's process (and its writer
    process only waits on its pipe)."""
    duration, ticks = 3.0, 3001
    bag = tmp_path / "bags" / "stall"
    env = {
        **{k: v for k, v in os.environ.items() if k != "ROS_DOMAIN_ID"},
        "PYTHONUNBUFFERED": "1",
    }
    run = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "ftc_bringup.run_scenario",
            "--duration",
            str(duration),
            "--name",
            "stall",
            "--bags",
            str(tmp_path / "bags"),
            "--results",
            str(tmp_path / "results"),
            "--no-analysis",
            "--fault-onset",
            "none",
            "--layout",
            "processes",
        ],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
    )  # its nodes too can be killed as a group
    lines = []
    try:
        for line in run.stdout:  # progress lines: one per 10 % of the run
            lines.append(line)
            if line.strip().startswith("t =") and not line.strip().startswith("t =   0.00"):
                break
        (recorder,) = pids_with("lib/ftc_recording/recorder", str(tmp_path / "results"))
        try:
            os.kill(recorder, signal.SIGSTOP)
            time.sleep(0.5)  # the stall itself, not a wait for readiness
        finally:
            os.kill(recorder, signal.SIGCONT)  # never leave it stopped
        lines += run.stdout.readlines()
        assert run.wait(timeout=120) == 0, "".join(lines)
    finally:
        if run.poll() is None:
            os.killpg(run.pid, signal.SIGKILL)  # a failed test leaves no node running
    from test_recorder import rosbags_read

    msgs = rosbags_read(bag)
    for topic in (
        "/joint_states",
        "/puma_sim/ground_truth",
        "/ftc_controller/torque",
        "/ftc_observers/velocity",
        "/ftc_controller/reference",
    ):
        stamps = sorted(
            messages.stamp_ns(m.header.stamp) // TICK for t, _, m in msgs if t == topic
        )
        assert stamps == list(range(ticks)), (topic, len(stamps))


def test_runner_finds_plant_topics_the_recorder_missed(ros_context):
    """The runner's end-of-run check reads the recorder's own per-topic counts."""
    watcher = Watcher(ros_context)
    try:
        counts = {"/joint_states": 301, "/puma_sim/ground_truth": 300, "/rosout": 9}
        watcher.on_diag(
            DiagnosticArray(
                status=[
                    DiagnosticStatus(
                        name="recorder",
                        values=[KeyValue(key=k, value=str(v)) for k, v in counts.items()],
                    )
                ]
            )
        )
        assert watcher.recorded == [601]  # data topics only
        assert watcher.unrecorded(301, "realtime") == [
            "/puma_sim/ground_truth (300 of 301)",
            "/clock (0 of 301)",
        ]
        assert watcher.unrecorded(300, "realtime") == ["/clock (0 of 300)"]
        assert len(watcher.unrecorded(300, "lockstep")) == len(EDGES) - 2
    finally:
        watcher.node.destroy_node()


# --- 5. two graphs at once ------------------------------------------------------------------
def test_two_runners_at_once_do_not_cross_talk(tmp_path):
    duration, ticks = 0.3, 301
    sc = yaml.safe_load(share_path("ftc_analysis", "scenarios", "paper_scenario.yaml").read_text())
    sc["ftc_observers"]["ros__parameters"]["learning_duration"] = 0.0
    scenario = tmp_path / "scenario.yaml"
    scenario.write_text(yaml.safe_dump(sc))
    env = {
        **{k: v for k, v in os.environ.items() if k != "ROS_DOMAIN_ID"},
        "PYTHONUNBUFFERED": "1",
    }

    def runner(name, *extra):
        return subprocess.Popen(
            [
                sys.executable,
                "-m",
                "ftc_bringup.run_scenario",
                "--duration",
                str(duration),
                "--scenario",
                str(scenario),
                "--name",
                name,
                "--bags",
                str(tmp_path / "bags"),
                "--results",
                str(tmp_path / "results"),
                "--no-analysis",
                "--fault-onset",
                "0.1",
                *extra,
            ],
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            start_new_session=True,
        )  # its nodes too can be killed as a group

    a = b = None
    try:
        a = runner("a")
        first = a.stdout.readline()  # printed once its domain is reserved
        domain_a = int(re.search(r"ROS_DOMAIN_ID=(\d+)", first).group(1))
        b = runner("b")
        clash = subprocess.run(
            [
                sys.executable,
                "-m",
                "ftc_bringup.run_scenario",
                "--domain-id",
                str(domain_a),
                "--bags",
                str(tmp_path / "bags"),
                "--name",
                "c",
                "--no-analysis",
            ],
            env=env,
            capture_output=True,
            text=True,
            timeout=60,
        )
        out_a = first + a.communicate(timeout=240)[0]
        out_b = b.communicate(timeout=240)[0]
    finally:
        for run in (a, b):
            if run is not None and run.poll() is None:
                os.killpg(run.pid, signal.SIGKILL)  # a failed test leaves no node running
    assert a.returncode == 0 and b.returncode == 0, out_a + out_b
    assert clash.returncode == 2 and f"ROS_DOMAIN_ID {domain_a} is in use" in clash.stderr, (
        clash.stderr
    )
    assert "Traceback" not in clash.stderr
    domain_b = int(re.search(r"ROS_DOMAIN_ID=(\d+)", out_b).group(1))
    assert domain_a != domain_b
    from test_recorder import rosbags_read

    for name in ("a", "b"):
        msgs = rosbags_read(tmp_path / "bags" / name)
        for topic in (
            "/joint_states",
            "/clock",
            "/ftc_controller/torque",
            "/ftc_observers/velocity",
        ):
            got = [m for t, _, m in msgs if t == topic]
            stamps = [
                messages.stamp_ns(m.clock if topic == "/clock" else m.header.stamp) // TICK
                for m in got
            ]
            # exactly its own ticks: each once (a second graph would double them)
            if stamps != list(range(ticks)):
                log = tmp_path / "results" / name / "logs" / "graph_container.log"
                pytest.fail(
                    f"{name} {topic}: {len(stamps)} of {ticks} ticks in the bag\n"
                    f"{out_a if name == 'a' else out_b}\nrecorder log:\n"
                    f"{log.read_text() if log.exists() else '(none)'}"
                )
        plants = {
            s.hardware_id
            for t, _, m in msgs
            if t == "/diagnostics"
            for s in m.status
            if s.name == "recorder"
        }
        assert plants == {str(tmp_path / "bags" / name)}  # only its own recorder reports
