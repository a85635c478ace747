"""Forward kinematics of the PUMA 560's first three joints, in the frames of the AKB model.

Armstrong, Khatib & Burdick (1986), Table A1: modified Denavit-Hartenberg parameters
(Craig's convention; frame i on joint axis i), the frames in which
:mod:`puma560_model.akb_model`'s dynamics are written.  Row i gives alpha_{i-1} (rad),
a_{i-1} (m) and d_i (m); joint i turns frame i by q_i about its z axis:

    T_{i-1,i} = RotX(alpha_{i-1}) TransX(a_{i-1}) RotZ(q_i) TransZ(d_i)

    i   alpha_{i-1}   a_{i-1} (m)   d_i (m)
    1       0            0           0
    2     -pi/2          0           0.2435
    3       0            0.4318     -0.0934
    4     +pi/2         -0.0203      0.4331     (the wrist centre: q4 = 0, fixed here)

Frame 0 is the base frame at the shoulder (z up, on joint 1's axis); AKB's frame 2 lies in
the upper arm's mid-plane, frame 3 in the forearm's (net shoulder offset 0.2435 - 0.0934 =
0.1501 m).  q = 0 is AKB's "L" pose (upper arm horizontal along x, forearm up); the
vertical "ready" pose is q = [0, -pi/2, pi/2].  The shoulder is :data:`SHOULDER_HEIGHT` above
the floor the pedestal stands on.  ROS-free; numpy only.
"""

from __future__ import annotations

from math import cos, pi, sin

import numpy as np

#: Modified DH rows (alpha_{i-1} rad, a_{i-1} m, d_i m) of frames 1-3 and the wrist centre.
MDH = (
    (0.0, 0.0, 0.0),
    (-pi / 2, 0.0, 0.2435),
    (0.0, 0.4318, -0.0934),
    (pi / 2, -0.0203, 0.4331),
)
#: Height of the shoulder (frame 0) above the floor: 26.45 in (m).
SHOULDER_HEIGHT = 0.67183
#: Frame names, as the URDF's links (src/puma560_description) name them.
FRAMES = ("link_1", "link_2", "link_3", "wrist_center")


def mdh_transform(alpha: float, a: float, d: float, theta: float) -> np.ndarray:
    """RotX(alpha) TransX(a) RotZ(theta) TransZ(d) as a 4x4 homogeneous matrix."""
    ca, sa, ct, st = cos(alpha), sin(alpha), cos(theta), sin(theta)
    return np.array(
        [
            [ct, -st, 0.0, a],
            [st * ca, ct * ca, -sa, -sa * d],
            [st * sa, ct * sa, ca, ca * d],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def link_transforms(q) -> list[np.ndarray]:
    """[T_0,1, T_1,2, T_2,3, T_3,wrist]: each frame relative to its parent, at joints ``q``."""
    thetas = (float(q[0]), float(q[1]), float(q[2]), 0.0)
    return [mdh_transform(*row, th) for row, th in zip(MDH, thetas, strict=True)]


def forward_kinematics(q) -> dict[str, np.ndarray]:
    """{frame name: T_0,frame} of :data:`FRAMES` at joints ``q`` (rad), in the base frame."""
    out, t = {}, np.eye(4)
    for name, step in zip(FRAMES, link_transforms(q), strict=True):
        t = t @ step
        out[name] = t
    return out


def wrist_position(q) -> np.ndarray:
    """Position (m) of the wrist centre in the base frame."""
    return forward_kinematics(q)["wrist_center"][:3, 3]


def quaternion(r: np.ndarray) -> tuple[float, float, float, float]:
    """(x, y, z, w) of a rotation matrix (w >= 0)."""
    m = r
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    if tr > 0.0:
        s = 2.0 * np.sqrt(tr + 1.0)
        w, x = 0.25 * s, (m[2, 1] - m[1, 2]) / s
        y, z = (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * np.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        w, x = (m[2, 1] - m[1, 2]) / s, 0.25 * s
        y, z = (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * np.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        w, x = (m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s
        y, z = 0.25 * s, (m[1, 2] + m[2, 1]) / s
    else:
        s = 2.0 * np.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        w, x = (m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s
        y, z = (m[1, 2] + m[2, 1]) / s, 0.25 * s
    if w < 0.0:
        x, y, z, w = -x, -y, -z, -w
    return float(x), float(y), float(z), float(w)
