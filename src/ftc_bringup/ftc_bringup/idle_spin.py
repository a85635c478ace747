"""Idle spinners: keep every CPU busy at the lowest priority so that none halts between ticks.

The real-time graph idles most of each 1 ms period.  On a virtual machine an idle vCPU halts
to the hypervisor, and the callbacks that wake it run slower (BENCHMARKS.md, section 4).
Where the kernel has a cpuidle driver, the PM QoS request of ``runtime.request_cpu_latency``
makes idle CPUs poll instead; without one (``/sys/devices/system/cpu/cpuidle/current_driver``
is ``none``, as in some guests) the kernel halts anyway and the request does nothing.  Then
one busy loop per CPU under ``SCHED_IDLE`` does what the polling idle state would: the CPU
never halts, and any runnable thread (the graph's, under SCHED_FIFO, or any normal process)
preempts the loop at once.  The cost is the same as polling idle: every CPU at 100 % for the
run.  Each spinner exits by itself once its parent has gone.

    python -m ftc_bringup.idle_spin           # what the runner's --idle-spin auto would do
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from ftc_common.exit_codes import EXIT_OK

#: Where Linux names the cpuidle driver in use ("none" if there is none).
CPUIDLE_DRIVER = Path("/sys/devices/system/cpu/cpuidle/current_driver")

#: The spinner's code: SCHED_IDLE, then spin until the parent process is gone.
_SPIN = """
import os
parent = int(os.environ["FTC_SPIN_PARENT"])
os.sched_setscheduler(0, os.SCHED_IDLE, os.sched_param(0))
while os.getppid() == parent:
    for _ in range(100_000):
        pass
"""


def cpuidle_driver(path: Path = CPUIDLE_DRIVER) -> str:
    """The kernel's cpuidle driver ("none" without one; "unknown" if the file is missing)."""
    try:
        return path.read_text().strip() or "none"
    except OSError:
        return "unknown"


def needed(path: Path = CPUIDLE_DRIVER) -> bool:
    """True where a CPU wake-up latency request cannot keep idle CPUs from halting: the kernel
    runs no cpuidle driver (or does not say which)."""
    return cpuidle_driver(path) in ("none", "unknown")


class IdleSpinners:
    """``count`` SCHED_IDLE busy-loop processes (default: one per CPU), for a ``with`` block."""

    def __init__(self, count: int | None = None):
        self.count = count if count is not None else (os.cpu_count() or 1)
        if self.count < 1:
            raise ValueError(f"count must be >= 1, got {self.count}")
        self.procs: list[subprocess.Popen] = []

    def start(self) -> "IdleSpinners":
        env = {**os.environ, "FTC_SPIN_PARENT": str(os.getpid())}
        self.procs = [
            subprocess.Popen(
                [sys.executable, "-c", _SPIN],
                env=env,
                stdin=subprocess.DEVNULL,
                stdout=subprocess.DEVNULL,
            )
            for _ in range(self.count)
        ]
        return self

    def stop(self) -> None:
        for p in self.procs:
            p.kill()
        for p in self.procs:
            p.wait()
        self.procs = []

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.stop()


def main() -> int:
    driver = cpuidle_driver()
    print(
        f"cpuidle driver: {driver}; idle spinners "
        f"{'needed' if needed() else 'not needed'} for a real-time run "
        f"({os.cpu_count()} CPUs)"
    )
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
