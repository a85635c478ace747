"""What ran while a real-time run's ticks were late: a /proc sampler and the attribution.

``bench/graph_realtime.py`` uses it (``--no-trace`` turns it off):

* :class:`ProcSampler`, a thread of the benchmark's process, reads ``/proc`` every
  ``period`` s (0.1 by default; one sweep costs about 1 ms of CPU with some 80 processes):
  the machine's CPU time by kind (``/proc/stat``: user, system, irq, softirq, steal, iowait)
  and every process's CPU time (``/proc/<pid>/stat``), with its parent, so that the
  benchmark's own descendants (the runner, the node processes, the bag writer) are told
  from every other process on the machine;
* the node processes record the garbage collector's pauses (``ftc_ros.runtime.GcTrace``,
  switched on by the environment variable ``FTC_GC_TRACE``);
* :func:`explain` takes a list of wall-clock windows (the seconds with the most late ticks,
  the longest gaps between two ``/joint_states``) and says for each what ran in it: the
  collector's pauses in the graph's processes, the CPU time of the graph's processes and of
  the others (the busiest by name), and the kernel's share (interrupts, steal, I/O wait),
  with a one-word verdict: ``gc``, ``other process``, ``kernel``, or ``unexplained`` (none
  of them above its mark).

CPU times in ``/proc`` count in clock ticks (10 ms with the usual USER_HZ of 100), so a
window's CPU figures are good to about 10 ms per process and sample; the collector's pauses
are measured to the µs.
"""

from __future__ import annotations

import json
import os
import threading
import time
from pathlib import Path

#: /proc/stat's CPU fields after the label, in order.
STAT_FIELDS = ("user", "nice", "system", "idle", "iowait", "irq", "softirq", "steal")
#: A window is put down to a cause when that cause took at least this much of it: the
#: collector 2 ms; other processes a quarter of one core; the kernel's interrupts and I/O
#: wait a tenth of every core; the hypervisor (steal: the host ran something else on this
#: guest's vCPU) one clock tick, the least /proc/stat counts.
MARK = {"gc_ms": 2.0, "other_cpu_share": 0.25, "kernel_share": 0.1, "steal_ms": 10.0}


def _read(path: str) -> str | None:
    try:
        with open(path, "rb") as f:
            return f.read().decode("ascii", "replace")
    except OSError:
        return None


def _processes() -> dict:
    """pid -> (comm, ppid, CPU clock ticks: utime + stime) of every process now."""
    out = {}
    for name in os.listdir("/proc"):
        if not name.isdigit():
            continue
        text = _read(f"/proc/{name}/stat")
        if text is None:
            continue
        # comm is in parentheses and may hold spaces: split after the last ')'
        head, _, tail = text.rpartition(")")
        comm = head.partition("(")[2]
        f = tail.split()
        out[int(name)] = (comm, int(f[1]), int(f[11]) + int(f[12]))
    return out


def _cpu_stat() -> tuple:
    line = (_read("/proc/stat") or "cpu").splitlines()[0].split()
    return tuple(int(x) for x in line[1 : 1 + len(STAT_FIELDS)])


class ProcSampler(threading.Thread):
    """Samples ``/proc`` every ``period`` s until :meth:`stop`: ``samples`` is a list of
    (wall ns, /proc/stat CPU fields, processes)."""

    def __init__(self, period: float = 0.1, exclude=()):
        super().__init__(daemon=True, name="proc-sampler")
        self.period = period
        #: pids that descend from the benchmark but are not the graph's (a load it started)
        self.exclude = set(exclude)
        self.samples = []
        self._halt = threading.Event()
        self.root = os.getpid()
        self.tick_ms = 1000.0 / os.sysconf("SC_CLK_TCK")
        self.cores = os.cpu_count() or 1

    def run(self) -> None:
        while not self._halt.is_set():
            self.samples.append((time.time_ns(), _cpu_stat(), _processes()))
            self._halt.wait(self.period)

    def stop(self) -> None:
        self._halt.set()
        self.join()
        self.samples.append((time.time_ns(), _cpu_stat(), _processes()))

    def ours(self) -> set:
        """The pids that descend from the benchmark's process (seen in any sample), but
        those of ``exclude``."""
        parent = {}
        for _, _, procs in self.samples:
            for pid, (_, ppid, _) in procs.items():
                parent[pid] = ppid
        mine = set()
        for pid in set(parent) - self.exclude:
            p, seen = pid, set()
            while p in parent and p not in seen:
                if parent[p] == self.root:
                    mine.add(pid)
                    break
                seen.add(p)
                p = parent[p]
        return mine


def read_gc_traces(prefix: str) -> list:
    """Every (wall ns, pause ns, generation, collected, pid) the node processes wrote under
    ``prefix`` (``<prefix>.<pid>.json``)."""
    events = []
    base = Path(prefix)
    for f in sorted(base.parent.glob(base.name + ".*.json")):
        try:
            d = json.loads(f.read_text())
        except (OSError, ValueError):
            continue
        events += [(*e, d["pid"]) for e in d["events"]]
    return sorted(events)


