"""The life of a node process: executor, real-time priority, CPU wake-up latency, exit codes.

A process's settings come, in this order of precedence, from its own command-line options
(``--executor``, ``--rt-priority``, ``--cpu-latency``, before ``--ros-args``: what the
scenario runner passes to the container and to every node process), else from the
environment variables FTC_EXECUTOR, FTC_RT_PRIORITY and FTC_CPU_LATENCY_US, else from the
defaults (single-threaded executor, normal scheduling, no CPU latency request)::

    ros2 run ftc_bringup graph_container --executor events --rt-priority 50 --cpu-latency 0 \
        --ros-args --params-file scenario.yaml
    ros2 run puma_sim plant --rt-priority 50 --ros-args --params-file scenario.yaml
"""

from __future__ import annotations

from dataclasses import dataclass

from ftc_common.exit_codes import EXIT_OK, EXIT_USAGE

#: Executors a node can spin with (environment variable FTC_EXECUTOR, default "single").
EXECUTORS = ("single", "events")
#: Environment variable: the executor (one of EXECUTORS) when no ``--executor`` is given.
EXECUTOR_ENV = "FTC_EXECUTOR"


#: Environment variable: a path prefix.  When set, a node process records every pause of the
#: garbage collector while it spins and writes them at exit to ``<prefix>.<pid>.json``
#: (:class:`GcTrace`; ``bench/graph_realtime.py`` sets it to tell its late ticks' causes).
GC_TRACE_ENV = "FTC_GC_TRACE"


class GcTrace:
    """The collector's pauses as they happen: ``events`` holds (wall clock ns at the start,
    pause ns, generation, objects collected) per collection; a ``gc.callbacks`` entry."""

    def __init__(self):
        import time

        self._wall, self._mono = time.time_ns, time.perf_counter_ns
        self.events = []
        self._start = (0, 0)

    def __call__(self, phase, info) -> None:
        if phase == "start":
            self._start = (self._wall(), self._mono())
        else:
            wall, mono = self._start
            self.events.append((wall, self._mono() - mono, info["generation"], info["collected"]))

    def write(self, prefix: str) -> None:
        """The events as JSON (``{"pid", "events": [[wall_ns, pause_ns, gen, collected]]}``)
        to ``<prefix>.<pid>.json``; a file that cannot be written is skipped silently (a
        measurement aid, never a reason for a node to fail)."""
        import json
        import os

        try:
            with open(f"{prefix}.{os.getpid()}.json", "w", encoding="utf-8") as f:
                json.dump({"pid": os.getpid(), "events": self.events}, f)
        except OSError:
            pass


#: Environment variable: SCHED_FIFO priority (1-99) of the thread spinning a process's
#: nodes; 0 or unset = the normal scheduler.  The runner sets it for real-time runs.
RT_PRIORITY_ENV = "FTC_RT_PRIORITY"


def raise_priority(logger, priority: int | None = None) -> bool:
    """Run this thread, and the threads it creates afterwards, under SCHED_FIFO.

    ``priority`` (default: $FTC_RT_PRIORITY, else 0 = leave the scheduler alone): what a
    real-time control loop uses on Linux (ros2_control's controller manager asks for 50)
    so that no ordinary process preempts it.  Without the permission (CAP_SYS_NICE or an
    rtprio limit) it warns and runs at normal priority; True if the priority was set.
    """
    import os

    if priority is None:
        text = os.environ.get(RT_PRIORITY_ENV, "0") or "0"
        try:
            priority = int(text)
        except ValueError:
            raise ValueError(f"{RT_PRIORITY_ENV}={text!r}: must be an integer 0-99") from None
    if not 0 <= priority <= 99:
        raise ValueError(f"{RT_PRIORITY_ENV}={priority}: must be 0 (off) to 99")
    if priority == 0:
        return False
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except (PermissionError, OSError) as err:
        logger.warning(
            f"could not run under SCHED_FIFO priority {priority} ({err}): "
            "normal priority, real-time timing will be worse"
        )
        return False
    logger.info(f"spinning under SCHED_FIFO priority {priority}")
    return True


