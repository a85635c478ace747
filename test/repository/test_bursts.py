"""What ran in a real-time run's late windows (bench/bursts.py) and the collector trace of
the node processes (ftc_ros.runtime.GcTrace): attribution on made-up /proc samples, the
trace on real collections."""

import gc
import json
import os
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "bench"))

import bursts  # noqa: E402

from ftc_ros.runtime import GcTrace  # noqa: E402

MS = 1_000_000  # ns


def sampler_with(samples, root=1):
    s = bursts.ProcSampler(period=0.1)
    s.samples, s.root, s.tick_ms, s.cores = samples, root, 10.0, 2
    return s


def stat(idle=0, irq=0, steal=0):
    # user nice system idle iowait irq softirq steal, in clock ticks
    return (0, 0, 0, idle, 0, irq, 0, steal)


def test_a_window_is_put_down_to_what_ran_in_it():
    # pid 10 is the benchmark's child (ours), 20 a stranger; three samples 500 ms apart
    samples = [
        (0, stat(), {10: ("graph_container", 1, 0), 20: ("python", 99, 0)}),
        (500 * MS, stat(idle=50), {10: ("graph_container", 1, 20), 20: ("python", 99, 1)}),
        (1000 * MS, stat(idle=60), {10: ("graph_container", 1, 40), 20: ("python", 99, 45)}),
    ]
    s = sampler_with(samples)
    assert s.ours() == {10}
    gc_events = [(100 * MS, 5 * MS, 2, 1000, 10)]  # a 5 ms full collection at 100 ms
    quiet, busy = bursts.explain(
        [("first half", 0, 500 * MS, 3), ("second half", 500 * MS, 1000 * MS, 7)], s, gc_events
    )
    assert quiet["verdict"] == "gc" and quiet["gc_pauses"] == 1 and quiet["gc_ms"] == 5.0
    assert quiet["ours_cpu_ms"] == 200.0 and quiet["others_cpu_ms"] == 10.0
    assert busy["verdict"] == "other process" and busy["gc_pauses"] == 0
    assert busy["busiest_others"] == [("python (20)", 440.0)]
    assert "7 late; verdict other process" in bursts.describe(busy)


def test_kernel_time_and_nothing_at_all():
    samples = [
        (0, stat(), {10: ("plant", 1, 0)}),
        (1000 * MS, stat(irq=30, steal=10), {10: ("plant", 1, 5)}),
    ]
    s = sampler_with(samples)
    (row,) = bursts.explain([("second 1", 0, 1000 * MS, 2)], s, [])
    assert row["verdict"] == "kernel, hypervisor" and row["kernel_ms"]["irq"] == 300.0
    s.samples[1] = (1000 * MS, stat(irq=1), {10: ("plant", 1, 5)})
    (row,) = bursts.explain([("second 1", 0, 1000 * MS, 2)], s, [])
    assert row["verdict"] == "unexplained"
    s.samples[1] = (1000 * MS, stat(steal=1), {10: ("plant", 1, 5)})
    (row,) = bursts.explain([("second 1", 0, 1000 * MS, 2)], s, [])
    assert row["verdict"] == "hypervisor" and row["kernel_ms"]["steal"] == 10.0
    # a stored row judged again: the same verdict from its fields
    assert "verdict hypervisor" in bursts.describe(row, cores=2)


def test_the_sampler_reads_this_machine():
    s = bursts.ProcSampler(period=0.01)
    s.start()
    s.stop()
    assert len(s.samples) >= 2
    t, cpu, procs = s.samples[-1]
    assert os.getpid() in procs and len(cpu) == len(bursts.STAT_FIELDS)


def test_the_collector_trace_records_real_collections(tmp_path):
    trace = GcTrace()
    gc.callbacks.append(trace)
    try:
        gc.collect(0)
        gc.collect()
    finally:
        gc.callbacks.remove(trace)
    gens = [e[2] for e in trace.events]
    assert 0 in gens and 2 in gens and all(e[1] >= 0 for e in trace.events)
    trace.write(str(tmp_path / "gc"))
    (f,) = tmp_path.glob("gc.*.json")
    assert json.loads(f.read_text())["pid"] == os.getpid()
    got = bursts.read_gc_traces(str(tmp_path / "gc"))
    assert sorted(e[2] for e in got) == sorted(gens)
    assert all(e[4] == os.getpid() for e in got)
