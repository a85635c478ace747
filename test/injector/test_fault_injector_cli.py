"""inject_fault (the one-step command line tool) against a real injector node."""

import os
import subprocess
import sys

from fault_injector.cli import parse_args, requested_parameters
from fault_injector.injector_node import FaultInjectorNode
from ftc_common.exit_codes import EXIT_REFUSED, EXIT_UNREACHABLE
from ftc_ros import topics

from rosutil import spin_until


def run_cli(executor, env, *argv):
    """Run inject_fault in its own process while this process spins the injector."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "fault_injector.cli", *argv],
        env={**os.environ, **env},
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        spin_until(
            executor,
            lambda: proc.poll() is not None,
            timeout=30.0,
            what=f"inject_fault {' '.join(argv)}",
        )
    finally:
        if proc.poll() is None:
            proc.kill()
    return proc.returncode, proc.stdout.read()


def test_cli_injects_refuses_and_clears(ros_context, executor, ros_env):
    inj = FaultInjectorNode(context=ros_context)
    executor.add_node(inj)

    rc, out = run_cli(
        executor,
        ros_env,
        "--shape",
        "constant",
        "--joints",
        "2",
        "--magnitude",
        "0",
        "6",
        "0",
        "--profile",
        "incipient",
        "--rate",
        "2",
        "--onset",
        "4.5",
    )
    assert rc == 0 and out.startswith(
        "ok: armed: constant on joints [2], incipient, onset 4.5 s"
    ), out
    assert inj.core.spec.evolution_rate == (2.0, 2.0, 2.0)  # one value = every joint

    rc, out = run_cli(executor, ros_env, "--joints", "4")
    assert rc == EXIT_REFUSED and "fault.joints" in out, out
    assert inj.core.state == "armed" and inj.core.onset == 4.5  # refused: nothing changed

    rc, out = run_cli(executor, ros_env, "--shape", "loss_of_effectiveness", "--magnitude", "2")
    assert rc == EXIT_REFUSED and "refused: fault.magnitude" in out, out
    assert inj.core.spec.shape == "constant"

    rc, out = run_cli(executor, ros_env, "--clear")
    assert rc == 0 and out.startswith("ok: cleared constant"), out
    assert inj.core.state == "cleared"


def test_cli_without_injector_says_so(ros_context, executor, ros_env):
    rc, out = run_cli(executor, ros_env, "--node", "/no_such_injector", "--timeout", "0.5")
    assert rc == EXIT_UNREACHABLE and "not available" in out, out


def test_cli_request_is_the_whole_description():
    params = {
        p.name: p
        for p in requested_parameters(
            parse_args(["--shape", "sinusoid", "--frequency", "1", "2", "3"])
        )
    }
    assert params["fault.shape"].value.string_value == "sinusoid"
    assert list(params["fault.frequency"].value.double_array_value) == [1.0, 2.0, 3.0]
    assert list(params["fault.joints"].value.integer_array_value) == [1, 2, 3]  # default
    assert params["fault.onset"].value.double_value == -1.0  # now
    assert topics.FAULT == "/fault_injector/fault"
