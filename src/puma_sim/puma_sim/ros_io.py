"""Graph contract shared by every node: topic names, QoS, and message conversion.

This is the one rclpy-facing module of ``puma_sim``; the numerical cores never
import it.  Every node validates what it receives with :func:`joint_vector` or
:func:`array_vector`, which raise :class:`BadMessage` with the reason, and counts
refusals with :class:`Refusals`.
"""

from __future__ import annotations

import math

from builtin_interfaces.msg import Time
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from puma_sim import cdr
from puma_sim.joints import JOINT_NAMES, N_JOINTS

# --- topics of the graph contract (README, "Graph") -------------------------------
JOINT_STATES = "/joint_states"                     # sensor_msgs/JointState, positions only
GROUND_TRUTH = "/puma_sim/ground_truth"            # sensor_msgs/JointState, q, qd, applied tau
CLOCK = "/clock"                                   # rosgraph_msgs/Clock
TORQUE = "/ftc_controller/torque"                  # sensor_msgs/JointState, effort = tau (N*m)
REFERENCE = "/ftc_controller/reference"            # sensor_msgs/JointState, q_d, qd_d, qdd_d
FAULT = "/fault_injector/fault"                    # std_msgs/Float64MultiArray (rad/s^2)
FAULT_STATE = "/fault_injector/state"              # diagnostic_msgs/DiagnosticStatus-like state
VELOCITY_ESTIMATE = "/ftc_observers/velocity"      # sensor_msgs/JointState, x1_hat, x2_hat
UNCERTAINTY_ESTIMATE = "/ftc_observers/uncertainty"  # std_msgs/Float64MultiArray (rad/s^2)
FAULT_ESTIMATE = "/ftc_observers/fault"            # std_msgs/Float64MultiArray (rad/s^2)
DIAGNOSTICS = "/diagnostics"                       # diagnostic_msgs/DiagnosticArray
FAULT_STATUS = "/ftc_observers/fault_status"      # std_msgs/Float64MultiArray, 0/1 per joint (latched)
FAULT_ONSET = "/ftc_observers/fault_onset"        # std_msgs/Float64MultiArray, onset (s) or NaN (latched)

#: Reliable, keep-last QoS of the fixed-rate data topics: in lockstep nothing may be lost.
#: The depth is what a publisher keeps for a subscriber that falls behind: 2000 samples, 2 s
#: at 1 kHz, 1.3 s of lockstep at 1,500 ticks/s.  A recorder stalled for 0.5 s lost ~300
#: ticks of every topic with 100, and up to 18 with 1000 once lockstep ran at 1,500 ticks/s
#: (test_reliability_graph, BENCHMARKS.md section 5).
DATA_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=2000,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)
#: Latched state topics (the fault injector's state): late joiners get the last value.
LATCHED_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)


def stamp(ns: int) -> Time:
    """builtin_interfaces/Time from integer nanoseconds."""
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def stamp_ns(t: Time) -> int:
    """Integer nanoseconds of a builtin_interfaces/Time."""
    return t.sec * 1_000_000_000 + t.nanosec


class BadMessage(ValueError):
    """A message refused at the graph's boundary; ``reason`` is a short counter key."""

    def __init__(self, reason: str, detail: str):
        super().__init__(f"{reason}: {detail}")
        self.reason = reason


def _finite_vector(values, what: str, limit: float | None = None):
    if len(values) != N_JOINTS:
        raise BadMessage("wrong_length", f"{what} has {len(values)} values, expected {N_JOINTS}")
    out = tuple(float(v) for v in values)
    if not all(math.isfinite(v) for v in out):
        raise BadMessage("non_finite", f"{what} contains NaN or inf: {list(out)}")
    if limit is not None and max(abs(v) for v in out) > limit:
        raise BadMessage("out_of_range", f"{what} exceeds {limit:g} in magnitude: {list(out)}")
    return out


def joint_vector(msg, field: str, limit: float | None = None):
    """The ``field`` ('position', 'velocity' or 'effort') of a JointState, in joint order.

    The message must name exactly ``joint_1..joint_3`` (any order: values are
    reordered by name) and carry three finite values in ``field``.
    """
    names = list(msg.name)
    if sorted(names) != sorted(JOINT_NAMES):
        raise BadMessage("wrong_names", f"joint names {names}, expected {list(JOINT_NAMES)}")
    values = _finite_vector(getattr(msg, field), f"JointState.{field}", limit)
    if names != list(JOINT_NAMES):
        by_name = dict(zip(names, values))
        values = tuple(by_name[n] for n in JOINT_NAMES)
    return values