def window_usage(sampler: ProcSampler, start_ns: int, end_ns: int) -> dict:
    """CPU ms per process (ours and others) and per kernel kind over the samples that cover
    [start_ns, end_ns] (the sample before it to the sample after it)."""
    s = sampler.samples
    i = max(0, max((k for k, x in enumerate(s) if x[0] <= start_ns), default=0))
    j = min((k for k, x in enumerate(s) if x[0] >= end_ns), default=len(s) - 1)
    if j <= i:
        j = min(i + 1, len(s) - 1)
    (t0, st0, p0), (t1, st1, p1) = s[i], s[j]
    ms = sampler.tick_ms
    kinds = {k: (b - a) * ms for k, a, b in zip(STAT_FIELDS, st0, st1, strict=True)}
    mine = sampler.ours()
    ours, others = {}, {}
    for pid, (comm, _, cpu) in p1.items():
        before = p0.get(pid, (comm, 0, 0))[2] if pid in p0 else 0
        d = (cpu - before) * ms
        if d <= 0:
            continue
        into = ours if pid in mine else others
        key = f"{comm} ({pid})"
        into[key] = into.get(key, 0.0) + d
    return {
        "from_ns": t0,
        "to_ns": t1,
        "span_ms": (t1 - t0) / 1e6,
        "ours_ms": ours,
        "others_ms": others,
        "kernel_ms": {k: kinds[k] for k in ("irq", "softirq", "steal", "iowait")},
        "idle_ms": kinds["idle"],
    }


def explain(windows, sampler: ProcSampler, gc_events) -> list:
    """For each (label, start ns, end ns, late ticks) window: what ran in it (a dict)."""
    out = []
    for label, a, b, late in windows:
        use = window_usage(sampler, a, b)
        pauses = [e for e in gc_events if a - e[1] <= e[0] <= b]
        gc_ms = sum(e[1] for e in pauses) / 1e6
        others = sum(use["others_ms"].values())
        out.append(
            {
                "window": label,
                "late_ticks": late,
                "start_ns": a,
                "end_ns": b,
                "gc_pauses": len(pauses),
                "gc_ms": gc_ms,
                "gc_longest_ms": max((e[1] for e in pauses), default=0) / 1e6,
                "gc_generations": sorted({e[2] for e in pauses}),
                "ours_cpu_ms": sum(use["ours_ms"].values()),
                "others_cpu_ms": others,
                "busiest_others": sorted(use["others_ms"].items(), key=lambda x: -x[1])[:3],
                "busiest_ours": sorted(use["ours_ms"].items(), key=lambda x: -x[1])[:3],
                "kernel_ms": use["kernel_ms"],
                "sampled_span_ms": use["span_ms"],
            }
        )
        out[-1]["verdict"] = verdict(out[-1], sampler.cores)
    return out


def verdict(row: dict, cores: int) -> str:
    """What a window of :func:`explain` is put down to (:data:`MARK`): ``gc``, ``other
    process``, ``kernel``, ``hypervisor`` (steal), several of them, or ``unexplained``."""
    span = max(row["sampled_span_ms"], 1e-9)
    k = row["kernel_ms"]
    causes = []
    if row["gc_ms"] >= MARK["gc_ms"]:
        causes.append("gc")
    if row["others_cpu_ms"] >= MARK["other_cpu_share"] * span:
        causes.append("other process")
    if k["irq"] + k["softirq"] + k["iowait"] >= MARK["kernel_share"] * span * cores:
        causes.append("kernel")
    if k["steal"] >= MARK["steal_ms"]:
        causes.append("hypervisor")
    return ", ".join(causes) or "unexplained"


def describe(row: dict, cores: int | None = None) -> str:
    """One line for a window of :func:`explain` (its verdict judged again with ``cores``,
    when given: a stored row read with today's :data:`MARK`)."""
    if cores is not None:
        row = {**row, "verdict": verdict(row, cores)}
    k = row["kernel_ms"]
    busy = ", ".join(f"{n} {v:.0f}" for n, v in row["busiest_others"]) or "none"
    gens = "/".join(map(str, row["gc_generations"])) or "-"
    return (
        f"{row['window']}: {row['late_ticks']} late; verdict {row['verdict']}; gc "
        f"{row['gc_pauses']} pauses {row['gc_ms']:.2f} ms (longest {row['gc_longest_ms']:.2f}"
        f" ms, gen {gens}); CPU ms over {row['sampled_span_ms']:.0f} ms sampled: graph "
        f"{row['ours_cpu_ms']:.0f}, others {row['others_cpu_ms']:.0f} ({busy}); kernel irq "
        f"{k['irq']:.0f} softirq {k['softirq']:.0f} steal {k['steal']:.0f} iowait "
        f"{k['iowait']:.0f}"
    )
