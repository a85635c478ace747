"""Helpers for node tests: spin until a condition holds, collect messages."""

import time
from pathlib import Path


def spin_until(executor, predicate, timeout: float = 10.0, what: str = "condition") -> None:
    """Spin ``executor`` until ``predicate()`` is true; fail with ``what`` after ``timeout`` s."""
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout:g} s waiting for {what}")
        executor.spin_once(timeout_sec=0.01)


class Collector:
    """Subscribes to a topic and keeps every message it receives."""

    def __init__(self, node, msg_type, topic, qos=None):
        from ftc_ros.topics import DATA_QOS

        self.msgs = []
        self.sub = node.create_subscription(msg_type, topic, self.msgs.append, qos or DATA_QOS)

    def __len__(self):
        return len(self.msgs)

    @property
    def last(self):
        return self.msgs[-1]


def record_run(
    tmp,
    name: str,
    duration: float,
    onset: float,
    args=(),
    timeout: float = 240,
    base=None,
    **plant,
):
    """Run the graph with ``run_scenario`` on the paper scenario (or the scenario file
    ``base``) with the NN's in-run learning
    off (the diagnosis then calibrates on [0.5 s, 2.5 s)), the controller in pure lockstep
    (``stale_timeout`` 0), the fault at ``onset`` s and the plant parameters ``plant``
    changed; bag ``tmp/bags/<name>``, results ``tmp/results/<name>``.  Returns ``(scenario
    file, the runner's CompletedProcess)``; asserts that it succeeded."""
    import os
    import subprocess
    import sys

    import yaml
    from conftest import DOMAIN_ID

    from ftc_analysis.headless import scenario_file

    sc = yaml.safe_load((scenario_file() if base is None else Path(base)).read_text())
    sc["ftc_observers"]["ros__parameters"]["learning_duration"] = 0.0
    # Pure lockstep: a measurement waits for its estimates however long a loaded machine
    # takes (with a wall-clock stale_timeout a slow tick is answered without them, and the
    # run is no longer the headless run).
    sc.setdefault("ftc_controller", {}).setdefault("ros__parameters", {})["stale_timeout"] = 0.0
    sc["fault_injector"]["ros__parameters"]["fault.onset"] = onset
    sc["puma_sim"]["ros__parameters"].update(plant)
    scenario = tmp / "scenario.yaml"
    scenario.write_text(yaml.safe_dump(sc))
    cmd = [sys.executable, "-m", "ftc_bringup.run_scenario", "--duration", str(duration),
           "--scenario", str(scenario), "--name", name, "--bags", str(tmp / "bags"),
           "--results", str(tmp / "results"), "--domain-id", str(DOMAIN_ID), *args]  # fmt: skip
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout,
                         env={**os.environ, "ROS_DOMAIN_ID": str(DOMAIN_ID)})  # fmt: skip
    assert out.returncode == 0, out.stdout + out.stderr
    return scenario, out
