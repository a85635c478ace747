"""Shared helpers of the benchmark scripts: machine description, statistics, JSON output.

Every script in ``bench/`` prints its figures and writes them, together with
:func:`machine_info`, to ``bench/results/<script>.json``.  Nothing here times anything.
"""

from __future__ import annotations

import json
import os
import platform
import statistics
import sys
from datetime import datetime, timezone
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "results"


def cpu_model() -> str:
    """The ``model name`` of the first CPU in /proc/cpuinfo ('' if unreadable)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return ""


def machine_info() -> dict:
    """CPU model, core count, load, Python and numpy versions, date: what a figure depends on."""
    info = {
        "cpu_model": cpu_model(),
        "nproc": os.cpu_count(),
        "loadavg_at_start": list(os.getloadavg()),
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "date": datetime.now(timezone.utc).isoformat(timespec="seconds"),
    }
    try:
        import numpy

        info["numpy"] = numpy.__version__
    except ImportError:
        info["numpy"] = None
    try:
        from importlib.metadata import version

        info["ros-jazzy-rclpy"] = version("ros-jazzy-rclpy")
    except Exception:  # not installed / not a distribution: leave it out
        pass
    info["rmw"] = os.environ.get("RMW_IMPLEMENTATION", "default (rmw_fastrtps_cpp)")
    try:  # what an idle CPU does between ticks depends on it ('none': it always halts)
        info["cpuidle_driver"] = (
            Path("/sys/devices/system/cpu/cpuidle/current_driver").read_text().strip()
        )
    except OSError:
        info["cpuidle_driver"] = None
    return info


def percentile(values, p: float) -> float:
    """The p-th percentile (0-100) of ``values``, nearest-rank on the sorted data."""
    s = sorted(values)
    if not s:
        return float("nan")
    k = max(0, min(len(s) - 1, int(round(p / 100.0 * len(s) + 0.5)) - 1))
    return s[k]


def median(values) -> float:
    return statistics.median(values) if values else float("nan")


def write_results(script: str, figures: dict, machine: dict, out: Path | None = None) -> Path:
    """Write ``{"machine": machine, **figures}`` to ``out`` (default bench/results/<script>.json).

    ``machine`` is :func:`machine_info` taken when the run started (its load average).
    """
    path = Path(out) if out else RESULTS / f"{script}.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"script": script, "machine": machine, **figures}, indent=2) + "\n")
    return path
