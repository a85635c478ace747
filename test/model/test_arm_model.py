"""arm_model: URDF chains and compiled kernels against pinocchio, the PUMA against AKB, and
every refusal rule of the URDF/sidecar checks."""

from __future__ import annotations

import ast
import subprocess
import sys
from math import pi
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import arm_model as am
from arm_model.robot import ROBOTS_DIR, load_urdf, read_sidecar, shipped_robots
from arm_model.urdf import RobotDescriptionError, parse_chain

pytestmark = pytest.mark.unit

ROBOTS = ("panda", "ur5", "puma560", "puma560_3dof")
STATES = 25
RTOL = 1e-10


def close(a, ref, rtol=RTOL, floor=1e-12) -> float:
    """|a - ref| / max(|ref|, floor) (Frobenius/2-norms); asserted <= rtol."""
    a, ref = np.asarray(a, float), np.asarray(ref, float)
    assert a.shape == ref.shape
    err = float(np.linalg.norm(a - ref) / max(float(np.linalg.norm(ref)), floor))
    assert err <= rtol, f"relative error {err:.3e} > {rtol:g}"
    return err


def pin_model(robot):
    model = pin.buildModelFromUrdf(str(robot.urdf_path))
    assert model.nv == robot.n
    model.armature = np.asarray(robot.armature, float)
    return model


def pin_q(model, q):
    """pinocchio's configuration of joint positions q (continuous joints: cos, sin)."""
    out = []
    for jm, qi in zip(list(model.joints)[1:], q, strict=True):
        out += [np.cos(qi), np.sin(qi)] if jm.nq == 2 else [qi]
    return np.array(out)


def compare_with_pinocchio(robot, seed: int, states: int = STATES) -> None:
    model = pin_model(robot)
    data = model.createData()
    rng = np.random.default_rng(seed)
    gravity_ref = model.gravity.linear.copy()
    model.gravity.linear = robot.gravity
    try:
        for _ in range(states):
            q = rng.uniform(-pi, pi, robot.n)
            qd, qdd, tau = rng.normal(0.0, 1.5, (3, robot.n))
            pq = pin_q(model, q)
            m = robot.model
            close(am.rnea(m, q, qd, qdd), pin.rnea(model, data, pq, qd, qdd))
            mref = pin.crba(model, data, pq).copy()
            mref = np.triu(mref) + np.triu(mref, 1).T
            close(am.crba(m, q), mref)
            g = pin.computeGeneralizedGravity(model, data, pq).copy()
            close(am.gravity(m, q), g)
            nle = pin.nonLinearEffects(model, data, pq, qd).copy()
            close(am.nonlinear_effects(m, q, qd), nle)
            close(am.coriolis(m, q, qd), nle - g, floor=1e-9)
            close(am.coriolis_matrix(m, q, qd), pin.computeCoriolisMatrix(model, data, pq, qd))
            close(am.forward_dynamics(m, q, qd, tau), pin.aba(model, data, pq, qd, tau))
            pin.forwardKinematics(model, data, pq)
            pin.updateFramePlacements(model, data)
            frames = am.forward_kinematics(m, q)
            assert frames.shape == (len(robot.link_names), 4, 4)
            for k, name in enumerate(robot.link_names):
                ref = data.oMf[model.getFrameId(name, pin.BODY)].homogeneous
                close(frames[k], ref)
    finally:
        model.gravity.linear = gravity_ref


@pytest.mark.parametrize("name", ROBOTS)
def test_kernels_equal_pinocchio(name):
    robot = am.load_robot(name)
    compare_with_pinocchio(robot, seed=ROBOTS.index(name))


def test_the_shipped_robots_are_the_four():
    assert shipped_robots() == tuple(sorted(ROBOTS))
    sizes = {name: am.load_robot(name).n for name in ROBOTS}
    assert sizes == {"panda": 7, "ur5": 6, "puma560": 6, "puma560_3dof": 3}
    panda = am.load_robot("panda")
    assert panda.tip_link == "panda_link8" and "panda_hand" not in panda.urdf_xml


