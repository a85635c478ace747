"""Calling a service robustly from a node or a command-line tool."""

from __future__ import annotations


def call_service(
    node, client, request, timeout: float = 10.0, resend_after: float = 1.0, executor=None
):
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
    if executor is None:  # a node that spins nowhere yet (a command-line tool)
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
