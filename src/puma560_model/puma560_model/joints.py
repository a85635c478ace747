"""The arm's joints, as every topic of the graph names them.

Apart from :mod:`puma560_model.akb_model` so that what only moves messages (ros_io, the recorder,
the command-line tools) does not import the compiled model and numba (about 60 MB of RSS).
"""

#: Joint names used on every topic of the graph.
JOINT_NAMES = ("joint_1", "joint_2", "joint_3")
N_JOINTS = 3
