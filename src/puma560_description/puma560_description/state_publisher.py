"""state_publisher: the arm's URDF on ``/robot_description`` and its link frames on ``/tf``.

What ``robot_state_publisher`` does for a ROS arm, for the graph's three arms at once, so that
a bag (or Foxglove, live) shows the robot moving.  The arm is the ``robot`` parameter's (an
arm_model robot; the graph runner sets it to the plant's).  For the paper preset
``puma560_3dof``:

* ``/robot_description`` (std_msgs/String, latched): ``urdf/puma560_3dof.urdf``.
* ``/tf_static`` (tf2_msgs/TFMessage, latched): ``world`` -> ``<arm>/base_link`` for each arm,
  and each arm's fixed ``wrist`` joint.
* ``/tf`` (tf2_msgs/TFMessage): ``<arm>/base_link`` -> ``link_1`` -> ``link_2`` -> ``link_3``
  from the joint positions, stamped with their message's stamp (simulation time), at most
  ``tf_rate`` times per simulated second.

For any other robot (:class:`RobotFrames`): ``/robot_description`` is its URDF
(``Robot.urdf_xml``), ``/tf_static`` carries ``world`` -> ``<arm>/<base link>`` and every
link fixed to its URDF parent, ``/tf`` every other link of ``Robot.link_names`` relative to
its URDF parent, from ``arm_model.kernels.forward_kinematics``.

The arms (frame prefixes): ``measured/`` from ``/joint_states`` (what the observers see),
``true/`` from ``/puma_sim/ground_truth`` (the plant's state) and ``reference/`` from
``/ftc_controller/reference`` (q_d): a fault shows as the true arm leaving the reference.
The frames are the AKB model's (``puma560_model.kinematics``, checked against the URDF in
``test/description/test_description.py``).  Only positions are read; messages that do not decode or
carry not one position per joint are ignored and counted.
"""

from __future__ import annotations

import struct
import sys
from pathlib import Path

from ftc_common.parameters import ROBOT, Param

#: (frame prefix, topic) of each arm drawn.
ARMS = (
    ("measured/", "/joint_states"),
    ("true/", "/puma_sim/ground_truth"),
    ("reference/", "/ftc_controller/reference"),
)
TF, TF_STATIC, ROBOT_DESCRIPTION = "/tf", "/tf_static", "/robot_description"
#: A header stamp (int32 sec, uint32 nanosec) after the 4-byte CDR encapsulation header.
_STAMP_LE, _STAMP_BE = struct.Struct("<iI"), struct.Struct(">iI")

#: The paper preset: its frames are the AKB model's (:func:`arm_matrices`).
PRESET = "puma560_3dof"

NODE_PARAMETERS = (
    ROBOT,
    Param(
        "tf_rate",
        50.0,
        "Most /tf updates per arm per simulated second (simulation time); 0 = one per "
        "joint-state message.",
        0.0,
        100000.0,
        units="Hz",
    ),
    Param("world_frame", "world", "Frame every arm's base_link is attached to."),
    Param(
        "urdf_file",
        "",
        "URDF published on /robot_description; empty = the robot's (for puma560_3dof the "
        "package's puma560_3dof.urdf).",
    ),
)


def urdf_path() -> Path:
    """The installed ``share/puma560_description/urdf/puma560_3dof.urdf``."""
    from ament_index_python.packages import get_package_share_directory

    return Path(get_package_share_directory("puma560_description")) / "urdf" / "puma560_3dof.urdf"


def _transform(parent: str, child: str, matrix, stamp):
    from geometry_msgs.msg import TransformStamped

    from puma560_model.kinematics import quaternion

    t = TransformStamped()
    t.header.stamp = stamp
    t.header.frame_id, t.child_frame_id = parent, child
    t.transform.translation.x = float(matrix[0, 3])
    t.transform.translation.y = float(matrix[1, 3])
    t.transform.translation.z = float(matrix[2, 3])
    x, y, z, w = quaternion(matrix[:3, :3])
    t.transform.rotation.x, t.transform.rotation.y = x, y
    t.transform.rotation.z, t.transform.rotation.w = z, w
    return t


def arm_transforms(prefix: str, q, stamp) -> list:
    """geometry_msgs/TransformStamped of :func:`arm_matrices` (what :func:`encode_tf_message`
    serializes)."""
    return [_transform(parent, child, m, stamp) for parent, child, m in arm_matrices(prefix, q)]


