"""Diagnostics instrumentation of a node: callback time, latency histograms, matched
subscriptions per publisher (what the runner waits for before it starts the plant)."""

from __future__ import annotations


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

        return [
            KeyValue(
                key="callback_us_per_tick", value=f"{self.total_ns / 1e3 / max(ticks, 1):.1f}"
            ),
            KeyValue(key="callback_us_max", value=f"{self.max_ns / 1e3:.1f}"),
            KeyValue(key="callbacks", value=str(self.calls)),
        ]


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
        return [
            KeyValue(key=f"{self.name}_us_mean", value=f"{mean:.1f}"),
            KeyValue(key=f"{self.name}_us_p50", value=f"{self.percentile_us(50):.0f}"),
            KeyValue(key=f"{self.name}_us_p99", value=f"{self.percentile_us(99):.0f}"),
            KeyValue(key=f"{self.name}_us_max", value=f"{self.max_ns / 1e3:.1f}"),
        ]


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

    def __init__(
        self, node, diag_publisher, publishers, poll_s: float = 0.1, heartbeat_s: float = 1.0
    ):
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
        array = DiagnosticArray(
            status=[
                DiagnosticStatus(
                    level=DiagnosticStatus.OK,
                    name=self._name,
                    message="per publisher topic",
                    values=[KeyValue(key=t, value=str(n)) for t, n in counts.items()],
                )
            ]
        )
        array.header.stamp = self._node.get_clock().now().to_msg()
        self._diag.publish(array)
