"""inject_fault: inject or clear a fault in one step, without ros2cli.

Each call describes the whole fault: the options given, and the defaults of the
``fault.*`` parameter table for the others (``ros2 param describe`` lists them).  The tool
sets them atomically with the node's standard ``rcl_interfaces/srv/SetParametersAtomically``
service, then calls ``~/inject`` (std_srvs/Trigger) and prints the answer::

    inject_fault --shape paper --onset 10          # the paper's fault at t = 10 s
    inject_fault --shape constant --joints 2 --magnitude 0 6 0 --profile incipient --rate 2
    inject_fault --clear

A vector option takes one value per joint of the injector's robot (its ``robot``
parameter, asked first), or one value for all joints.  Exit codes
(:mod:`ftc_common.exit_codes`): 0 the injector accepted the request, 2 a bad option, 4 the
injector refused it (the reason names the field), 7 the injector could not be reached,
130 Ctrl-C.

Callable as ``inject_fault`` (on PATH after ``. install/setup.sh``), ``python -m
fault_injector.cli`` or ``ros2 run fault_injector inject_fault``.
"""

from __future__ import annotations

# First: Ctrl-C during the slow imports below ends the tool quietly (exit 130).
import ftc_ros.interrupt  # noqa: F401

# isort: split
import argparse
import math
import sys

import rclpy
from rcl_interfaces.msg import ParameterType
from rcl_interfaces.srv import GetParameters, SetParametersAtomically
from rclpy.parameter import Parameter
from std_srvs.srv import Trigger

from fault_injector.faults import SHAPES
from fault_injector.injector import FAULT_PARAMETERS
from fault_injector.profiles import PROFILES
from ftc_common.exit_codes import EXIT_INTERRUPTED, EXIT_OK, EXIT_REFUSED, EXIT_UNREACHABLE
from ftc_common.parameters import joint_default, robot_joints
from ftc_ros import services

VECTORS = {
    "magnitude": "fault.magnitude",
    "frequency": "fault.frequency",
    "phase": "fault.phase",
    "rate": "fault.evolution_rate",
}


EPILOG = """\
The injector is found through ROS 2 discovery: this shell must use the run's
ROS_DOMAIN_ID (and ROS_AUTOMATIC_DISCOVERY_RANGE, LOCALHOST for the project's runs).
The runner prints the domain of its run ("ROS_DOMAIN_ID=46" in its first line); in a
second shell, e.g.:

    export ROS_DOMAIN_ID=46 ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
    inject_fault --shape paper --onset 10

Unset, ROS_DOMAIN_ID is 0."""


def unreachable_hint(node: str) -> str:
    """What a time-out most likely means, for the error message."""
    import os

    domain = os.environ.get("ROS_DOMAIN_ID") or "0 (unset)"
    scope = os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE") or "SUBNET (unset)"
    return (
        f"no injector {node} answered on ROS_DOMAIN_ID={domain}, discovery range {scope}: "
        "is the run going, and does this shell use its ROS_DOMAIN_ID (the runner prints it) "
        "and discovery range?"
    )


def parse_args(argv=None):
    ap = argparse.ArgumentParser(
        prog="inject_fault",
        description=__doc__.split("\n\n")[0],
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    ap.add_argument(
        "--node", default="/fault_injector", help="injector node (default %(default)s)"
    )
    ap.add_argument("--timeout", type=float, default=5.0, help="s to wait for the node")
    ap.add_argument("--clear", action="store_true", help="clear the armed or active fault")
    ap.add_argument("--shape", choices=SHAPES, help="fault shape (default paper)")
    ap.add_argument("--joints", type=int, nargs="+", help="faulty joints, 1-based (default 1 2 3)")
    ap.add_argument(
        "--magnitude",
        type=float,
        nargs="+",
        help="rad/s^2 (constant, sinusoid), N*m (torque_bias), fraction (loss_of_effectiveness)",
    )
    ap.add_argument("--frequency", type=float, nargs="+", help="sinusoid frequency (Hz)")
    ap.add_argument("--phase", type=float, nargs="+", help="sinusoid phase (rad)")
    ap.add_argument("--profile", choices=PROFILES, help="time profile of eq. 2 (default abrupt)")
    ap.add_argument("--rate", type=float, nargs="+", help="evolution rate of eq. 2 (1/s)")
    ap.add_argument(
        "--onset", default="now", help="onset T_f in s of simulation time, or 'now' (default)"
    )
    args = ap.parse_args(argv)
    if not (args.timeout > 0 and math.isfinite(args.timeout)):
        # rclpy waits forever for a service with a negative timeout: refuse it here.
        ap.error(f"--timeout must be a finite number of seconds > 0, got {args.timeout!r}")
    if args.onset != "now":
        try:
            float(args.onset)
        except ValueError:
            ap.error(f"--onset must be a number of seconds or 'now', got {args.onset!r}")
    return args


def requested_parameters(args, n: int | None = None) -> list:
    """The full fault description: table defaults (per-joint ones sized for an arm of ``n``
    joints; None: the table's, the paper preset's) updated with the options given."""
    values = {p.name: joint_default(p, n) for p in FAULT_PARAMETERS}
    joints = n if n is not None else len(values["fault.magnitude"])
    if args.shape is not None:
        values["fault.shape"] = args.shape
    if args.profile is not None:
        values["fault.profile"] = args.profile
    if args.joints is not None:
        values["fault.joints"] = list(args.joints)
    for opt, name in VECTORS.items():
        given = getattr(args, opt)
        if given is not None:
            # One value means every joint; other lengths go through for the node to refuse.
            values[name] = given * joints if len(given) == 1 else list(given)
    if args.onset != "now":
        values["fault.onset"] = float(args.onset)  # a number: parse_args checked it
    return [Parameter(k, value=v).to_parameter_msg() for k, v in values.items()]


def call(node, client, request, timeout: float):
    return services.call_service(node, client, request, timeout)


def node_joints(node, base: str, timeout: float) -> int | None:
    """The joint count of the injector's ``robot`` parameter (None if it has none)."""
    client = node.create_client(GetParameters, base + "/get_parameters")
    answer = call(node, client, GetParameters.Request(names=["robot"]), timeout)
    value = answer.values[0] if answer.values else None
    if value is None or value.type != ParameterType.PARAMETER_STRING:
        return None
    return robot_joints(value.string_value)


def run(args, node) -> int:
    base = args.node.rstrip("/")
    if not args.clear:
        n = node_joints(node, base, args.timeout)
        client = node.create_client(SetParametersAtomically, base + "/set_parameters_atomically")
        req = SetParametersAtomically.Request(parameters=requested_parameters(args, n))
        result = call(node, client, req, args.timeout).result
        if not result.successful:
            print(f"refused: {result.reason}")
            return EXIT_REFUSED
    trigger = node.create_client(Trigger, base + ("/clear" if args.clear else "/inject"))
    answer = call(node, trigger, Trigger.Request(), args.timeout)
    print(("ok: " if answer.success else "refused: ") + answer.message)
    return EXIT_OK if answer.success else EXIT_REFUSED


def main(argv=None):
    args = parse_args(argv)
    rclpy.init()
    node = rclpy.create_node("inject_fault")
    try:
        return run(args, node)
    except TimeoutError as err:
        print(f"inject_fault: {err}; {unreachable_hint(args.node)}", file=sys.stderr)
        return EXIT_UNREACHABLE
    except KeyboardInterrupt:
        return EXIT_INTERRUPTED
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    sys.exit(main())