def encode_tf_message(transforms) -> bytes:
    """tf2_msgs/TFMessage of ``(stamp_ns, parent, child, matrix)`` tuples, serialized (plain
    little-endian CDR, the bytes rclpy's serializer gives;
    ``test/description/test_description.py``).

    About 10 times cheaper than building the message and letting rclpy serialize it, which
    at 150 messages per simulated second would cost the graph's executor 2 % of a tick."""
    from puma560_model.kinematics import quaternion

    out = bytearray(b"\x00\x01\x00\x00")
    out += struct.pack("<I", len(transforms))

    def string(text: str) -> None:
        raw = text.encode() + b"\x00"
        out.extend(b"\x00" * (-len(out) % 4))
        out.extend(struct.pack("<I", len(raw)))
        out.extend(raw)

    for ns, parent, child, m in transforms:
        out.extend(b"\x00" * (-len(out) % 4))
        out.extend(struct.pack("<iI", *divmod(int(ns), 1_000_000_000)))
        string(parent)
        string(child)
        out.extend(b"\x00" * (-(len(out) - 4) % 8))  # float64: 8-aligned after the header
        out.extend(struct.pack("<3d", float(m[0, 3]), float(m[1, 3]), float(m[2, 3])))
        out.extend(struct.pack("<4d", *quaternion(m[:3, :3])))
    return bytes(out)


def arm_matrices(prefix: str, q) -> list:
    """(parent, child, T) of the moving joints of one arm (base_link -> link_1 -> link_3)."""
    import numpy as np

    from puma560_model import kinematics as k

    steps = k.link_transforms(q)
    base = np.eye(4)
    base[2, 3] = k.SHOULDER_HEIGHT
    parents = ("base_link", "link_1", "link_2")
    return [
        (prefix + parent, prefix + child, base @ steps[0] if i == 0 else steps[i])
        for i, (parent, child) in enumerate(zip(parents, k.FRAMES[:3], strict=True))
    ]


def static_transforms(world: str, stamp) -> list:
    """world -> <arm>/base_link and each arm's fixed wrist joint."""
    import numpy as np

    from puma560_model import kinematics as k

    out = []
    wrist = k.link_transforms((0.0, 0.0, 0.0))[3]
    for prefix, _ in ARMS:
        out.append(_transform(world, prefix + "base_link", np.eye(4), stamp))
        out.append(_transform(prefix + "link_3", prefix + "wrist_center", wrist, stamp))
    return out


def _urdf_parents(urdf_xml: str) -> dict:
    """{child link: parent link} of the URDF's joints."""
    import xml.etree.ElementTree as ET

    out = {}
    for joint in ET.fromstring(urdf_xml).iter("joint"):
        parent, child = joint.find("parent"), joint.find("child")
        if parent is not None and child is not None:
            out[child.get("link")] = parent.get("link")
    return out


class RobotFrames:
    """The link frames of an arm_model robot (any n): each link of ``Robot.link_names``
    but the base relative to its URDF parent (the nearest modelled ancestor; the base if
    none).  Links fixed to their parent (the same merged body) go to ``/tf_static``, the
    others to ``/tf``."""

    def __init__(self, robot):
        import numpy as np

        self.robot = robot
        self.n = robot.n
        names = robot.link_names
        index = {name: i for i, name in enumerate(names)}
        parents = _urdf_parents(robot.urdf_xml)
        body = robot.model.frame_body
        self.base = names[0]
        self.links = []  # (parent index, child index, fixed)
        for i, name in enumerate(names[1:], start=1):
            parent = parents.get(name)
            while parent is not None and parent not in index:
                parent = parents.get(parent)
            p = index.get(parent, 0)
            self.links.append((p, i, bool(body[p] == body[i])))
        self._q = np.zeros(self.n)

    def matrices(self, prefix: str, q, fixed: bool = False) -> list:
        """(parent, child, T) of the moving links (``fixed``: of the fixed ones) at ``q``."""
        import numpy as np

        from arm_model.kernels import forward_kinematics

        self._q[:] = q
        fk = forward_kinematics(self.robot.model, self._q)
        names, out = self.robot.link_names, []
        for p, i, is_fixed in self.links:
            if is_fixed != fixed:
                continue
            rot, pos = fk[p, :3, :3], fk[p, :3, 3]
            inv = np.eye(4)
            inv[:3, :3] = rot.T
            inv[:3, 3] = -(rot.T @ pos)
            out.append((prefix + names[p], prefix + names[i], inv @ fk[i]))
        return out

    def static_transforms(self, world: str, stamp) -> list:
        """world -> <arm>/<base link> and each arm's fixed links."""
        import numpy as np

        out = []
        for prefix, _ in ARMS:
            out.append(_transform(world, prefix + self.base, np.eye(4), stamp))
            for parent, child, m in self.matrices(prefix, self._q, fixed=True):
                out.append(_transform(parent, child, m, stamp))
        return out


