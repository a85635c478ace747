"""Ctrl-C without a traceback, in every phase of a node process.

Importing this module (first thing in a node's module, before the slow imports of rclpy,
numpy and numba) in a node's executable (``lib/<pkg>/<exe>``, ``bin/<exe>``, or the module
run with ``python -m``; not in a test run or a script that imports the nodes) makes SIGINT
and SIGTERM end the process at once with exit code 130 or 143
and no output: until a node spins there is nothing to clean up, and an interrupt inside an
import or a numba compilation would otherwise print a traceback (or worse, inside a ctypes
callback).  :func:`stop_on_signal`, called when the nodes start spinning, makes both
signals *request* a stop instead (:func:`stop_requested`, and the wakers registered with
:func:`on_stop`): :func:`ftc_ros.runtime.spin` returns and the nodes shut down cleanly.
Nothing is raised: an exception raised in a callback that the executor's C++ runs would be
printed as a traceback.  :func:`ignore_signals` keeps a second Ctrl-C from interrupting
the shutdown.
"""

from __future__ import annotations

import os
import signal
import sys

SIGNALS = (signal.SIGINT, signal.SIGTERM)


def _exit_quietly(signum, frame):
    os._exit(128 + signum)


_stop = {"requested": False, "wakers": []}


def _request_stop(signum, frame):
    _stop["requested"] = True
    for wake in list(_stop["wakers"]):
        wake()


def stop_requested() -> bool:
    """Whether SIGINT or SIGTERM came since :func:`stop_on_signal`."""
    return _stop["requested"]


def on_stop(wake) -> None:
    """Call ``wake()`` (from the signal handler, main thread) when a stop is requested."""
    _stop["wakers"].append(wake)


def exit_on_signal() -> None:
    """SIGINT/SIGTERM end the process at once, quietly (start-up)."""
    for sig in SIGNALS:
        signal.signal(sig, _exit_quietly)


def stop_on_signal() -> None:
    """SIGINT/SIGTERM request a stop (spinning)."""
    for sig in SIGNALS:
        signal.signal(sig, _request_stop)


def ignore_signals() -> None:
    """SIGINT/SIGTERM are ignored (clean shutdown under way)."""
    for sig in SIGNALS:
        signal.signal(sig, signal.SIG_IGN)


def _in_an_executable() -> bool:
    path = getattr(sys.modules.get("__main__"), "__file__", None) or ""
    parts = path.replace("\\", "/").split("/")
    return (
        (len(parts) >= 3 and parts[-3] == "lib")
        or (len(parts) >= 2 and parts[-2] == "bin")
        or path.endswith(("_node.py", "cli.py"))
    )


if _in_an_executable():
    exit_on_signal()