#: Environment variable: CPU wake-up latency (µs) to request for the process's life; unset
#: or empty = no request (the runner sets 0 in real time).
CPU_LATENCY_ENV = "FTC_CPU_LATENCY_US"
_cpu_latency_request = None  # the open /dev/cpu_dma_latency: the request lasts as long


def request_cpu_latency(logger, microseconds: int | None = None) -> bool:
    """Ask the kernel to keep every CPU's wake-up latency at most ``microseconds`` while
    this process lives (Linux PM QoS: write it to ``/dev/cpu_dma_latency`` and keep the file
    open), as cyclictest and tuned's latency-performance profile do.

    ``microseconds`` (default: $FTC_CPU_LATENCY_US, unset or empty = no request).  With 0
    an idle CPU polls instead of halting: here, a virtual machine whose idle vCPUs halt to
    the hypervisor, the loop's callbacks then run 25-40 % faster after each idle gap and
    real time at 1 kHz is late 9-35 times less often (BENCHMARKS.md, section 4).  The
    cost is CPU time burnt while idle.  Without the permission (the file is root's) it
    warns and goes on; True if the request holds.
    """
    import os
    import struct

    global _cpu_latency_request
    if microseconds is None:
        text = os.environ.get(CPU_LATENCY_ENV, "")
        if not text:
            return False
        try:
            microseconds = int(text)
        except ValueError:
            raise ValueError(
                f"{CPU_LATENCY_ENV}={text!r}: must be an integer >= 0 "
                "(µs), or empty for no request"
            ) from None
    if microseconds < 0:
        raise ValueError(f"{CPU_LATENCY_ENV}={microseconds}: must be >= 0 µs")
    try:
        fd = os.open("/dev/cpu_dma_latency", os.O_WRONLY)
    except OSError as err:
        logger.warning(
            f"could not request a CPU wake-up latency of {microseconds} µs "
            f"({err}): real-time timing will be worse"
        )
        return False
    os.write(fd, struct.pack("=i", microseconds))
    if _cpu_latency_request is not None:
        os.close(_cpu_latency_request)
    _cpu_latency_request = fd
    logger.info(f"holding a CPU wake-up latency request of {microseconds} µs")
    return True


@dataclass(frozen=True)
class ProcessSettings:
    """Executor, SCHED_FIFO priority (0 = normal) and CPU wake-up latency request (µs, None
    = no request) of a node process; None in a field = take the environment's value."""

    executor: str | None = None
    rt_priority: int | None = None
    cpu_latency_us: int | None = None
    #: True when ``--cpu-latency off`` was given: no request, whatever the environment says.
    cpu_latency_off: bool = False


def _cpu_latency_arg(text: str):
    if text == "off":
        return "off"
    if not text.isdigit():
        raise ValueError(f"must be a whole number of µs >= 0 or 'off', got {text!r}")
    return int(text)


def add_process_arguments(ap) -> None:
    """The process options (``--executor``, ``--rt-priority``, ``--cpu-latency``) on an
    argparse parser; read them back with :func:`settings_from_args`."""
    import argparse

    def latency(text):
        try:
            return _cpu_latency_arg(text)
        except ValueError as err:
            raise argparse.ArgumentTypeError(str(err)) from None

    ap.add_argument(
        "--executor",
        choices=EXECUTORS,
        default=None,
        help=f"rclpy executor (default: ${EXECUTOR_ENV}, else single)",
    )
    ap.add_argument(
        "--rt-priority",
        type=int,
        choices=range(100),
        default=None,
        metavar="0-99",
        help=f"SCHED_FIFO priority of the executor thread, 0 = normal scheduling "
        f"(default: ${RT_PRIORITY_ENV}, else 0)",
    )
    ap.add_argument(
        "--cpu-latency",
        type=latency,
        default=None,
        metavar="US|off",
        help=f"CPU wake-up latency (µs) to request while the process lives, off = none "
        f"(default: ${CPU_LATENCY_ENV}, else none)",
    )