@pytest.mark.parametrize("name", ROBOTS)
def test_inertia_spd_and_passivity(name):
    """M symmetric positive definite; dM/dt - 2 C skew; C qd = the Coriolis torque."""
    robot = am.load_robot(name)
    m = robot.model
    rng = np.random.default_rng(10 + ROBOTS.index(name))
    h = 1e-6
    for _ in range(STATES):
        q = rng.uniform(-pi, pi, robot.n)
        qd = rng.normal(0.0, 1.5, robot.n)
        mq = am.crba(m, q)
        assert np.array_equal(mq, mq.T)
        assert np.linalg.eigvalsh(mq)[0] > 0.0
        mdot = (am.crba(m, q + h * qd) - am.crba(m, q - h * qd)) / (2 * h)
        c = am.coriolis_matrix(m, q, qd)
        n_ = mdot - 2.0 * c
        close(n_ + n_.T, np.zeros_like(n_), rtol=1e-6, floor=float(np.linalg.norm(mdot)))
        close(c @ qd, am.coriolis(m, q, qd), floor=1e-9)


@pytest.mark.parametrize("name", ("panda", "puma560_3dof"))
def test_into_variants_write_the_same_floats(name):
    robot = am.load_robot(name)
    m, n = robot.model, robot.n
    rng = np.random.default_rng(3)
    q, qd, qdd = rng.normal(size=(3, n))
    pairs = [
        (am.rnea(m, q, qd, qdd), am.rnea_into(np.empty(n), m, q, qd, qdd)),
        (am.crba(m, q), am.crba_into(np.empty((n, n)), m, q)),
        (am.gravity(m, q), am.gravity_into(np.empty(n), m, q)),
        (am.coriolis(m, q, qd), am.coriolis_into(np.empty(n), m, q, qd)),
        (am.nonlinear_effects(m, q, qd), am.nonlinear_effects_into(np.empty(n), m, q, qd)),
        (am.coriolis_matrix(m, q, qd), am.coriolis_matrix_into(np.empty((n, n)), m, q, qd)),
        (am.forward_dynamics(m, q, qd, qdd), am.forward_dynamics_into(np.empty(n), m, q, qd, qdd)),
        (
            am.forward_kinematics(m, q),
            am.forward_kinematics_into(np.empty((len(robot.link_names), 4, 4)), m, q),
        ),
    ]
    for plain, into in pairs:
        assert np.array_equal(plain, into)


# --- the paper's arm: the generic kernels against the AKB closed form ---------------------

#: g(q) of the fitted parameters against AKB's: AKB's rounded constants admit no rigid-body
#: parameters matching M(q) and g(q) together (tools/fit_puma560_3dof.py: with M exact, the
#: closest g is 0.0135 N m off at worst); the bound, N m.
AKB_GRAVITY_ABS = 0.015


def test_puma560_3dof_reproduces_the_akb_closed_form():
    from puma560_model import akb_model as akb

    robot = am.load_robot("puma560_3dof")
    m = robot.model
    rng = np.random.default_rng(7)
    worst_g = 0.0
    for _ in range(50):
        q = rng.uniform(-pi, pi, 3)
        qd, tau = rng.normal(0.0, 2.0, (2, 3))
        mq = am.crba(m, q)
        close(mq, akb.inertia_matrix(q))
        close(am.coriolis(m, q, qd), akb.velocity_torque(q, qd), floor=1e-9)
        close(am.coriolis_matrix(m, q, qd) @ qd, akb.velocity_torque(q, qd), floor=1e-9)
        dg = am.gravity(m, q) - akb.gravity_torque(q)
        worst_g = max(worst_g, float(np.abs(dg).max()))
        # forward dynamics: AKB's plus exactly the gravity difference through M^-1
        fd = am.forward_dynamics(m, q, qd, tau)
        close(fd, np.array(akb.nominal_acceleration(q, qd, tau)) - np.linalg.solve(mq, dg))
    assert worst_g <= AKB_GRAVITY_ABS
    assert worst_g > 1e-6  # the documented mismatch is real: update the docs if this fails


