"""The PUMA 560 URDF (src/puma560_description): parsed by yourdfpy, its forward kinematics is
the AKB model's (puma560_model.kinematics), and the frames agree with the model's gravity."""

from pathlib import Path

import numpy as np
import pytest

from puma560_model import akb_model
from puma560_model import kinematics as k

URDF = Path(__file__).resolve().parents[2] / "src/puma560_description/urdf/puma560_3dof.urdf"


@pytest.fixture(scope="module")
def robot():
    import yourdfpy

    return yourdfpy.URDF.load(str(URDF), build_scene_graph=True, load_meshes=False)


def test_urdf_parses_with_the_graph_joint_names(robot):
    assert robot.validate()
    assert list(robot.actuated_joint_names) == list(akb_model.JOINT_NAMES)
    assert set(k.FRAMES) <= set(robot.link_map)
    efforts = [robot.joint_map[j].limit.effort for j in robot.actuated_joint_names]
    from puma560_model.limits import PUMA560_TORQUE_LIMITS

    assert efforts == list(PUMA560_TORQUE_LIMITS)


def test_urdf_forward_kinematics_is_the_model_s(robot):
    base = np.eye(4)
    base[2, 3] = k.SHOULDER_HEIGHT
    rng = np.random.default_rng(7)
    poses = [np.zeros(3), np.array([0.0, -np.pi / 2, np.pi / 2])] + list(
        rng.uniform(-np.pi, np.pi, (200, 3))
    )
    worst = 0.0
    for q in poses:
        robot.update_cfg(q)
        fk = k.forward_kinematics(q)
        for frame in k.FRAMES:
            worst = max(
                worst, np.abs(robot.get_transform(frame, "base_link") - base @ fk[frame]).max()
            )
    assert worst < 1e-12


def test_poses_of_the_model_docstring():
    # q = 0: "L" pose, upper arm horizontal (along x), forearm up; ready: straight up
    w0 = k.wrist_position([0.0, 0.0, 0.0])
    assert w0 == pytest.approx([0.4318 - 0.0203, 0.1501, 0.4331], abs=1e-12)
    up = k.wrist_position([0.0, -np.pi / 2, np.pi / 2])
    assert up == pytest.approx([-0.0203, 0.1501, 0.4318 + 0.4331], abs=1e-12)


def test_frames_agree_with_the_model_gravity():
    """The model's potential energy U(q) rises with the heights of the elbow and of the
    forearm, as these frames place them: U regressed on [1, z_elbow, z_wrist - z_elbow]
    explains it (R^2 > 0.99) with positive weights (m g times a distance, N).  Had the
    frames turned joint 2 or 3 the other way, a weight would be negative or the fit poor."""
    rng = np.random.default_rng(3)
    qs = rng.uniform(-np.pi, np.pi, (500, 3))
    u = np.array([akb_model.potential_energy(q) for q in qs])
    elbow = np.array([k.forward_kinematics(q)["link_3"][2, 3] for q in qs])
    wrist = np.array([k.wrist_position(q)[2] for q in qs])
    basis = np.column_stack([np.ones(len(qs)), elbow, wrist - elbow])
    coef, *_ = np.linalg.lstsq(basis, u, rcond=None)
    r2 = 1.0 - np.sum((basis @ coef - u) ** 2) / np.sum((u - u.mean()) ** 2)
    assert r2 > 0.99
    assert coef[1] > 0 and coef[2] > 0
    # the dominant term, G1 sin q2, is the upper arm's: 37.2 N*m over a2 = 0.4318 m
    assert coef[1] == pytest.approx(-akb_model.G1 / 0.4318, rel=0.05)


def test_quaternion_round_trip():
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(1)
    for r in Rotation.random(100, random_state=rng):
        x, y, z, w = k.quaternion(r.as_matrix())
        assert np.allclose(Rotation.from_quat([x, y, z, w]).as_matrix(), r.as_matrix(), atol=1e-12)


@pytest.mark.node
def test_tf_message_encoder_gives_rclpy_s_bytes():
    """The state publisher's hand-written TFMessage CDR is what rclpy serializes (same
    length, same message; rclpy leaves its padding bytes uninitialised, so not the bytes)."""
    from builtin_interfaces.msg import Time
    from rclpy.serialization import deserialize_message, serialize_message

    from puma560_description.state_publisher import (
        arm_matrices,
        arm_transforms,
        encode_tf_message,
    )
    from tf2_msgs.msg import TFMessage

    rng = np.random.default_rng(5)
    for ns in (0, 1_000_000, 12_345_678_901):
        q = rng.uniform(-np.pi, np.pi, 3)
        stamp = Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)
        msg = TFMessage(transforms=arm_transforms("true/", q, stamp))
        mats = arm_matrices("true/", q)
        ours = encode_tf_message([(ns, p, c, m) for p, c, m in mats])
        assert len(ours) == len(serialize_message(msg))
        assert deserialize_message(ours, TFMessage) == msg
