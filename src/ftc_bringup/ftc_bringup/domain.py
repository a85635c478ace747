"""The run's own ROS domain: a ``ROS_DOMAIN_ID`` that no other runner of this host holds
and no ROS node is seen on, reserved for the life of the run, so that two runs on one host
never mix their graphs (``run_scenario --domain-id``)."""

from __future__ import annotations

import fcntl
import os
import tempfile
import time
from pathlib import Path

import rclpy

#: How long to listen for other nodes on a candidate domain before using it (s).
DOMAIN_PROBE_S = 1.0


def _lock_domain(domain: int):
    """An exclusive lock on ``domain`` among this host's runners (open file), or None if taken.

    Held for the life of the run: two runners on one host can never pick the same domain.
    """
    path = Path(tempfile.gettempdir()) / f"ftc_ros_domain_{domain}.lock"
    try:
        f = open(path, "a")
    except OSError:
        return None  # another user's lock file: taken
    try:
        fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        f.close()
        return None
    return f


def domain_nodes(domain: int, probe_s: float = DOMAIN_PROBE_S) -> list:
    """Names of the ROS nodes already on ``domain`` (listening ``probe_s`` s for them)."""
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain)
    try:
        node = rclpy.create_node("run_scenario_domain_probe", context=ctx)
        deadline = time.monotonic() + probe_s
        while True:
            others = sorted(
                ns.rstrip("/") + "/" + n
                for n, ns in node.get_node_names_and_namespaces()
                if n != "run_scenario_domain_probe"
            )
            if others or time.monotonic() > deadline:
                node.destroy_node()
                return others
            time.sleep(0.05)
    finally:
        ctx.try_shutdown()


def reserve_domain(requested: int | None):
    """(domain, lock) for this run: ``requested``, or the first free one from 1 + pid % 100.

    A domain is free when no other runner of this host holds its lock and no ROS node is
    seen on it.  A requested domain that is not free is an error (ValueError) rather than a
    silent mix of two graphs.
    """
    candidates = (
        [requested] if requested is not None else [1 + (os.getpid() + i) % 100 for i in range(100)]
    )
    for domain in candidates:
        lock = _lock_domain(domain)
        if lock is None:
            if requested is not None:
                raise ValueError(
                    f"ROS_DOMAIN_ID {domain} is in use by another run_scenario "
                    "on this host; choose another --domain-id"
                )
            continue
        others = domain_nodes(domain)
        if not others:
            return domain, lock
        lock.close()
        if requested is not None:
            raise ValueError(
                f"ROS_DOMAIN_ID {domain} is in use (nodes {', '.join(others[:5])}); "
                "choose another --domain-id"
            )
    raise ValueError("no free ROS_DOMAIN_ID in 1..100")