def test_puma560_3dof_carries_the_projects_parameters():
    from puma560_model import akb_model as akb
    from puma560_model import kinematics
    from puma560_model.joints import JOINT_NAMES
    from puma560_model.limits import PUMA560_TORQUE_LIMITS
    from puma_sim.plant import uncertainty_torque

    robot = am.load_robot("puma560_3dof")
    assert robot.closed_form == "akb"
    assert am.load_robot("puma560").closed_form is None
    assert robot.joint_names == JOINT_NAMES
    assert robot.effort_limit.tolist() == list(PUMA560_TORQUE_LIMITS)
    assert robot.armature.tolist() == [akb.IM1, akb.IM2, akb.IM3]
    six = am.load_robot("puma560")
    assert six.effort_limit[:3].tolist() == list(PUMA560_TORQUE_LIMITS)
    assert six.armature[:3].tolist() == [akb.IM1, akb.IM2, akb.IM3]
    rng = np.random.default_rng(5)
    for _ in range(10):
        q, qd = rng.uniform(-3.0, 3.0, (2, 3))
        close(am.uncertainty_torque(robot.uncertainty, q, qd), uncertainty_torque(q, qd))
        # link frames: the AKB frames above the pedestal
        fk = dict(zip(robot.link_names, am.forward_kinematics(robot.model, q), strict=True))
        lift = np.eye(4)
        lift[2, 3] = kinematics.SHOULDER_HEIGHT
        for name, t in kinematics.forward_kinematics(q).items():
            close(fk[name], lift @ t)
        # the six-joint arm with the wrist at zero has the same frames
        fk6 = dict(
            zip(six.link_names, am.forward_kinematics(six.model, np.r_[q, 0, 0, 0]), strict=True)
        )
        close(fk6["link_4"], fk["wrist_center"])


# --- a URDF of the test's own: prismatic, continuous, rpy origins, fixed links merged -------

OWN_URDF = """<?xml version="1.0"?>
<robot name="own">
  <link name="world"/>
  <joint name="mount" type="fixed">
    <parent link="world"/><child link="base"/>
    <origin xyz="0.1 -0.2 0.3" rpy="0.3 -0.2 0.5"/>
  </joint>
  <link name="base">
    <inertial><mass value="3"/>
      <inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>
  </link>
  <joint name="slide" type="prismatic">
    <parent link="base"/><child link="carriage"/>
    <origin xyz="0 0.1 0.2" rpy="0.1 0.2 0.3"/>
    <axis xyz="0.6 0 0.8"/>
    <limit lower="-0.5" upper="0.5" effort="200" velocity="1"/>
  </joint>
  <link name="carriage">
    <inertial>
      <origin xyz="0.05 -0.02 0.1" rpy="0.4 0.1 -0.3"/>
      <mass value="2.5"/>
      <inertia ixx="0.04" ixy="0.002" ixz="-0.001" iyy="0.05" iyz="0.003" izz="0.06"/>
    </inertial>
  </link>
  <joint name="sensor_mount" type="fixed">
    <parent link="carriage"/><child link="sensor"/>
    <origin xyz="0.2 0 0.05" rpy="0 0.5 0"/>
  </joint>
  <link name="sensor">
    <inertial>
      <origin xyz="0.01 0.02 0.03" rpy="0.2 0 0.1"/>
      <mass value="0.4"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.0025"/>
    </inertial>
  </link>
  <joint name="hinge" type="revolute">
    <parent link="carriage"/><child link="arm"/>
    <origin xyz="0.3 0.0 0.1" rpy="-0.7 0.3 1.1"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="50" velocity="3"/>
  </joint>
  <link name="arm">
    <inertial>
      <origin xyz="0.2 0.01 -0.03" rpy="0 0 0"/>
      <mass value="1.2"/>
      <inertia ixx="0.002" ixy="0.0001" ixz="0" iyy="0.03" iyz="0" izz="0.031"/>
    </inertial>
  </link>
  <joint name="elbow_offset" type="fixed">
    <parent link="arm"/><child link="forearm_root"/>
    <origin xyz="0.4 0 0" rpy="0 0 0.25"/>
  </joint>
  <link name="forearm_root"/>
  <joint name="spin" type="continuous">
    <parent link="forearm_root"/><child link="forearm"/>
    <origin xyz="0.05 0.02 0" rpy="1.2 0 0"/>
    <axis xyz="0 0 -1"/>
    <limit effort="10" velocity="6"/>
  </joint>
  <link name="forearm">
    <inertial>
      <origin xyz="0 0 0.15" rpy="0.3 0.2 0.1"/>
      <mass value="0.8"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.012" iyz="0" izz="0.004"/>
    </inertial>
  </link>
  <joint name="tool_mount" type="fixed">
    <parent link="forearm"/><child link="tool"/>
    <origin xyz="0 0 0.3" rpy="0 0 0"/>
  </joint>
  <link name="tool">
    <inertial>
      <origin xyz="0 0 0.02"/>
      <mass value="0.3"/>
      <inertia ixx="0.0004" ixy="0" ixz="0" iyy="0.0004" iyz="0" izz="0.0002"/>
    </inertial>
  </link>
</robot>
"""

