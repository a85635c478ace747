"""Node processes started the way ``ros2 run`` starts them.

``ros2 run <pkg> <exe>`` looks the package up in the ament index
(``AMENT_PREFIX_PATH``) and runs ``<prefix>/lib/<pkg>/<exe>``; :func:`executable_path`
does exactly that, so what runs here is what runs on a full ROS 2 install.  This is
process management for the scenario runner and the tests, as ``launch`` would do it;
it is not a replacement for ros2cli.
"""

from __future__ import annotations

import os
import signal
import subprocess
from pathlib import Path

from ament_index_python.packages import PackageNotFoundError, get_package_prefix


def executable_path(package: str, executable: str) -> Path:
    """``<prefix>/lib/<package>/<executable>`` from the ament index, as ``ros2 run`` finds it."""
    try:
        prefix = get_package_prefix(package)
    except PackageNotFoundError:
        raise FileNotFoundError(
            f"package '{package}' is not in the ament index (AMENT_PREFIX_PATH="
            f"{os.environ.get('AMENT_PREFIX_PATH', '')!r}); build and source the workspace"
        ) from None
    path = Path(prefix) / "lib" / package / executable
    if not (path.is_file() and os.access(path, os.X_OK)):
        raise FileNotFoundError(f"no executable '{executable}' in package '{package}' ({path})")
    return path


def share_path(package: str, *parts: str) -> Path:
    """A file in ``<prefix>/share/<package>/``."""
    return Path(get_package_prefix(package)) / "share" / package / Path(*parts)


def ros_args(params: dict | None = None, params_files=(), remaps: dict | None = None) -> list:
    """``--ros-args`` arguments: parameter files first, then ``-p`` overrides, then remaps."""
    args = ["--ros-args"]
    for f in params_files:
        args += ["--params-file", str(f)]
    for k, v in (params or {}).items():
        args += ["-p", f"{k}:={_param_text(v)}"]
    for k, v in (remaps or {}).items():
        args += ["-r", f"{k}:={v}"]
    return args


def _param_text(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (list, tuple)):
        return "[" + ",".join(_param_text(x) for x in v) + "]"
    if isinstance(v, float):
        return repr(v)
    return str(v)


def pids_with(*words) -> list:
    """PIDs of the processes whose command line contains every word (read from /proc)."""
    out = []
    for entry in os.listdir("/proc"):
        try:
            cmd = Path(f"/proc/{entry}/cmdline").read_bytes().replace(b"\0", b" ").decode()
        except (OSError, ValueError):
            continue
        if entry.isdigit() and all(w in cmd for w in words):
            out.append(int(entry))
    return out


class NodeProcess:
    """One node executable as a child process, with its output in a log file.

    Stop it with :meth:`stop`: SIGINT first (rclpy shuts down cleanly), then SIGTERM,
    then SIGKILL, each after ``timeout`` seconds (a process stopped by SIGSTOP is continued
    first, so that it can take the SIGINT).
    """

    def __init__(
        self,
        package: str,
        executable: str,
        args=(),
        env: dict | None = None,
        log_path: Path | None = None,
    ):
        self.package, self.executable = package, executable
        self.cmd = [str(executable_path(package, executable)), *map(str, args)]
        self.env = {**os.environ, **(env or {})}
        self.log_path = Path(log_path) if log_path else None
        self.proc: subprocess.Popen | None = None
        self._log = None

    @property
    def name(self) -> str:
        return f"{self.package}/{self.executable}"

    def start(self) -> "NodeProcess":
        if self.log_path:
            self.log_path.parent.mkdir(parents=True, exist_ok=True)
            self._log = open(self.log_path, "wb")
        self.proc = subprocess.Popen(
            self.cmd,
            env=self.env,
            stdin=subprocess.DEVNULL,
            stdout=self._log or subprocess.DEVNULL,
            stderr=subprocess.STDOUT,
        )
        return self

    def alive(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def cpu_seconds(self) -> float | None:
        """User + system CPU time the running process has used (s), from /proc; None if gone."""
        try:
            fields = Path(f"/proc/{self.proc.pid}/stat").read_text().rsplit(")", 1)[1].split()
        except (AttributeError, OSError, IndexError):
            return None
        # fields[11], fields[12]: utime, stime in clock ticks (proc(5), counted after the name)
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")

    def stop(self, timeout: float = 10.0) -> int | None:
        """Stop the process; return its exit code (negative: the signal that ended it)."""
        if self.proc is None:
            return None
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
            if self.proc.poll() is not None:
                break
            self.proc.send_signal(sig)
            if sig == signal.SIGINT:
                self.proc.send_signal(signal.SIGCONT)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                continue
        if self._log:
            self._log.close()
            self._log = None
        return self.proc.returncode

    def output(self) -> str:
        """What the process printed so far (its log file)."""
        return (
            self.log_path.read_text(errors="replace")
            if self.log_path and self.log_path.exists()
            else ""
        )

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.stop()
