"""Declaring a :class:`ftc_common.parameters.Param` table as a node's ROS 2 parameters."""

from __future__ import annotations


def declare_table(node, table) -> dict:
    """Declare every :class:`ftc_common.parameters.Param` of ``table`` on ``node``; the values.

    Descriptions, ranges and choices go into the ParameterDescriptor (``ros2 param
    describe`` shows them); numeric ranges are enforced by rclpy on start-up overrides,
    and every value is checked again with :func:`ftc_common.parameters.check`, which
    raises ValueError naming the parameter.  Parameters are read-only: a run is one
    configuration.
    """
    from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

    from ftc_common.parameters import check, joint_default, robot_joints

    values = {}
    n = robot = None
    # The robot first: it sizes every per-joint list (ftc_common.parameters.JOINTS).
    for p in sorted(table, key=lambda p: p.name != "robot"):
        desc = ParameterDescriptor(description=p.description, read_only=True)
        scalar = isinstance(p.default, (int, float)) and not isinstance(p.default, bool)
        if scalar and p.lo is not None and p.hi is not None:
            if isinstance(p.default, int):
                desc.integer_range = [
                    IntegerRange(from_value=int(p.lo), to_value=int(p.hi), step=0)
                ]
            else:
                desc.floating_point_range = [
                    FloatingPointRange(from_value=float(p.lo), to_value=float(p.hi), step=0.0)
                ]
        if p.choices:
            desc.additional_constraints = "one of: " + ", ".join(p.choices)
        elif p.lo is not None or p.hi is not None:
            desc.additional_constraints = f"range {p.range_text()}"
        if p.units:
            desc.additional_constraints += (
                f"{'; ' if desc.additional_constraints else ''}units {p.units}"
            )
        try:
            default = joint_default(p, n, None, robot)
        except ValueError:
            default = p.default  # must be given; check() names it if it is not
        default = list(default) if isinstance(default, tuple) else default
        values[p.name] = check(p, node.declare_parameter(p.name, default, desc).value, None, n)
        if p.name == "robot":
            robot = values["robot"]
            n = robot_joints(robot)
    return {p.name: values[p.name] for p in table}
