"""A trajectory sent to the running graph with ``send_trajectory``: recorded, replayed.

The graph runs in pure lockstep; once it is going, ``send_trajectory --to`` sends a move
that takes effect at the next tick the controller answers, whichever that is.  The bag
holds the message and the tick it took effect (the controller's status on /diagnostics),
and the headless run given that trajectory at that tick is the graph run, every series.
"""

import os
import subprocess
import sys

import numpy as np
import pytest

pytestmark = pytest.mark.graph

TARGET = ("0.2", "0.3", "-0.2")


def test_trajectory_sent_mid_run_is_the_headless_run(ros_env, tmp_path):
    from conftest import DOMAIN_ID
    from test_runner import Runner

    from ftc_analysis.analyze import COMPARED, compare_headless
    from ftc_analysis.bag_series import scenario_of_bag, series_from_bag
    from ftc_analysis.headless import Scenario, run

    r = Runner(
        tmp_path, "--duration", "8", "--no-analysis", "--executor", "single",
        "--set", "ftc_controller.stale_timeout=0", "--domain-id", DOMAIN_ID,
    )  # fmt: skip
    try:
        r.wait_for(None)  # the plant is stepping
        tool = subprocess.run(
            [sys.executable, "-m", "ftc_controller.send_trajectory", "--to", *TARGET,
             "--duration", "1.0", "--timeout", "60"],
            capture_output=True, text=True, timeout=180,
            env={**os.environ, **ros_env},
        )  # fmt: skip
        code = r.finish(timeout=240)
    finally:
        r.kill()
    assert code == 0, r.text()
    assert tool.returncode == 0, tool.stdout + tool.stderr
    assert "active:" in tool.stdout and "done: reached the last point" in tool.stdout

    s = series_from_bag(r.bag)
    (act,) = s.info["trajectories"]
    assert act["message"] is not None and 0 < act["tick_ns"] < 7 * 10**9
    k = int(np.searchsorted(s.t, act["tick_ns"] * 1e-9))
    assert s.t[k] == act["tick_ns"] * 1e-9
    # from that tick on the reference is the move's: at rest at the target after 1 s (the
    # tick 1 s after the start may fall a rounding of the start's seconds short of the end)
    target = np.array([float(x) for x in TARGET])
    assert np.abs(s.q_ref[k + 1000] - target).max() < 1e-12
    assert (s.q_ref[k + 1001 :] == target).all()
    assert (s.qd_ref[k + 1001 :] == 0.0).all()

    recorded = tmp_path / "recorded.yaml"
    recorded.write_text(scenario_of_bag(r.bag)[0])
    diff = compare_headless(s, recorded)
    assert diff["ticks_compared"] == len(s.t) - 1
    assert {k: v for k, v in diff.items() if k != "ticks_compared"} == dict.fromkeys(COMPARED, 0.0)
    # the reference too, every tick; and without the trajectory the run is another one
    h = run(Scenario.load(recorded, {"ftc_controller": {"mode": s.mode}}),
            duration=float(s.t[-1] - s.t[0]), trajectories=s.info["trajectories"])  # fmt: skip
    n = len(s.t) - 1
    for name in ("q_ref", "qd_ref", "qdd_ref"):
        assert (getattr(s, name)[:n] == getattr(h, name)[:n]).all(), name
    plain = run(Scenario.load(recorded, {"ftc_controller": {"mode": s.mode}}),
                duration=float(s.t[-1] - s.t[0]))  # fmt: skip
    assert np.abs(plain.q_ref[:n] - s.q_ref[:n]).max() > 0.1