OWN_SIDECAR = """
tip_link: tool
gravity: [0.5, -1.0, -9.7]
armature: [0.3, 0.05, 0.02]
uncertainty: {viscous: [1.0, 0.5, 0.1], amplitude: [0.2, 0.3, 0.4], frequency: [1.0, 2.0, 3.0]}
"""


@pytest.fixture
def own(tmp_path):
    urdf = tmp_path / "own.urdf"
    urdf.write_text(OWN_URDF)
    (tmp_path / "own.yaml").write_text(OWN_SIDECAR)
    return load_urdf(urdf)


def test_own_urdf_equals_pinocchio(own):
    assert own.joint_names == ("slide", "hinge", "spin")
    assert own.joint_types == ("prismatic", "revolute", "continuous")
    assert own.lower[2] == -np.inf and own.upper[2] == np.inf
    assert own.lower[:2].tolist() == [-0.5, -2.0] and own.effort_limit.tolist() == [200, 50, 10]
    assert own.tip_link == "tool" and own.base_link == "world"
    np.testing.assert_allclose(own.masses, [2.9, 1.2, 1.1])  # sensor and tool merged in
    assert own.gravity.tolist() == [0.5, -1.0, -9.7]
    compare_with_pinocchio(own, seed=42)


def test_below_a_named_tip_nothing_is_modelled(tmp_path):
    """The tip named: a moving joint (a gripper) below it is dropped, not refused."""
    extra = OWN_URDF.replace(
        "</robot>",
        '<joint name="finger" type="prismatic"><parent link="tool"/><child link="finger"/>'
        '<axis xyz="0 1 0"/><limit lower="0" upper="0.04" effort="5" velocity="0.1"/></joint>'
        '<link name="finger"><inertial><mass value="0.1"/>'
        '<inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/></inertial></link>'
        "</robot>",
    )
    with pytest.raises(RobotDescriptionError, match="name the tip"):
        parse_chain(extra, "x.urdf")
    with_tip = parse_chain(extra, "x.urdf", tip="tool")
    without = parse_chain(OWN_URDF, "x.urdf", tip="tool")
    assert with_tip.joint_names == without.joint_names
    assert "finger" not in with_tip.frame_names
    for field in ("mass", "mc", "inertia", "rot", "pos"):
        assert np.array_equal(getattr(with_tip, field), getattr(without, field))


# --- refusals: one line naming the file, the element and the rule ------------------------

CHAIN = """<robot name="t">
  <link name="b"/>
  <joint name="j1" type="revolute"><parent link="b"/><child link="l1"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="10" velocity="1"/></joint>
  <link name="l1"><inertial><mass value="1"/>
    <inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link>
  EXTRA
</robot>"""
LIMIT = '<limit lower="-1" upper="1" effort="10" velocity="1"/>'
INERTIAL = (
    '<inertial><mass value="1"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" '
    'izz="0.1"/></inertial>'
)


