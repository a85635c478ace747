"""Idle spinners: SCHED_IDLE busy loops that keep CPUs from halting in real-time runs."""

import os
import subprocess
import sys
import time

import pytest

from ftc_bringup import idle_spin
from ftc_bringup import run_scenario as rs


def wait_for(predicate, timeout: float = 10.0, what: str = "condition") -> None:
    deadline = time.monotonic() + timeout
    while not predicate():
        assert time.monotonic() < deadline, f"timed out after {timeout:g} s waiting for {what}"
        time.sleep(0.01)


def alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"  # a zombie has exited
    except FileNotFoundError:
        return False


def test_spinners_run_under_sched_idle_and_stop():
    with idle_spin.IdleSpinners(2) as spinners:
        pids = [p.pid for p in spinners.procs]
        assert len(pids) == 2
        for pid in pids:
            wait_for(lambda: os.sched_getscheduler(pid) == os.SCHED_IDLE, what="SCHED_IDLE")
    assert spinners.procs == [] and not any(alive(pid) for pid in pids)


def test_a_spinner_exits_by_itself_once_its_parent_is_gone():
    parent = subprocess.run(
        [
            sys.executable,
            "-c",
            "import os, time; from ftc_bringup.idle_spin import IdleSpinners\n"
            "s = IdleSpinners(1).start(); print(s.procs[0].pid, flush=True)\n"
            "os._exit(0)                   # no stop(): the spinner is orphaned\n",
        ],
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert parent.returncode == 0, parent.stderr
    pid = int(parent.stdout.split()[0])
    wait_for(lambda: not alive(pid), what=f"orphaned spinner {pid} to exit")


def test_refuses_no_spinners():
    with pytest.raises(ValueError, match="count"):
        idle_spin.IdleSpinners(0)


@pytest.mark.parametrize(
    "content, driver, needed",
    [("none\n", "none", True), ("haltpoll\n", "haltpoll", False), (None, "unknown", True)],
)
def test_needed_where_the_kernel_has_no_cpuidle_driver(tmp_path, content, driver, needed):
    path = tmp_path / "current_driver"
    if content is not None:
        path.write_text(content)
    assert idle_spin.cpuidle_driver(path) == driver
    assert idle_spin.needed(path) is needed


@pytest.mark.parametrize(
    "timing, latency, kernel_needs, expected",
    [
        ("realtime", "0", True, "on"),
        ("realtime", "0", False, "off"),
        ("realtime", "off", True, "off"),
        ("lockstep", "off", True, "off"),
    ],
)
def test_runner_spins_only_in_real_time_where_the_latency_request_cannot_work(
    monkeypatch, timing, latency, kernel_needs, expected
):
    monkeypatch.setattr(idle_spin, "needed", lambda: kernel_needs)
    assert rs.default_idle_spin(timing, latency) == expected
    argv = ["--timing", timing, "--cpu-latency", latency]
    assert rs.parse_args(argv).idle_spin == expected
    assert rs.parse_args(argv + ["--idle-spin", "on"]).idle_spin == "on"