def settings_from_args(ns) -> ProcessSettings:
    """The :class:`ProcessSettings` of options parsed with :func:`add_process_arguments`."""
    off = ns.cpu_latency == "off"
    return ProcessSettings(
        executor=ns.executor,
        rt_priority=ns.rt_priority,
        cpu_latency_us=None if off else ns.cpu_latency,
        cpu_latency_off=off,
    )


#: The executor kind :func:`run_nodes` resolved for this process (None before it runs).
_process_executor: str | None = None


def process_executor() -> str:
    """The executor this process spins its nodes with: what :func:`run_nodes` resolved
    from ``--executor``, else $FTC_EXECUTOR, else ``single`` (for a node that must know
    before it spins, e.g. the recorder: EventsExecutor cannot take message info)."""
    import os

    return _process_executor or os.environ.get(EXECUTOR_ENV, "single")


def process_argv(executor: str, rt_priority: int, cpu_latency: str) -> list:
    """The command-line options that give a node process these settings (``cpu_latency``:
    µs as text, or "off")."""
    return [
        "--executor",
        executor,
        "--rt-priority",
        str(rt_priority),
        "--cpu-latency",
        str(cpu_latency),
    ]


def parse_process_settings(argv) -> ProcessSettings:
    """The process options among ``argv`` (a node's argv without its ROS arguments; other
    options are left alone).  ValueError for a bad value."""
    import argparse

    class Parser(argparse.ArgumentParser):
        def error(self, message):
            raise ValueError(message)

    ap = Parser(add_help=False)
    add_process_arguments(ap)
    ns, _ = ap.parse_known_args(list(argv))
    return settings_from_args(ns)


def spin(nodes, kind: str | None = None, settings: ProcessSettings | None = None) -> None:
    """Spin a node, or several nodes on one executor, until their context shuts down.

    ``kind`` (default: environment variable FTC_EXECUTOR, else ``single``): ``single`` is
    rclpy's SingleThreadedExecutor; ``events`` is rclpy.experimental.EventsExecutor,
    measured cheaper per message here (BENCHMARKS.md).  With these wheels EventsExecutor's
    ``spin()`` without a timeout never runs a callback nor returns on SIGINT; its
    ``spin_until_future_complete`` with a timeout does both and dispatches every event of
    the timeout in C++ (``spin_once`` would return to Python after each one).
    """
    import gc
    import os

    from rclpy._rclpy_pybind11 import RCLError
    from rclpy.executors import SingleThreadedExecutor

    from ftc_ros.interrupt import on_stop, stop_requested

    nodes = list(nodes) if isinstance(nodes, (list, tuple)) else [nodes]
    settings = settings or ProcessSettings()
    kind = kind or settings.executor or os.environ.get(EXECUTOR_ENV, "single")
    if kind not in EXECUTORS:
        raise ValueError(f"{EXECUTOR_ENV}={kind!r}: must be one of {', '.join(EXECUTORS)}")
    context = nodes[0].context
    # Before the executor exists: its own threads inherit the policy; the middleware's,
    # created with the context, keep the normal one (all under SCHED_FIFO was worse).
    raise_priority(nodes[0].get_logger(), settings.rt_priority)
    if not settings.cpu_latency_off:
        request_cpu_latency(nodes[0].get_logger(), settings.cpu_latency_us)
    # What start-up built (rclpy, numba, the nodes: 130,000 objects in the container) stays;
    # left to the collector, a full collection of it stops the loop for 35 ms.
    gc.collect()
    gc.freeze()
    trace_to = os.environ.get(GC_TRACE_ENV)
    trace = GcTrace() if trace_to else None
    if trace is not None:
        gc.callbacks.append(trace)
    if kind == "single":
        executor = SingleThreadedExecutor(context=context)
    else:
        from rclpy.experimental import EventsExecutor

        executor = EventsExecutor(context=context)
    try:
        for node in nodes:
            executor.add_node(node)
        # Until shutdown or a stop requested by SIGINT/SIGTERM (ftc_ros.interrupt).
        if kind == "single":
            while context.ok() and not stop_requested():
                executor.spin_once(timeout_sec=0.1)
        else:
            from rclpy.task import Future

            stop = Future()
            on_stop(lambda: stop.done() or stop.set_result(None))
            while context.ok() and not stop_requested():
                executor.spin_until_future_complete(stop, timeout_sec=1.0)
    except RCLError:
        # A signal that shuts the context down while the executor builds its wait set
        # surfaces as "context is not valid" rather than ExternalShutdownException.
        if context.ok():
            raise
    finally:
        executor.shutdown()
        if trace is not None:
            gc.callbacks.remove(trace)
            trace.write(trace_to)