def array_vector(msg, limit: float | None = None):
    """The three finite values of a Float64MultiArray, one per joint."""
    return _finite_vector(msg.data, "Float64MultiArray.data", limit)


class Refusals:
    """Counts refused messages by reason and warns, throttled, through a node's logger."""

    def __init__(self, logger, topic: str, throttle_s: float = 1.0):
        self.counts: dict[str, int] = {}
        self._logger = logger
        self._topic = topic
        self._throttle = throttle_s

    @property
    def total(self) -> int:
        return sum(self.counts.values())

    def refuse(self, err: BadMessage) -> None:
        self.counts[err.reason] = self.counts.get(err.reason, 0) + 1
        self._logger.warning(
            f"refused message on {self._topic} ({err}); holding the last valid value "
            f"[{self.total} refused so far]",
            throttle_duration_sec=self._throttle)


#: Decoder of each message type the nodes subscribe to (raw, see :func:`subscribe`).
DECODERS = {JointState: cdr.decode_joint_state,
            Float64MultiArray: cdr.decode_float64_multi_array, Clock: cdr.decode_clock}


def subscribe(node, msg_type, topic: str, callback, refusals: Refusals, qos=DATA_QOS,
              wrap=None):
    """A raw subscription whose bytes :mod:`puma_sim.cdr` decodes before ``callback``.

    ``callback`` gets a view with the message's field names, as it would a message.  Bytes
    that are not a well-formed ``msg_type`` are refused (reason ``malformed``) and counted
    in ``refusals``.  ``wrap`` (e.g. :meth:`CallbackTime.wrap`) wraps decoding and callback.
    rclpy's own conversion costs about 10 µs more per message (BENCHMARKS.md, section 6).
    """
    decode = DECODERS[msg_type]

    def on_bytes(data: bytes) -> None:
        try:
            msg = decode(data)
        except BadMessage as err:
            refusals.refuse(err)
            return
        callback(msg)
    return node.create_subscription(msg_type, topic, wrap(on_bytes) if wrap else on_bytes,
                                    qos, raw=True)


def publish_joint_state(publisher, stamp_ns: int, position=(), velocity=(), effort=()) -> None:
    """Publish a JointState of the three joints, serialized by :mod:`puma_sim.cdr`."""
    publisher.publish(cdr.encode_joint_state(stamp_ns, JOINT_NAMES, position, velocity, effort))


def publish_array(publisher, values) -> None:
    """Publish a Float64MultiArray (empty layout), serialized by :mod:`puma_sim.cdr`."""
    publisher.publish(cdr.encode_float64_multi_array(values))


class CallbackTime:
    """Wall time a node spends inside its callbacks, for its ``/diagnostics``.

    Wrap every subscription and timer callback with :meth:`wrap`; :meth:`key_values` gives
    the mean time per tick (all callbacks of the tick together, µs) and the longest single
    callback (µs).  Taking a message happens in the executor, before the callback, and is
    not included; decoding a raw message (:func:`subscribe`) is.
    """

    def __init__(self):
        self.total_ns = 0
        self.calls = 0
        self.max_ns = 0

    def wrap(self, callback):
        import time

        def timed(*args):
            t0 = time.perf_counter_ns()
            try:
                return callback(*args)
            finally:
                dt = time.perf_counter_ns() - t0
                self.total_ns += dt
                self.calls += 1
                self.max_ns = max(self.max_ns, dt)
        return timed

    def key_values(self, ticks: int) -> list:
        from diagnostic_msgs.msg import KeyValue

        return [KeyValue(key="callback_us_per_tick",
                         value=f"{self.total_ns / 1e3 / max(ticks, 1):.1f}"),
                KeyValue(key="callback_us_max", value=f"{self.max_ns / 1e3:.1f}"),
                KeyValue(key="callbacks", value=str(self.calls))]


