"""Simulation time of the graph: integer nanoseconds per tick, one conversion to seconds.

The plant stamps step k with ``k * tick_ns`` nanoseconds.  Every node and every headless
run converts with :func:`seconds`, so the graph and the headless scenario evaluate time-
dependent terms (reference trajectory, fault profile) at bit-identical times.
"""


def tick_ns(rate_hz: float) -> int:
    """Tick length in integer nanoseconds for a graph rate in Hz."""
    return int(round(1e9 / rate_hz))


def seconds(ns: int) -> float:
    """Simulation time in seconds of an integer-nanosecond stamp."""
    return ns * 1e-9
