"""A graph that holds its contract's one sender per input, and real time that says when it
was not: rogue publishers (test/rogue.py, a process of its own, appearing during the run) on
/joint_states, /ftc_controller/torque and /ftc_observers/velocity; a foreign publisher before
the start; the graph's process stopped for 3 s in real time; a stall that names every topic
behind (docs/graph_contract.md, "One sender per input" and "Gaps in real time")."""

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from ftc_bringup import run_scenario as rs
from ftc_bringup.phases import GraphRun, RunError
from ftc_bringup.processes import pids_with
from ftc_bringup.watcher import Watcher
from ftc_common import exit_codes
from ftc_ros import topics

from rosutil import spin_until

pytestmark = pytest.mark.graph

ROGUE = Path(__file__).resolve().parents[1] / "rogue.py"


def _domain():
    from conftest import DOMAIN_ID

    return DOMAIN_ID


def _runner(tmp_path, *args, name="run"):
    from test_runner import Runner

    return Runner(tmp_path, *args, "--domain-id", _domain(), name=name)


def _rogue(topic, ticks=800, after=300):
    """The rogue once the graph is connected (its domain is the run's, reserved by then):
    from tick ``after`` on, ``ticks`` messages, done well before a 4 s run ends even when the
    rogue lags behind the graph on a loaded machine; it waits until every subscriber has
    acknowledged them before it exits (all of them reach the receivers)."""
    return subprocess.Popen(
        [sys.executable, str(ROGUE), topic, "--ticks", str(ticks), "--after", str(after)],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )


def _rogue_loaded(topic, timeout=120.0):
    """The rogue of :func:`_rogue`, started before the graph and loaded (its imports done)
    but not yet in the ROS graph (a run refuses a domain with nodes in it): :func:`_go`
    joins it in well under a second, so its start-up on a loaded machine cannot push its
    messages past the run's end.  What it printed until then is in ``proc.said_before``."""
    import select

    proc = subprocess.Popen(
        [sys.executable, str(ROGUE), topic, "--ticks", "800", "--after", "300", "--on-stdin"],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
    )  # fmt: skip
    fd = proc.stdout.fileno()  # read unbuffered: no line can wait in a buffer select ignores
    said = b""
    deadline = time.monotonic() + timeout
    while b"rogue: loaded" not in said:
        left = deadline - time.monotonic()
        if left <= 0 or proc.poll() is not None:
            proc.kill()
            raise AssertionError(f"the rogue did not load: {said.decode()}")
        if select.select([fd], [], [], min(left, 1.0))[0]:
            said += os.read(fd, 65536)
    proc.said_before = said.decode()
    return proc


def _go(proc) -> None:
    """The loaded rogue of :func:`_rogue_loaded` joins the graph."""
    proc.stdin.write(b"go\n")
    proc.stdin.flush()


def _finish(proc, timeout=60):
    try:
        out = proc.communicate(timeout=timeout)[0]
    except subprocess.TimeoutExpired:
        proc.kill()
        out = proc.communicate()[0]
    return out.decode() if isinstance(out, bytes) else out


@pytest.mark.parametrize(
    "topic, receivers",
    [
        (topics.JOINT_STATES, ("ftc_observers", "ftc_controller")),
        (topics.TORQUE, ("puma_sim", "ftc_observers", "fault_injector")),
    ],
)
def test_rogue_told_apart_the_run_is_the_headless_run(ros_env, tmp_path, topic, receivers):
    """Single-threaded executor (message info with publication sequence numbers): the rogue's
    messages are refused by every receiver, the run completes, every series equals the
    headless run's, and the exit code says a foreign publisher was there."""
    from ftc_analysis.analyze import COMPARED, compare_headless
    from ftc_analysis.bag_series import scenario_of_bag, series_from_bag

    rogue = _rogue_loaded(topic)
    try:
        r = _runner(
            tmp_path, "--duration", "4", "--fault-onset", "1.5", "--executor", "single",
            "--set", "ftc_controller.stale_timeout=0",
        )  # fmt: skip
        try:
            r.wait_for("graph connected")
            _go(rogue)
            code = r.finish(timeout=240)
        finally:
            r.kill()
    finally:
        said = rogue.said_before + _finish(rogue)
    out, err = "".join(r.out), "".join(r.err)
    assert "rogue: sent 800" in said, said
    assert code == exit_codes.EXIT_REFUSED, r.text()
    sender = topics.PUBLISHER[topic]
    assert f"foreign publisher: rogue on {topic} (the graph contract names {sender})" in out
    for node in receivers:
        assert f"    {node}: {topic}: foreign_publisher 800" in out, out
    assert "foreign publishers on the graph's topics" not in err  # the refusals say it
    assert "800 messages skipped" in out and "a foreign publisher's" in out, out
    s = series_from_bag(r.bag)
    recorded = tmp_path / "recorded.yaml"
    recorded.write_text(scenario_of_bag(r.bag)[0])
    diff = compare_headless(s, recorded)
    assert diff["ticks_compared"] == 4000
    assert {k: v for k, v in diff.items() if k != "ticks_compared"} == dict.fromkeys(COMPARED, 0.0)