class LatencyHistogram:
    """Latencies in fixed-width bins (constant memory over any run length): count, mean,
    percentiles (bin upper edges, µs) and max, for a node's ``/diagnostics``."""

    def __init__(self, name: str, bin_us: float = 10.0, top_us: float = 100_000.0):
        self.name, self.bin_ns = name, int(bin_us * 1e3)
        self.bins = [0] * (int(top_us / bin_us) + 1)
        self.count = self.total_ns = self.max_ns = 0

    def add(self, ns: int) -> None:
        self.bins[min(ns // self.bin_ns, len(self.bins) - 1)] += 1
        self.count += 1
        self.total_ns += ns
        self.max_ns = max(self.max_ns, ns)

    def percentile_us(self, p: float) -> float:
        rank, seen = p / 100.0 * self.count, 0
        for i, n in enumerate(self.bins):
            seen += n
            if seen >= rank and n:
                return (i + 1) * self.bin_ns / 1e3
        return 0.0

    def key_values(self) -> list:
        from diagnostic_msgs.msg import KeyValue

        mean = self.total_ns / 1e3 / max(self.count, 1)
        return [KeyValue(key=f"{self.name}_us_mean", value=f"{mean:.1f}"),
                KeyValue(key=f"{self.name}_us_p50", value=f"{self.percentile_us(50):.0f}"),
                KeyValue(key=f"{self.name}_us_p99", value=f"{self.percentile_us(99):.0f}"),
                KeyValue(key=f"{self.name}_us_max", value=f"{self.max_ns / 1e3:.1f}")]


#: Name of the DiagnosticStatus of a node's :class:`MatchReport`: ``<node name>: <this>``.
MATCHED_STATUS = "matched subscriptions"


class MatchReport:
    """How many subscriptions each of a node's publishers has matched, on ``/diagnostics``.

    Discovery is per participant: a subscription that the ROS graph already shows to a
    third process (``ros2 topic info``, the runner) may not be matched yet by the publisher,
    and what it publishes until then is lost to it.  Only the publisher's own count
    (``Publisher.get_subscription_count``) tells, so each node reports it: a status
    ``"<node name>: matched subscriptions"`` with one KeyValue per topic (the count), sent
    when a count changes and every ``heartbeat_s`` (for a listener that joined later).  The
    runner waits for these before it starts the plant.  Polled every ``poll_s`` on the
    steady clock: in lockstep, simulated time stands still until the plant starts.
    """

    def __init__(self, node, diag_publisher, publishers, poll_s: float = 0.1,
                 heartbeat_s: float = 1.0):
        import time

        from rclpy.clock import Clock, ClockType

        self._node, self._diag, self._pubs = node, diag_publisher, tuple(publishers)
        self._name = f"{node.get_name()}: {MATCHED_STATUS}"
        self._heartbeat_ns, self._now = int(heartbeat_s * 1e9), time.monotonic_ns
        self._last, self._sent_ns = None, 0
        node.create_timer(poll_s, self.poll, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def counts(self) -> dict:
        """{topic: matched subscriptions} of the node's reported publishers."""
        return {p.topic_name: p.get_subscription_count() for p in self._pubs}

    def poll(self) -> None:
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

        counts, now = self.counts(), self._now()
        if counts == self._last and now - self._sent_ns < self._heartbeat_ns:
            return
        self._last, self._sent_ns = counts, now
        array = DiagnosticArray(status=[DiagnosticStatus(
            level=DiagnosticStatus.OK, name=self._name, message="per publisher topic",
            values=[KeyValue(key=t, value=str(n)) for t, n in counts.items()])])
        array.header.stamp = self._node.get_clock().now().to_msg()
        self._diag.publish(array)


def declare_table(node, table) -> dict:
    """Declare every :class:`puma_sim.parameters.Param` of ``table`` on ``node``; return the values.

    Descriptions, ranges and choices go into the ParameterDescriptor (``ros2 param
    describe`` shows them); numeric ranges are enforced by rclpy on start-up overrides,
    and every value is checked again with :func:`puma_sim.parameters.check`, which
    raises ValueError naming the parameter.  Parameters are read-only: a run is one
    configuration.
    """
    from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

    from puma_sim.parameters import check

    values = {}
    for p in table:
        desc = ParameterDescriptor(description=p.description, read_only=True)
        scalar = isinstance(p.default, (int, float)) and not isinstance(p.default, bool)
        if scalar and (p.lo is not None or p.hi is not None):
            if isinstance(p.default, int):
                desc.integer_range = [IntegerRange(from_value=int(p.lo), to_value=int(p.hi), step=0)]
            else:
                desc.floating_point_range = [FloatingPointRange(
                    from_value=float(p.lo), to_value=float(p.hi), step=0.0)]
        if p.choices:
            desc.additional_constraints = "one of: " + ", ".join(p.choices)
        elif p.lo is not None or p.hi is not None:
            desc.additional_constraints = f"range [{p.lo:g}, {p.hi:g}]"
        default = list(p.default) if isinstance(p.default, tuple) else p.default
        values[p.name] = check(p, node.declare_parameter(p.name, default, desc).value)
    return values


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
        logger.warning(f"could not run under SCHED_FIFO priority {priority} ({err}): "
                       "normal priority, real-time timing will be worse")
        return False
    logger.info(f"spinning under SCHED_FIFO priority {priority}")
    return True


#: Environment variable: CPU wake-up latency (µs) to request for the process's life; unset
#: or empty = no request (the runner sets 0 in real time).
CPU_LATENCY_ENV = "FTC_CPU_LATENCY_US"
_cpu_latency_request = None          # the open /dev/cpu_dma_latency: the request lasts as long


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
            raise ValueError(f"{CPU_LATENCY_ENV}={text!r}: must be an integer >= 0 "
                             "(µs), or empty for no request") from None
    if microseconds < 0:
        raise ValueError(f"{CPU_LATENCY_ENV}={microseconds}: must be >= 0 µs")
    try:
        fd = os.open("/dev/cpu_dma_latency", os.O_WRONLY)
    except OSError as err:
        logger.warning(f"could not request a CPU wake-up latency of {microseconds} µs "
                       f"({err}): real-time timing will be worse")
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

    from rclpy.executors import SingleThreadedExecutor

    from rclpy._rclpy_pybind11 import RCLError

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
        if kind == "single":
            while context.ok():
                executor.spin_once(timeout_sec=0.1)
        else:
            from rclpy.task import Future

            never = Future()
            while context.ok():
                executor.spin_until_future_complete(never, timeout_sec=1.0)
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
    spin (:func:`spin`) until SIGINT/SIGTERM or shutdown; each ``on_exit(node)`` (may be
    None) runs before its node is destroyed (e.g. to close a bag), and the process exits
    with 0 (2 for a bad FTC_EXECUTOR, FTC_RT_PRIORITY or FTC_CPU_LATENCY_US).
    """
    import sys

    import rclpy
    from rclpy.exceptions import ParameterException
    from rclpy.executors import ExternalShutdownException

    try:
        rclpy.init(args=args)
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
        spin([node for node, _ in nodes])
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except ValueError as err:        # a bad FTC_EXECUTOR, FTC_RT_PRIORITY or FTC_CPU_LATENCY_US
        print(f"{label}: {err}", file=sys.stderr)
        code = 2
    finally:
        for node, on_exit in nodes:
            if on_exit is not None:
                on_exit(node)
            node.destroy_node()
        rclpy.try_shutdown()
    return code


def call_service(node, client, request, timeout: float = 10.0, resend_after: float = 1.0,
                 executor=None):
    """Call a service and return its response, resending the request if no answer comes.

    Just after discovery a request can reach a server that has not yet matched the client's
    response reader, and the answer is lost.  Resending every ``resend_after`` s until
    ``timeout`` covers that, so the services called this way must be idempotent (the graph's
    are: ``~/start``, ``~/inject`` with the same description, parameter sets).  Spins
    ``executor`` (default: the node's own, or one on the node's context).  Raises
    TimeoutError naming the service.
    """
    import time

    from rclpy.executors import SingleThreadedExecutor

    executor = executor or node.executor
    if executor is None:                  # a node that spins nowhere yet (a command-line tool)
        executor = SingleThreadedExecutor(context=node.context)
        executor.add_node(node)
    deadline = time.monotonic() + timeout
    if not client.wait_for_service(timeout_sec=timeout):
        raise TimeoutError(f"service {client.srv_name} not available after {timeout:g} s")
    while time.monotonic() < deadline:
        future = client.call_async(request)
        resend = min(deadline, time.monotonic() + resend_after)
        while not future.done() and time.monotonic() < resend:
            executor.spin_once(timeout_sec=0.02)
        if future.done():
            return future.result()
        client.remove_pending_request(future)
    raise TimeoutError(f"no answer from {client.srv_name} within {timeout:g} s")
