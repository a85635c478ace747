"""The ``smoke`` campaign serially, on a local Dask cluster of two workers, on a scheduler
and workers started here as separate processes, and resumed after a kill: the same rows.

These start processes and take both cores for about a minute: group ``graph``.
"""

import os
import signal
import socket
import subprocess
import sys
import time

import pytest

from ftc_campaign import runner, sets

pytestmark = pytest.mark.graph

TIMING = set(runner.TIMING_COLUMNS)


def comparable(rows):
    return {r["run_id"]: {k: v for k, v in r.items() if k not in TIMING} for r in rows}


@pytest.fixture(scope="module")
def smoke():
    return sets.load("smoke")


@pytest.fixture(scope="module")
def serial_rows(smoke, tmp_path_factory):
    out = tmp_path_factory.mktemp("serial")
    cal, rows, thr = runner.run_campaign(smoke, out, serial=True, quiet=True)
    assert len(rows) == len(smoke.runs) and len(cal) == len(smoke.calibration)
    assert set(thr) == set(smoke.sensors)
    return comparable(rows)


def test_local_cluster_two_workers_gives_the_serial_rows(smoke, serial_rows, tmp_path):
    _, rows, _ = runner.run_campaign(smoke, tmp_path, workers=2, batch_size=3, quiet=True)
    assert comparable(rows) == serial_rows


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait_for(pred, timeout, what):
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        if pred():
            return
        time.sleep(0.2)
    raise AssertionError(f"timed out waiting for {what}")


def test_external_scheduler_and_workers_give_the_serial_rows(smoke, serial_rows, tmp_path):
    port = _free_port()
    addr = f"tcp://127.0.0.1:{port}"
    bindir = os.path.dirname(sys.executable)
    procs = [
        subprocess.Popen(
            [os.path.join(bindir, "dask"), "scheduler", "--host", "127.0.0.1", "--port",
             str(port), "--no-dashboard"],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
        )
    ]  # fmt: skip
    try:
        from dask.distributed import Client

        def up():
            try:
                Client(addr, timeout=1).close()
                return True
            except OSError:
                return False

        _wait_for(up, 60, "the scheduler")
        for _ in range(2):
            procs.append(
                subprocess.Popen(
                    [os.path.join(bindir, "dask"), "worker", addr, "--nthreads", "1",
                     "--no-dashboard"],
                    stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                )
            )  # fmt: skip

        def two_workers():
            with Client(addr, timeout=5) as c:
                return len(c.scheduler_info()["workers"]) == 2

        _wait_for(two_workers, 60, "two workers")
        _, rows, _ = runner.run_campaign(smoke, tmp_path, scheduler=addr, quiet=True)
        assert comparable(rows) == serial_rows
    finally:
        for p in reversed(procs):
            p.send_signal(signal.SIGINT)
        for p in reversed(procs):
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


def test_resume_after_the_run_is_killed(smoke, serial_rows, tmp_path):
    cmd = [sys.executable, "-m", "ftc_campaign", "run", "smoke", "--serial", "--batch", "1"]
    cmd += ["--quiet", "--out", str(tmp_path)]
    p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    runs = tmp_path / "runs.csv"
    try:
        _wait_for(lambda: runs.is_file() and runs.read_text().count("\n") >= 4, 120, "3 rows")
    finally:
        p.kill()
        p.wait()
    done_before = runs.read_text().count("\n") - 1
    assert 3 <= done_before < len(smoke.runs), "killed before the end"
    # A line cut by the kill: it must be dropped, not kept as a row.
    with runs.open("a") as f:
        f.write("accel-99999,accel,cons")
    _, rows, _ = runner.run_campaign(smoke, tmp_path, serial=True, quiet=True)
    assert comparable(rows) == serial_rows
    assert len(rows) == len(smoke.runs)