@pytest.mark.parametrize(
    "topic, receivers",
    [
        (topics.TORQUE, "puma_sim|ftc_observers|fault_injector"),
        (topics.VELOCITY_ESTIMATE, "ftc_controller"),
    ],
)
def test_rogue_not_told_apart_stops_the_run_naming_it(ros_env, tmp_path, topic, receivers):
    """The events executor passes no message info: a rogue on the torque or the velocity
    estimate cannot be told apart, so its receiver distrusts the input, the controller
    holds safely (velocity), and the runner stops the run with exit 4 naming the rogue,
    not with a stall blamed on another node."""
    from test_recorder import rosbags_read

    r = _runner(tmp_path, "--duration", "30", "--no-analysis", "--executor", "events")
    rogue = None
    try:
        r.wait_for("graph connected")
        rogue = _rogue(topic, ticks=100_000)
        code = r.finish(timeout=240)
    finally:
        r.kill()
        if rogue is not None:
            rogue.kill()
    said = _finish(rogue)
    err = "".join(r.err)
    assert "rogue: publishing" in said, said
    assert code == exit_codes.EXIT_REFUSED, r.text()
    said = f"run_scenario: ({receivers}) stopped trusting {topic}: another publisher than"
    assert re.search(said, err), err
    assert f"rogue on {topic} (the graph contract names {topics.PUBLISHER[topic]})" in err
    assert "stalled" not in err
    if topic == topics.VELOCITY_ESTIMATE:  # the controller's own word (its log)
        (log,) = (r.results / "run" / "logs").glob("graph_container*.log")
        text = log.read_text()
        assert "untrusted input /ftc_observers/velocity: safe hold from now on" in text, text
        assert "an input untrusted at t = " in text and "safe hold at q = " in text, text
        held = [
            s
            for t, _, m in rosbags_read(r.bag)
            if t == topics.DIAGNOSTICS
            for s in m.status
            if s.name == "ftc_controller: controller" and "input is untrusted" in s.message
        ]
        assert held and held[0].level == 2, "no safe hold on the untrusted input in the bag"


def test_foreign_publisher_before_the_start_is_refused(ros_context, executor):
    """The runner does not start the plant while a publisher the contract does not name is
    on the graph's topics: nothing could tell its messages apart (exit 4)."""
    import rclpy
    from sensor_msgs.msg import JointState

    graph = GraphRun(rs.parse_args(["--name", "before_start"]))
    graph.watcher = Watcher(ros_context)
    nodes = [rclpy.create_node(n, context=ros_context) for n in ("puma_sim", "rogue")]
    pubs = [n.create_publisher(JointState, topics.JOINT_STATES, 10) for n in nodes]
    for n in nodes:
        executor.add_node(n)
    try:
        spin_until(
            executor,
            lambda: graph.watcher.node.count_publishers(topics.JOINT_STATES) == 2,
            what="both publishers in the runner's graph view",
        )
        with pytest.raises(RunError) as err:
            graph.go()
        assert err.value.code == exit_codes.EXIT_REFUSED
        assert "rogue on /joint_states (the graph contract names puma_sim)" in str(err.value)
        assert "before the start" in str(err.value)
    finally:
        del pubs
        graph.watcher.node.destroy_node()


def test_real_time_gap_reported_with_its_length_and_exit_code(ros_env, tmp_path):
    """The graph's process stopped (SIGSTOP) for 3 s in real time: the plant reports the gap
    of its timer with its length, the controller counts it as missed ticks (safe hold), and
    the runner prints it and exits 6."""
    from test_recorder import rosbags_read

    r = _runner(
        tmp_path, "--timing", "realtime", "--duration", "8", "--rt-priority", "0",
        "--cpu-latency", "off", "--idle-spin", "off", "--no-analysis", "--fault-onset", "none",
    )  # fmt: skip
    try:
        r.wait_for(None)
        (pid,) = pids_with("graph_container", str(r.results))
        os.kill(pid, signal.SIGSTOP)
        time.sleep(3.0)  # the fault being tested: 3 s without running
        os.kill(pid, signal.SIGCONT)
        code = r.finish(timeout=240)
    finally:
        r.kill()
    out, err = "".join(r.out), "".join(r.err)
    assert code == exit_codes.EXIT_TIMER_GAP, r.text()
    said = re.findall(r"timer gap: the plant's timer did not run for ([\d.]+) s", out)
    gaps = [float(g) for g in said]
    assert gaps and 2.9 <= max(gaps) <= 10.0, out
    assert re.search(r"timer gaps: \d+ .* longest [\d.]+ s at t = ", out), out
    assert "--tolerate-timer-gaps" in err
    controller = [
        {kv.key: kv.value for kv in s.values}
        for t, _, m in rosbags_read(r.bag)
        if t == topics.DIAGNOSTICS
        for s in m.status
        if s.name == "ftc_controller: controller"
    ]
    assert int(controller[-1]["gaps"]) >= 1 and int(controller[-1]["safe_entries"]) >= 1
    assert float(controller[-1]["gap_longest_s"]) >= 2.9


def test_stall_names_every_topic_behind(ros_env, tmp_path):
    """The observer's process stopped in pure lockstep (the controller waits for its
    estimates however long): the stall message names the observer's topic that stopped first
    and the topics behind it."""
    r = _runner(
        tmp_path, "--layout", "processes", "--duration", "30", "--stall-timeout", "5",
        "--no-analysis", "--fault-onset", "none", "--set", "ftc_controller.stale_timeout=0",
    )  # fmt: skip
    try:
        r.wait_for(None)
        (pid,) = pids_with("lib/ftc_observers/observer", str(r.results))
        os.kill(pid, signal.SIGSTOP)
        code = r.finish(timeout=240)
    finally:
        r.kill()
    err = "".join(r.err)
    assert code == exit_codes.EXIT_STALLED, r.text()
    assert "ftc_observers stopped publishing /ftc_observers/" in err, err
    assert "behind too: " in err and "/ftc_controller/torque (" in err, err
    assert "process stopped (SIGSTOP): " in err and "observer" in err, err