def joint(name, jtype, parent, child, inner=LIMIT):
    return (
        f'<joint name="{name}" type="{jtype}"><parent link="{parent}"/><child link="{child}"/>'
        f"{inner}</joint>"
    )


def link(name, inertial=INERTIAL):
    return f'<link name="{name}">{inertial}</link>'


BAD = {
    "branch with a moving joint": (
        joint("j2", "revolute", "l1", "l2")
        + link("l2")
        + joint("j3", "revolute", "l1", "l3")
        + link("l3"),
        {"tip": "l2"},
        '<joint name="j3">',
        "off the chain",
    ),
    "several leaves": (
        joint("j2", "revolute", "l1", "l2")
        + link("l2")
        + joint("j3", "fixed", "l1", "l3")
        + link("l3"),
        {},
        '<link name="b">',
        "name the tip",
    ),
    "mimic": (
        joint("j2", "revolute", "l1", "l2", LIMIT + '<mimic joint="j1"/>') + link("l2"),
        {},
        '<joint name="j2">',
        "mimic joints are not supported",
    ),
    "planar": (joint("j2", "planar", "l1", "l2") + link("l2"), {}, '<joint name="j2">', "planar"),
    "floating": (
        joint("j2", "floating", "l1", "l2") + link("l2"),
        {},
        '<joint name="j2">',
        "floating",
    ),
    "unknown type": (
        joint("j2", "hinge", "l1", "l2") + link("l2"),
        {},
        '<joint name="j2">',
        "unknown type",
    ),
    "revolute without limit": (
        joint("j2", "revolute", "l1", "l2", "") + link("l2"),
        {},
        '<joint name="j2">',
        "a revolute joint needs <limit lower upper effort velocity>",
    ),
    "limit without lower": (
        joint("j2", "revolute", "l1", "l2", '<limit upper="1" effort="1" velocity="1"/>')
        + link("l2"),
        {},
        '<joint name="j2"> <limit>',
        "needs attribute 'lower'",
    ),
    "continuous without velocity": (
        joint("j2", "continuous", "l1", "l2", '<limit effort="1"/>') + link("l2"),
        {},
        '<joint name="j2"> <limit>',
        "a continuous joint needs attribute 'velocity'",
    ),
    "zero effort": (
        joint("j2", "revolute", "l1", "l2", LIMIT.replace('effort="10"', 'effort="0"'))
        + link("l2"),
        {},
        '<joint name="j2"> <limit>',
        "effort=0.0 must be > 0",
    ),
    "zero mass": (
        joint("j2", "revolute", "l1", "l2") + link("l2", ""),
        {},
        '<link name="l2">',
        "the body moved by joint 'j2' has zero mass",
    ),
    "negative mass": (
        joint("j2", "revolute", "l1", "l2")
        + link("l2", INERTIAL.replace('value="1"', 'value="-1"')),
        {},
        '<link name="l2"> <mass>',
        "is negative",
    ),
    "inertia not positive": (
        joint("j2", "revolute", "l1", "l2")
        + link("l2", INERTIAL.replace('ixx="0.1"', 'ixx="-0.1"')),
        {},
        '<link name="l2"> <inertia>',
        "not positive semi-definite",
    ),
    "triangle inequality": (
        joint("j2", "revolute", "l1", "l2")
        + link("l2", INERTIAL.replace('izz="0.1"', 'izz="0.3"')),
        {},
        '<link name="l2"> <inertia>',
        "triangle inequality",
    ),
    "point mass body": (
        joint("j2", "prismatic", "l1", "l2")
        + link(
            "l2",
            '<inertial><mass value="1"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" '
            'iyz="0" izz="0"/></inertial>',
        ),
        {},
        '<link name="l2"> <inertia>',
        "not positive definite",
    ),
    "duplicate link": (link("l1"), {}, '<link name="l1">', "duplicate link name"),
    "duplicate joint": (
        joint("j1", "fixed", "l1", "l2") + link("l2"),
        {},
        '<joint name="j1">',
        "duplicate joint name",
    ),
    "unknown child": (
        joint("j2", "revolute", "l1", "nowhere"),
        {},
        '<joint name="j2">',
        "child link 'nowhere' is not a <link>",
    ),
    "unknown parent": (
        joint("j2", "fixed", "ghost", "l2") + link("l2"),
        {},
        '<joint name="j2">',
        "parent link 'ghost' is not a <link>",
    ),
    "malformed number": (
        joint("j2", "revolute", "l1", "l2", '<origin xyz="0 0 abc"/>' + LIMIT) + link("l2"),
        {},
        '<joint name="j2"> <origin>',
        "xyz='0 0 abc' is not 3 finite number(s)",
    ),
    "malformed mass": (
        joint("j2", "revolute", "l1", "l2")
        + link("l2", INERTIAL.replace('value="1"', 'value="1kg"')),
        {},
        '<link name="l2"> <mass>',
        "value='1kg' is not 1 finite number(s)",
    ),
    "zero axis": (
        joint("j2", "revolute", "l1", "l2", '<axis xyz="0 0 0"/>' + LIMIT) + link("l2"),
        {},
        '<joint name="j2"> <axis>',
        "zero vector",
    ),
    "not XML": ("<link", {}, "<robot>", "not well-formed XML"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_urdf_is_refused_with_one_line(case):
    extra, kw, element, rule = BAD[case]
    with pytest.raises(RobotDescriptionError) as err:
        parse_chain(CHAIN.replace("EXTRA", extra), "bad.urdf", **kw)
    msg = str(err.value)
    assert "\n" not in msg
    assert msg.startswith(f"bad.urdf: {element}: "), msg
    assert rule in msg, msg


def test_the_refusal_cases_are_otherwise_valid():
    """The base chain (and a fixed branch) parse: each refusal above is its own rule's."""
    ok = parse_chain(CHAIN.replace("EXTRA", ""), "ok.urdf")
    assert ok.joint_names == ("j1",)
    fixed_branch = (
        joint("j2", "revolute", "l1", "l2")
        + link("l2")
        + joint("j3", "fixed", "l1", "l3")
        + link("l3")
    )
    assert parse_chain(CHAIN.replace("EXTRA", fixed_branch), "ok.urdf", tip="l2").joint_names == (
        "j1",
        "j2",
    )
    cont = joint("j2", "continuous", "l1", "l2", '<limit effort="1" velocity="1"/>') + link("l2")
    assert parse_chain(CHAIN.replace("EXTRA", cont), "ok.urdf").joint_types[1] == "continuous"


SIDECAR_BAD = {
    "armature: [0.1, 0.2]": ("armature", "must be a list of 1 numbers"),
    "armature: [-0.1]": ("armature", "must be >= 0"),
    "viscous_friction: [.nan]": ("viscous_friction", "finite"),
    "coulomb_friction: [-1.0]": ("coulomb_friction", "must be >= 0"),
    "gravity: [0, 0]": ("gravity", "must be a list of 3 numbers"),
    "uncertainty: {viscous: [1.0, 2.0]}": ("uncertainty.viscous", "must be a list of 1"),
    "uncertainty: {amplitude: [-1.0]}": ("uncertainty.amplitude", "must be >= 0"),
    "uncertainty: {phase: [1.0]}": ("uncertainty", "viscous, amplitude, frequency"),
    "armatur: [0.1]": ("armatur", "unknown key"),
    "closed_form: rnea": ("closed_form", "must be 'akb'"),
    "tip_link: nowhere": ('<link name="nowhere">', "tip link is not a <link>"),
    "armature: [": ("sidecar", "not valid YAML"),
}


@pytest.mark.parametrize("text", sorted(SIDECAR_BAD))
def test_bad_sidecar_is_refused_with_one_line(tmp_path, text):
    urdf = tmp_path / "r.urdf"
    urdf.write_text(CHAIN.replace("EXTRA", ""))
    side = tmp_path / "r.yaml"
    side.write_text(text + "\n")
    element, rule = SIDECAR_BAD[text]
    with pytest.raises(RobotDescriptionError) as err:
        am.load_robot(side)
    msg = str(err.value)
    assert "\n" not in msg and msg.startswith(f"{tmp_path}/r."), msg
    assert f": {element}: " in msg and rule in msg, msg


def test_unknown_robot_name_is_refused():
    with pytest.raises(RobotDescriptionError, match="not a shipped robot"):
        am.load_robot("r2d2")


# --- command line ----------------------------------------------------------------------


def run_cli(*args):
    return subprocess.run(
        [sys.executable, "-m", "arm_model", *map(str, args)], capture_output=True, text=True
    )


def test_cli_check_and_add(tmp_path):
    r = run_cli("check", ROBOTS_DIR / "ur5" / "ur5.urdf")
    assert r.returncode == 0, r.stderr
    assert "n = 6 joints" in r.stdout and "shoulder_pan_joint" in r.stdout and "8.393" in r.stdout
    bad = tmp_path / "bad.urdf"
    bad.write_text(CHAIN.replace("EXTRA", joint("j2", "planar", "l1", "l2") + link("l2")))
    r = run_cli("check", bad)
    assert r.returncode == 2 and r.stdout == ""
    assert r.stderr.count("\n") == 1 and '<joint name="j2">' in r.stderr
    src = tmp_path / "own_src.urdf"
    src.write_text(OWN_URDF)
    r = run_cli("add", "mine", src, "--into", tmp_path / "robots")  # two leaves: refused
    assert r.returncode == 2 and "name the tip" in r.stderr
    assert not (tmp_path / "robots").exists()
    r = run_cli("add", "mine", src, "--tip", "tool", "--into", tmp_path / "robots")
    assert r.returncode == 0, r.stderr
    added = am.load_robot(tmp_path / "robots" / "mine" / "mine.yaml")
    assert added.name == "mine" and added.n == 3 and added.armature.tolist() == [0.0] * 3
    assert added.urdf_xml == OWN_URDF
    r = run_cli("add", "mine", src, "--tip", "tool", "--into", tmp_path / "robots")
    assert r.returncode == 2 and "exists already" in r.stderr


def test_a_sidecar_is_parsed_once_and_read_again_when_it_changes(tmp_path):
    """read_sidecar keeps the parsed document per file state: every call has its own copy,
    and an edited file is read again."""
    path = tmp_path / "arm.yaml"
    path.write_text("armature: [0.1, 0.2]\nnotes: first\n")
    a = read_sidecar(path)
    a["armature"].append(9.0)
    b = read_sidecar(path)
    assert b == {"armature": [0.1, 0.2], "notes": "first"}
    path.write_text("armature: [0.3, 0.4]\nnotes: second, longer\n")
    assert read_sidecar(path) == {"armature": [0.3, 0.4], "notes": "second, longer"}
    path.write_text("armature: [0.3\n")
    with pytest.raises(RobotDescriptionError, match="not valid YAML"):
        read_sidecar(path)


# --- package layout ----------------------------------------------------------------------

ALLOWED_IMPORTS = {
    "numpy",
    "numba",
    "yaml",
    "xml",
    "arm_model",
    "puma560_model",  # the PUMA preset's closed form (arm_model.dynamics)
    "__future__",
    "argparse",
    "collections",
    "copy",
    "dataclasses",
    "functools",
    "math",
    "pathlib",
    "shutil",
    "sys",
}


def test_arm_model_imports_neither_ros_nor_pinocchio():
    pkg = Path(am.__file__).resolve().parent
    for path in pkg.glob("*.py"):
        names = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names |= {a.name.split(".")[0] for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.module:
                names.add(node.module.split(".")[0])
        assert names <= ALLOWED_IMPORTS, f"{path.name} imports {names - ALLOWED_IMPORTS}"
