"""The graph's boundary follows the robot: joint names and lengths from the node's arm.

A JointState naming the PUMA's joints is refused by a Panda node, with the reason and the
names it expected; the decoders hand a node's own names on as the one tuple it knows (the
fast path), for any number of joints; ``--robot`` picks the robot's shipped scenario.
"""

from pathlib import Path

import pytest
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from arm_model.robot import load_robot
from ftc_ros import cdr, validation
from puma560_model.joints import JOINT_NAMES

PANDA = load_robot("panda")
PANDA_NAMES = validation.robot_joint_names("panda")


def test_puma_joint_names_are_refused_by_panda_validation_with_the_reason():
    msg = JointState(name=list(JOINT_NAMES), effort=[1.0, 2.0, 3.0])
    with pytest.raises(validation.BadMessage) as err:
        validation.joint_vector(msg, "effort", names=PANDA_NAMES)
    assert err.value.reason == "wrong_names"
    assert "panda_joint1" in str(err.value) and "joint_1" in str(err.value)
    # seven values under the PUMA's names are no better
    msg = JointState(name=list(JOINT_NAMES), effort=[1.0] * 7)
    with pytest.raises(validation.BadMessage, match="wrong_names"):
        validation.joint_vector(msg, "effort", names=PANDA_NAMES)
    # and the PUMA preset (the default) refuses the Panda's
    msg = JointState(name=list(PANDA.joint_names), effort=[1.0] * 7)
    with pytest.raises(validation.BadMessage, match="wrong_names"):
        validation.joint_vector(msg, "effort")


def test_decoded_panda_state_takes_the_fast_path_and_is_checked_per_joint():
    values = tuple(0.1 * i for i in range(7))
    view = cdr.decode_joint_state(cdr.encode_joint_state(5, PANDA_NAMES, values))
    view = cdr.decode_joint_state(cdr.encode_joint_state(6, PANDA_NAMES, values))  # cached
    assert view.name is PANDA_NAMES
    assert validation.joint_vector(view, "position", names=PANDA_NAMES) == values
    reordered = cdr.decode_joint_state(cdr.encode_joint_state(7, PANDA_NAMES[::-1], values[::-1]))
    assert validation.joint_vector(reordered, "position", names=PANDA_NAMES) == values
    bad = cdr.decode_joint_state(cdr.encode_joint_state(8, PANDA_NAMES, values[:6]))
    with pytest.raises(validation.BadMessage, match="wrong_length: .* 6 values, expected 7"):
        validation.joint_vector(bad, "position", names=PANDA_NAMES)
    nan = cdr.decode_joint_state(cdr.encode_joint_state(9, PANDA_NAMES, values[:6] + (1e400,)))
    with pytest.raises(validation.BadMessage, match="non_finite"):
        validation.joint_vector(nan, "position", names=PANDA_NAMES)
    with pytest.raises(validation.BadMessage, match="out_of_range"):
        validation.joint_vector(view, "position", limit=0.5, names=PANDA_NAMES)
    array = cdr.decode_float64_multi_array(cdr.encode_float64_multi_array(values))
    assert validation.array_vector(array, n=7) == values
    with pytest.raises(validation.BadMessage, match="expected 7"):
        validation.array_vector(Float64MultiArray(data=[1.0, 2.0, 3.0]), n=7)


def test_a_panda_plant_node_refuses_a_puma_torque_and_counts_it(ros_context):
    from puma_sim.plant_node import PlantNode

    limits = [float(x) for x in PANDA.effort_limit]
    node = PlantNode(
        context=ros_context,
        parameter_overrides=[
            Parameter("robot", value="panda"),
            Parameter("torque_limits", value=limits),
            Parameter("q0", value=[0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]),
            Parameter("qd0", value=[0.0] * 7),
            Parameter("autostart", value=False),
        ],
    )
    try:
        assert node.names == PANDA.joint_names and node.torque == (0.0,) * 7
        puma = cdr.decode_joint_state(cdr.encode_joint_state(0, JOINT_NAMES, effort=(1.0,) * 3))
        node.on_torque(puma)
        assert node.refused_torque.counts == {"wrong_names": 1}
        node.on_fault(Float64MultiArray(data=[0.0, 1.0, 0.0]))  # three values: the PUMA's
        assert node.refused_fault.counts == {"wrong_length": 1}
        assert node.torque == (0.0,) * 7 and node.fault == (0.0,) * 7  # held
    finally:
        node.destroy_node()


@pytest.mark.parametrize("tool", ["ftc_bringup.run_scenario", "ftc_analysis.paper"])
def test_robot_option_picks_the_robot_s_shipped_scenario(tool, capsys):
    import importlib

    parse = importlib.import_module(tool).parse_args
    assert scenario_name(parse(["--robot", "panda"]).scenario) == "panda_scenario.yaml"
    assert scenario_name(parse(["--robot", "puma560_3dof"]).scenario) == "paper_scenario.yaml"
    assert scenario_name(parse(["--robot", "ur5"]).scenario) == "ur5_scenario.yaml"
    with pytest.raises(SystemExit) as exit_:
        parse(["--robot", "r2d2"])
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert "not a shipped robot" in err and "panda (panda_scenario.yaml)" in err, err
    assert "puma560_3dof (paper_scenario.yaml)" in err
    with pytest.raises(SystemExit):
        parse(["--robot", "panda", "--scenario", "x.yaml"])


def scenario_name(p) -> str:
    return Path(p).name


def test_the_state_publisher_draws_the_plant_s_robot_and_no_other():
    from ftc_analysis.headless import STATE_PUBLISHER, scenario_for
    from ftc_bringup.scenario_files import resolve_scenario

    panda = resolve_scenario(scenario_for("panda"), {})
    assert panda[STATE_PUBLISHER]["ros__parameters"]["robot"] == "panda"
    paper = resolve_scenario(scenario_for("puma560_3dof"), {})
    assert paper[STATE_PUBLISHER]["ros__parameters"]["robot"] == "puma560_3dof"
    with pytest.raises(ValueError, match="puma560_state_publisher.robot 'ur5' must equal"):
        resolve_scenario(scenario_for("panda"), {STATE_PUBLISHER: {"robot": "ur5"}})
