"""Helpers for node tests: spin until a condition holds, collect messages."""

import time


def spin_until(executor, predicate, timeout: float = 10.0, what: str = "condition") -> None:
    """Spin ``executor`` until ``predicate()`` is true; fail with ``what`` after ``timeout`` s."""
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout:g} s waiting for {what}")
        executor.spin_once(timeout_sec=0.01)


class Collector:
    """Subscribes to a topic and keeps every message it receives."""

    def __init__(self, node, msg_type, topic, qos=None):
        from ftc_ros.topics import DATA_QOS

        self.msgs = []
        self.sub = node.create_subscription(msg_type, topic, self.msgs.append, qos or DATA_QOS)

    def __len__(self):
        return len(self.msgs)

    @property
    def last(self):
        return self.msgs[-1]
