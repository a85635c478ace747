"""The scenario a run is given: the scenario file with the runner's and the ``--set``
overrides on top, validated in full before anything starts (:func:`resolve_scenario`), and
the ``inject_fault`` arguments of the fault it describes (:func:`fault_argv`).

The result is the one ROS 2 parameter file every node of the run is given
(``results/<run>/scenario.yaml``).
"""

from __future__ import annotations

from pathlib import Path

from ftc_bringup.graph import EDGES

#: The inject_fault option of each fault.* parameter of the scenario file.
FAULT_OPTIONS = {
    "fault.shape": "--shape",
    "fault.joints": "--joints",
    "fault.magnitude": "--magnitude",
    "fault.frequency": "--frequency",
    "fault.phase": "--phase",
    "fault.profile": "--profile",
    "fault.evolution_rate": "--rate",
}


def fault_argv(injector_params: dict, onset: str) -> list:
    """The ``inject_fault`` arguments for the fault the scenario file describes."""
    argv = []
    for name, option in FAULT_OPTIONS.items():
        if name in injector_params:
            value = injector_params[name]
            argv += [option, *map(str, value if isinstance(value, (list, tuple)) else [value])]
    return argv + ["--onset", str(onset)]


def resolve_scenario(path: Path, overrides: dict) -> dict:
    """The scenario file ``path`` with ``overrides`` ({node name: {name: value}}) on top,
    validated in full before anything starts; ValueError with one line saying what is wrong.

    :func:`ftc_common.parameters.validate_scenario` against every node's table
    (:data:`ftc_analysis.headless.NODE_TABLES`) refuses a section that is no node of the
    graph, a parameter a node does not declare (each with the closest known name), a value of
    the wrong type or out of range; :meth:`ftc_analysis.headless.Scenario.check` refuses
    nodes that disagree on what they share; the observer designs for the plant's sensor
    unless the scenario says otherwise (:func:`ftc_analysis.headless.follow_plant_sensor`).
    A whole number given for a float parameter
    becomes a float (``--set ftc_controller.kp=[50,50,50]``), as the nodes declare them.

    The result is a ROS 2 parameter file, ``{node: {"ros__parameters": {name: value}}}``,
    with every parameter of every node, typed.
    """
    from ftc_analysis.headless import (
        NODE_TABLES,
        Scenario,
        follow_plant_robot,
        follow_plant_sensor,
    )
    from ftc_common.parameters import read_yaml, validate_scenario

    values = follow_plant_sensor(
        validate_scenario(read_yaml(path), NODE_TABLES, overrides), path, overrides
    )
    follow_plant_robot(values, path, overrides)
    graph = {
        n: values[n] for n in ("puma_sim", "fault_injector", "ftc_observers", "ftc_controller")
    }
    # The plant's duration 0 (until stopped) is a graph run's choice too.
    Scenario(
        graph["puma_sim"] | {"duration": 1.0},
        graph["fault_injector"],
        graph["ftc_observers"],
        graph["ftc_controller"],
        str(path),
    ).check()
    return {node: {"ros__parameters": vals} for node, vals in values.items()}


def runner_overrides(args, bag: Path, duration: float) -> dict:
    """The parameters the runner itself sets on the scenario: the recorder's output
    ``bag``, the injector armed by the service call, the observer following the plant's
    timing, the controller's mode, the plant's timing, ``duration`` and start-up (under
    ``--set``, which goes on top)."""
    a = args
    return {
        "recorder": {"output": str(bag)},
        "fault_injector": {"arm_on_start": False},  # the service call arms it
        # The observer follows the plant's timing: a lockstep observer in a real-time
        # graph waits forever for the torque of a tick the controller skipped.
        "ftc_observers": {"timing": a.timing},
        "ftc_controller": {"mode": a.mode},
        # start_subscribers: the plant itself must have matched every /joint_states
        # subscriber the runner checks for before it publishes step 0.  wait_for_fault:
        # each step integrates the injector's fault for it (in real time, at the latest
        # at the next tick).
        "puma_sim": {
            **({"plant": a.plant} if a.plant else {}),
            **({"model_error": a.model_error} if a.model_error else {}),
            **({"model_error_seed": a.model_error_seed} if a.model_error_seed is not None else {}),
            "timing": a.timing,
            "duration": duration,
            "autostart": False,
            "wait_for_fault": True,
            "start_subscribers": EDGES[0][2],
        },
    }


def design_for(args, scenario_in: Path, plant_cfg: dict) -> dict:
    """For a plant with model error (``--model-error``), the robust method's design for
    the robot's plants of that preset where one ships (``ftc_analysis.fit_diagnosis
    --model-error``: its weights and bounds); the scenario's observers otherwise, and
    ``--set ftc_observers.*`` over either."""
    from ftc_analysis.fit_diagnosis import load_design
    from ftc_common.parameters import load_node_parameters

    preset = args.model_error or plant_cfg.get("model_error", "ideal")
    obs_cfg = load_node_parameters(scenario_in, "ftc_observers")
    obs_cfg.update(args.overrides.get("ftc_observers", {}))
    if preset == "ideal" or obs_cfg.get("method", "robust") != "robust":
        return {}
    return load_design(str(plant_cfg.get("robot", "puma560_3dof")), preset) or {}