def make_node(**kwargs):
    from rclpy.node import Node
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String

    from ftc_ros import cdr, params, topics
    from ftc_ros.messages import stamp as make_stamp
    from ftc_ros.validation import BadMessage
    from tf2_msgs.msg import TFMessage

    class StatePublisher(Node):
        def __init__(self):
            super().__init__("puma560_state_publisher", **kwargs)
            v = params.declare_table(self, NODE_PARAMETERS)
            if v["robot"] == PRESET:
                self.frames, self.n = None, 3  # the AKB model's frames (arm_matrices)
                path = Path(v["urdf_file"]) if v["urdf_file"] else urdf_path()
                urdf = path.read_text()  # OSError: exits with the reason (run_node)
            else:
                from arm_model.robot import load_robot

                robot = load_robot(v["robot"])  # RobotDescriptionError: exits with the reason
                self.frames, self.n = RobotFrames(robot), robot.n
                path = Path(v["urdf_file"]) if v["urdf_file"] else robot.urdf_path
                urdf = path.read_text() if v["urdf_file"] else robot.urdf_xml
            self.period_ns = int(1e9 / v["tf_rate"]) if v["tf_rate"] > 0 else 0
            latched = QoSProfile(
                history=HistoryPolicy.KEEP_LAST,
                depth=1,
                reliability=ReliabilityPolicy.RELIABLE,
                durability=DurabilityPolicy.TRANSIENT_LOCAL,
            )
            self.pub_desc = self.create_publisher(String, ROBOT_DESCRIPTION, latched)
            self.pub_static = self.create_publisher(TFMessage, TF_STATIC, latched)
            self.pub_tf = self.create_publisher(
                TFMessage,
                TF,
                QoSProfile(
                    history=HistoryPolicy.KEEP_LAST,
                    depth=100,
                    reliability=ReliabilityPolicy.RELIABLE,
                    durability=DurabilityPolicy.VOLATILE,
                ),
            )
            self.pub_desc.publish(String(data=urdf))
            statics = static_transforms if self.frames is None else self.frames.static_transforms
            self.pub_static.publish(TFMessage(transforms=statics(v["world_frame"], make_stamp(0))))
            self.last_ns = {prefix: None for prefix, _ in ARMS}
            self.ignored = 0
            for prefix, topic in ARMS:
                self.create_subscription(
                    JointState,
                    topic,
                    lambda data, p=prefix: self.on_joints(p, data),
                    topics.DATA_QOS,
                    raw=True,
                )
            self._decode, self._bad = cdr.decode_joint_state, BadMessage
            self.get_logger().info(
                f"publishing {path.name} and the /tf of {len(ARMS)} arms "
                f"({', '.join(p.rstrip('/') for p, _ in ARMS)}), at most "
                f"{v['tf_rate']:g} per simulated second"
            )

        def on_joints(self, prefix: str, data: bytes) -> None:
            # The stamp straight from the CDR bytes: most messages are skipped (tf_rate)
            # without decoding, which is what this callback costs the graph per tick.
            if len(data) < 12:
                self.ignored += 1
                return
            sec, nanosec = (
                _STAMP_LE.unpack_from(data, 4) if data[1] & 1 else _STAMP_BE.unpack_from(data, 4)
            )
            ns = sec * 1_000_000_000 + nanosec
            last = self.last_ns[prefix]
            if last is not None and ns < last + self.period_ns:
                return
            try:
                msg = self._decode(data)
            except self._bad:
                self.ignored += 1
                return
            if len(msg.position) != self.n:
                self.ignored += 1
                return
            self.last_ns[prefix] = ns
            moving = (
                arm_matrices(prefix, msg.position)
                if self.frames is None
                else self.frames.matrices(prefix, msg.position)
            )
            self.pub_tf.publish(
                encode_tf_message([(ns, parent, child, m) for parent, child, m in moving])
            )

    return StatePublisher()


def main(args=None):
    from ftc_ros import runtime

    return runtime.run_node(make_node, "puma560_description state_publisher", args)


if __name__ == "__main__":
    sys.exit(main())