def run_node(make_node, label: str, args=None, on_exit=None) -> int:
    """The whole life of a node process, as every node's ``main()`` runs it; the exit code.

    One node: :func:`run_nodes` with ``[(make_node, on_exit)]``.
    """
    return run_nodes([(make_node, on_exit)], label, args)


def run_nodes(factories, label: str, args=None, settings: ProcessSettings | None = None) -> int:
    """The whole life of a process of one or more nodes on one executor; the exit code.

    ``factories`` is a sequence of ``(make_node, on_exit)``.  Start-up errors (a parameter
    file rcl cannot parse, a parameter out of range, a file that cannot be read) are printed
    on one line prefixed with ``label`` and exit with 2, without a traceback.  The nodes then
    spin (:func:`spin`) until SIGINT/SIGTERM or shutdown; then, while the context is still
    valid, each node's ``shutdown_hooks`` run (e.g. its last refusal report), each
    ``on_exit(node)`` (may be None) runs before its node is destroyed (e.g. to close a bag),
    and the process exits with 0 (2 for a bad FTC_EXECUTOR, FTC_RT_PRIORITY or
    FTC_CPU_LATENCY_US).  The signals are Python's (:mod:`ftc_ros.interrupt`), not rclpy's:
    rclpy's handler would shut the context down before the nodes could say goodbye, and a
    Ctrl-C before the nodes spin ends the process quietly, without a traceback.

    ``settings`` (default: the process options ``--executor``, ``--rt-priority`` and
    ``--cpu-latency`` found in ``args``, default ``sys.argv``, before ``--ros-args``; a bad
    one exits with 2) take precedence over those environment variables.
    """
    import sys

    import rclpy
    from rclpy.exceptions import ParameterException
    from rclpy.executors import ExternalShutdownException
    from rclpy.signals import SignalHandlerOptions
    from rclpy.utilities import remove_ros_args

    from ftc_ros import interrupt

    interrupt.exit_on_signal()
    try:
        argv = sys.argv if args is None else args
        if settings is None:
            settings = parse_process_settings(remove_ros_args(argv)[1:])
        global _process_executor
        _process_executor = settings.executor
        rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    except Exception as err:  # noqa: BLE001 (rcl's RCLError: e.g. a params file it cannot parse)
        print(f"{label}: {err}", file=sys.stderr)
        return EXIT_USAGE
    nodes = []
    try:
        for make_node, on_exit in factories:
            nodes.append((make_node(), on_exit))
    except (ValueError, OSError, ParameterException) as err:
        print(f"{label}: {err}", file=sys.stderr)
        for node, _ in nodes:
            node.destroy_node()
        rclpy.try_shutdown()
        return EXIT_USAGE
    code = EXIT_OK
    try:
        interrupt.stop_on_signal()
        spin([node for node, _ in nodes], settings=settings)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except ValueError as err:  # a bad FTC_EXECUTOR, FTC_RT_PRIORITY or FTC_CPU_LATENCY_US
        print(f"{label}: {err}", file=sys.stderr)
        code = EXIT_USAGE
    finally:
        interrupt.ignore_signals()
        for node, _ in nodes:
            for hook in getattr(node, "shutdown_hooks", ()):
                hook()
        for node, on_exit in nodes:
            if on_exit is not None:
                on_exit(node)
            node.destroy_node()
        rclpy.try_shutdown()
    return code
