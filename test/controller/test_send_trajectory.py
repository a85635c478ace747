"""send_trajectory, a process of its own, against the controller node in-process (ticked
by the test): each exit code."""

import subprocess
import sys
import time

import pytest
from test_trajectory_node import TrajGraph

from ftc_controller import send_trajectory as st

TOOL = [sys.executable, "-m", "ftc_controller.send_trajectory"]


def tool(*args):
    return subprocess.Popen(
        [*TOOL, *map(str, args)], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
    )


def drive(g, proc, first=0, ticks=5000, until_active=None):
    """Tick the controller until the tool exits (one tick per spin, as a lockstep run)."""
    k = first
    while proc.poll() is None:
        assert k < first + ticks, "the tool did not finish"
        g.tick(k)
        k += 1
        if until_active and until_active(k):
            break
    out = proc.communicate(timeout=30)[0]
    return proc.returncode, out, k


def wait_subscribed(g, count=1, timeout=30.0):
    """Until the tool's publisher is on the graph (its import takes a while)."""
    deadline = time.monotonic() + timeout
    while g.node.count_publishers("/ftc_controller/joint_trajectory") < count:
        assert time.monotonic() < deadline, "the tool's publisher never appeared"
        g.ex.spin_once(timeout_sec=0.05)


def test_done_refused_and_replaced(ros_context, executor, tmp_path):
    g = TrajGraph(ros_context, executor)
    # a pose in 20 ms: done once the reference reached it
    p = tool("--to", 0.01, 0.02, -0.01, "--duration", 0.02)
    wait_subscribed(g, 2)
    code, out, k = drive(g, p)
    assert code == st.DONE, out
    assert "active:" in out and "done: reached the last point" in out
    assert g.ctrl.law.reference[0] == (0.01, 0.02, -0.01)
    # out of the joint limits: refused, with the reason
    bad = tmp_path / "bad.yaml"
    bad.write_text("points:\n  - {time_from_start: 1.0, positions: [0.0, 4.0, 0.0]}\n")
    code, out, k = drive(g, tool(bad), k)
    assert code == st.REFUSED and "joint_2 position 4 rad beyond its limits" in out, out
    # a long move replaced by a stop before it is done
    slow = tool("--to", 0.0, 0.0, 0.0, "--duration", 100.0)
    wait_subscribed(g, 2)
    ev = lambda: [e for e in g.events() if e["event"] == "active"]  # noqa: E731
    n_active = len(ev())
    stop = None
    while slow.poll() is None or (stop is not None and stop.poll() is None):
        assert k < 20000, "the tools did not finish"
        g.tick(k)
        k += 1
        if stop is None and len(ev()) == n_active + 1:
            stop = tool("--stop")
    out = slow.communicate(timeout=30)[0]
    assert slow.returncode == st.REPLACED, out
    assert "replaced by trajectory" in out, out
    out = stop.communicate(timeout=30)[0]
    assert stop.returncode == st.DONE and "stop: hold the current reference" in out, out
    assert g.ctrl.law.reference[1] == (0.0, 0.0, 0.0)


def test_usage_and_unreachable(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("points: [{positions: [0, 0, 0]}]\n")
    r = subprocess.run([*TOOL, str(bad)], capture_output=True, text=True, timeout=60)
    assert r.returncode == st.USAGE and "needs time_from_start" in r.stderr
    r = subprocess.run([*TOOL, "--to", "0", "0", "0"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "--to needs --duration" in r.stderr
    # nobody subscribed (a domain of its own: no controller there)
    env = {"ROS_DOMAIN_ID": "231", "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    r = subprocess.run(
        [*TOOL, "--to", "0", "0", "0", "--duration", "1", "--timeout", "1"],
        capture_output=True, text=True, timeout=60, env={**__import__("os").environ, **env},
    )  # fmt: skip
    assert r.returncode == st.UNREACHABLE and "no controller subscribed" in r.stderr


@pytest.mark.parametrize("argv", [["--to", "0.1"], ["x.yaml", "--stop"]])
def test_argument_errors(argv):
    with pytest.raises(SystemExit) as e:
        st.parse_args(argv)
    assert e.value.code == 2
