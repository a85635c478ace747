"""The nodes' own timing figures: callback time and latency histogram (ros_io)."""

import pytest

from ftc_ros import instrumentation, runtime


def test_latency_histogram_percentiles_and_mean():
    h = instrumentation.LatencyHistogram("x", bin_us=10.0, top_us=1000.0)
    for us in range(1, 101):  # 1 .. 100 µs, one each
        h.add(us * 1000)
    assert h.count == 100
    assert h.total_ns / h.count == pytest.approx(50_500)
    assert h.max_ns == 100_000
    # upper bin edges: the 50th value (50 µs) is in [50, 60) -> 60
    assert h.percentile_us(50) == 60.0
    assert h.percentile_us(99) == 100.0  # 99 values below 100 µs
    kv = {k.key: k.value for k in h.key_values()}
    assert kv["x_us_mean"] == "50.5" and kv["x_us_max"] == "100.0" and kv["x_us_p50"] == "60"


def test_latency_histogram_clamps_beyond_top_and_keeps_its_size():
    h = instrumentation.LatencyHistogram("x", bin_us=10.0, top_us=100.0)
    size = len(h.bins)
    for _ in range(1000):
        h.add(5_000_000)  # 5 s: far beyond the top
    assert len(h.bins) == size and h.bins[-1] == 1000
    assert h.max_ns == 5_000_000
    assert h.percentile_us(50) == pytest.approx(size * 10.0)


def test_empty_histogram_reports_zero():
    kv = {k.key: k.value for k in instrumentation.LatencyHistogram("x").key_values()}
    assert kv == {"x_us_mean": "0.0", "x_us_p50": "0", "x_us_p99": "0", "x_us_max": "0.0"}


def test_callback_time_counts_every_call_even_one_that_raises():
    ct = instrumentation.CallbackTime()
    calls = []
    ok = ct.wrap(lambda msg: calls.append(msg))

    def bad(msg):
        raise RuntimeError("boom")

    ok("a")
    ok("b")
    with pytest.raises(RuntimeError):
        ct.wrap(bad)("c")
    assert calls == ["a", "b"] and ct.calls == 3
    assert ct.total_ns > 0 and ct.max_ns <= ct.total_ns
    kv = {k.key: float(k.value) for k in ct.key_values(ticks=2)}
    assert kv["callbacks"] == 3
    assert kv["callback_us_per_tick"] == pytest.approx(ct.total_ns / 1e3 / 2, abs=0.05)


class _Logger:
    def __init__(self):
        self.lines = []

    def warning(self, text):
        self.lines.append(("warning", text))

    def info(self, text):
        self.lines.append(("info", text))


def _in_a_thread(fn):
    """fn() in a thread of its own (a scheduling policy is per thread): its result and the
    thread's policy afterwards, so this test process keeps its own scheduling."""
    import os
    import threading

    out = {}

    def run():
        out["result"] = fn()
        out["policy"] = os.sched_getscheduler(0)

    t = threading.Thread(target=run)
    t.start()
    t.join()
    return out["result"], out["policy"]


def test_raise_priority_sets_sched_fifo_or_says_why_not(monkeypatch):
    import os

    log = _Logger()
    monkeypatch.setenv(runtime.RT_PRIORITY_ENV, "1")
    ok, policy = _in_a_thread(lambda: runtime.raise_priority(log))
    if ok:  # root or an rtprio limit (CI and this machine)
        assert policy == os.SCHED_FIFO and log.lines[-1][0] == "info"
    else:  # no permission: a warning, and the normal scheduler
        assert policy == os.SCHED_OTHER and "could not run under SCHED_FIFO" in log.lines[-1][1]
    monkeypatch.setenv(runtime.RT_PRIORITY_ENV, "0")
    assert _in_a_thread(lambda: runtime.raise_priority(log)) == (False, os.SCHED_OTHER)
    monkeypatch.delenv(runtime.RT_PRIORITY_ENV)
    assert _in_a_thread(lambda: runtime.raise_priority(log)) == (False, os.SCHED_OTHER)


@pytest.mark.parametrize("value", ["fast", "100", "-1", "2.5"])
def test_raise_priority_refuses_a_bad_value_with_its_name(monkeypatch, value):
    monkeypatch.setenv(runtime.RT_PRIORITY_ENV, value)
    with pytest.raises(ValueError, match=runtime.RT_PRIORITY_ENV):
        runtime.raise_priority(_Logger())


def test_a_node_given_a_bad_priority_exits_2_with_the_reason(ros_env):
    import os
    import subprocess

    from ftc_bringup.processes import executable_path

    out = subprocess.run(
        [str(executable_path("ftc_controller", "controller"))],
        env={**os.environ, **ros_env, runtime.RT_PRIORITY_ENV: "urgent"},
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 2, out.stderr
    assert "FTC_RT_PRIORITY='urgent'" in out.stderr and "Traceback" not in out.stderr


def test_cpu_latency_request_holds_while_the_process_lives_or_says_why_not(ros_env, monkeypatch):
    """In a process of its own, as a node holds it: with FTC_CPU_LATENCY_US=0 the kernel's
    aggregate constraint (read back from /dev/cpu_dma_latency) is 0 µs while it runs."""
    import os
    import subprocess
    import sys

    probe = (
        "import struct, sys\n"
        "from ftc_ros import runtime\n"
        "class Log:\n"
        "    def info(self, t): print('info:', t)\n"
        "    def warning(self, t): print('warning:', t)\n"
        "if runtime.request_cpu_latency(Log()):\n"
        "    with open('/dev/cpu_dma_latency', 'rb') as f:\n"
        "        print('now', struct.unpack('=i', f.read(4))[0])\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", probe],
        capture_output=True,
        text=True,
        env={**os.environ, **ros_env, runtime.CPU_LATENCY_ENV: "0"},
        timeout=60,
    )
    assert out.returncode == 0, out.stderr
    if "info:" in out.stdout:  # root (CI and this machine)
        assert "holding a CPU wake-up latency request of 0 µs" in out.stdout
        assert "now 0" in out.stdout
    else:  # no permission: a warning, and no request
        assert "could not request a CPU wake-up latency" in out.stdout
    log = _Logger()
    monkeypatch.delenv(runtime.CPU_LATENCY_ENV, raising=False)
    assert runtime.request_cpu_latency(log) is False and log.lines == []  # unset: no request


@pytest.mark.parametrize("value", ["low", "-1", "2.5"])
def test_cpu_latency_request_refuses_a_bad_value_with_its_name(monkeypatch, value):
    monkeypatch.setenv(runtime.CPU_LATENCY_ENV, value)
    with pytest.raises(ValueError, match=runtime.CPU_LATENCY_ENV):
        runtime.request_cpu_latency(_Logger())
