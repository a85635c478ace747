"""The life of a node process: executor, real-time priority, CPU wake-up latency, exit codes."""

from __future__ import annotations

#: Executors a node can spin with (environment variable FTC_EXECUTOR, default "single").
EXECUTORS = ("single", "events")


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


def spin(nodes, kind: str | None = None) -> None:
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
    kind = kind or os.environ.get("FTC_EXECUTOR", "single")
    if kind not in EXECUTORS:
        raise ValueError(f"FTC_EXECUTOR={kind!r}: must be one of {', '.join(EXECUTORS)}")
    context = nodes[0].context
    # Before the executor exists: its own threads inherit the policy; the middleware's,
    # created with the context, keep the normal one (all under SCHED_FIFO was worse).
    raise_priority(nodes[0].get_logger())
    request_cpu_latency(nodes[0].get_logger())
    # What start-up built (rclpy, numba, the nodes: 130,000 objects in the container) stays;
    # left to the collector, a full collection of it stops the loop for 35 ms.
    gc.collect()
    gc.freeze()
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


def run_node(make_node, label: str, args=None, on_exit=None) -> int:
    """The whole life of a node process, as every node's ``main()`` runs it; the exit code.

    One node: :func:`run_nodes` with ``[(make_node, on_exit)]``.
    """
    return run_nodes([(make_node, on_exit)], label, args)


def run_nodes(factories, label: str, args=None) -> int:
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
    """
    import sys

    import rclpy
    from rclpy.exceptions import ParameterException
    from rclpy.executors import ExternalShutdownException
    from rclpy.signals import SignalHandlerOptions

    from ftc_ros import interrupt

    interrupt.exit_on_signal()
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except Exception as err:  # noqa: BLE001 (rcl's RCLError: e.g. a params file it cannot parse)
        print(f"{label}: {err}", file=sys.stderr)
        return 2
    nodes = []
    try:
        for make_node, on_exit in factories:
            nodes.append((make_node(), on_exit))
    except (ValueError, OSError, ParameterException) as err:
        print(f"{label}: {err}", file=sys.stderr)
        for node, _ in nodes:
            node.destroy_node()
        rclpy.try_shutdown()
        return 2
    code = 0
    try:
        interrupt.stop_on_signal()
        spin([node for node, _ in nodes])
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except ValueError as err:  # a bad FTC_EXECUTOR, FTC_RT_PRIORITY or FTC_CPU_LATENCY_US
        print(f"{label}: {err}", file=sys.stderr)
        code = 2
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
