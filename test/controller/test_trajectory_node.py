"""The controller node's ~/joint_trajectory input in-process: replace, stop, refuse, flood."""

import math

from builtin_interfaces.msg import Duration
from test_controller_node import EST, TICK_NS, Graph, y_at
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from ftc_controller import joint_trajectory as jt
from ftc_controller.controller_node import TRAJECTORY_STATUS
from ftc_controller.law import FTCController, params_from_values
from ftc_ros import messages

from rosutil import spin_until

NAMES = ["joint_1", "joint_2", "joint_3"]
TOPIC = "/ftc_controller/joint_trajectory"


def traj_msg(points, names=NAMES, stamp_ns=0):
    """points: [(t s, positions, velocities, accelerations)]."""
    msg = JointTrajectory(joint_names=list(names))
    msg.header.stamp = messages.stamp(stamp_ns)
    for t, p, v, a in points:
        ns = int(round(t * 1e9))
        msg.points.append(
            JointTrajectoryPoint(
                positions=list(p),
                velocities=list(v),
                accelerations=list(a),
                time_from_start=Duration(sec=ns // 10**9, nanosec=ns % 10**9),
            )
        )
    return msg


def digest_of(msg):
    pts = msg.points
    return jt.digest(
        msg.joint_names,
        [p.time_from_start.sec * 10**9 + p.time_from_start.nanosec for p in pts],
        [list(p.positions) for p in pts],
        [list(p.velocities) for p in pts],
        [list(p.accelerations) for p in pts],
        messages.stamp_ns(msg.header.stamp),
    )


#: Limits for moves of a few 1 ms ticks (the defaults refuse them, as the last test shows).
FAST = {"max_velocity": [100.0] * 3, "max_acceleration": [1e5] * 3}


def core_controller():
    return FTCController(params_from_values(FAST))


class TrajGraph(Graph):
    def __init__(self, ctx, executor, **params):
        super().__init__(ctx, executor, stale_timeout=0.0, **(FAST | params))
        self.pub_traj = self.node.create_publisher(JointTrajectory, TOPIC, 10)
        spin_until(
            self.ex,
            lambda: self.pub_traj.get_subscription_count() >= 1,
            what="trajectory topic matched",
        )

    def tick(self, k):
        self.measure(k, y_at(k))
        self.estimate(k, y_at(k), *EST)
        self.torque_for(k)
        return self.ref_for(k)

    def events(self, digest=None):
        return events_of(self, digest)

    def wait_event(self, digest, kind):
        return wait_event(self, digest, kind)


def events_of(g, digest=None):
    """The controller's trajectory statuses (key: value), in order, for ``digest`` or all."""
    out = []
    for m in g.diag.msgs:
        for s in m.status:
            if s.name == TRAJECTORY_STATUS:
                kv = {x.key: x.value for x in s.values}
                if digest is None or kv["digest"] == digest:
                    out.append(kv)
    return out


def wait_event(g, digest, kind):
    spin_until(
        g.ex,
        lambda: any(e["event"] == kind for e in events_of(g, digest)),
        what=f"trajectory {digest} {kind}",
    )
    return next(e for e in events_of(g, digest) if e["event"] == kind)


def reference_of(msg):
    return tuple(msg.position), tuple(msg.velocity), tuple(msg.effort)


def test_trajectory_replaces_the_cosine_from_its_stamp(ros_context, executor):
    g = TrajGraph(ros_context, executor)
    core = core_controller()
    # joint names in another order than the robot's: matched by name
    msg = traj_msg(
        [(0.004, (0.02, 0.01, -0.01), (0, 0, 0), (0, 0, 0))],
        names=["joint_2", "joint_1", "joint_3"],
        stamp_ns=3 * TICK_NS,
    )
    d = digest_of(msg)
    for k in range(2):
        assert reference_of(g.tick(k)) == core.reference_at(k * 1e-3)
    g.pub_traj.publish(msg)
    acc = g.wait_event(d, "accepted")
    assert acc["start_s"] == repr(0.003) and "quintic" in acc["detail"]
    tr = jt.check(jt.move_to(NAMES, (0.01, 0.02, -0.01), 0.004), NAMES, core.params.limits)
    core.source.submit(tr, d, 0.003)
    for k in range(2, 10):
        assert reference_of(g.tick(k)) == core.reference_at(k * 1e-3), k
    act = g.wait_event(d, "active")
    assert act["tick_ns"] == str(3 * TICK_NS)  # the first tick at or after the stamp
    assert g.wait_event(d, "done")["tick_ns"] == str(7 * TICK_NS)
    assert reference_of(g.ref_for(9))[0] == (0.01, 0.02, -0.01)


def test_stamp_zero_is_the_next_tick_and_empty_stops(ros_context, executor):
    g = TrajGraph(ros_context, executor)
    core = core_controller()
    for k in range(3):
        g.tick(k)
        core.reference_at(k * 1e-3)
    msg = traj_msg([])
    g.pub_traj.publish(msg)
    g.wait_event(digest_of(msg), "accepted")
    ref = reference_of(g.tick(3))
    assert ref[0] == core.reference_at(3e-3)[0] and ref[1] == (0.0,) * 3 and ref[2] == (0.0,) * 3
    assert g.wait_event(digest_of(msg), "active")["tick_ns"] == str(3 * TICK_NS)
    assert reference_of(g.tick(4)) == ref  # held


BAD = [
    ("wrong names", dict(names=["joint_1", "joint_2", "wrist"]), "unknown joint names"),
    ("missing", dict(names=["joint_1", "joint_2"], pos=(0.1, 0.1)), "joint names missing"),
    ("nan", dict(pos=(0.1, math.nan, 0.0)), "NaN or inf"),
    ("limits", dict(pos=(0.1, 4.0, 0.0)), "joint_2 position 4 rad beyond"),
    ("times", dict(times=(0.5, 0.2)), "not strictly increasing"),
    ("velocity", dict(vel=(500.0, 0.0, 0.0)), "velocity 500 rad/s"),
]


def test_refused_trajectories_change_nothing(ros_context, executor):
    g = TrajGraph(ros_context, executor)
    core = core_controller()
    k = 0
    for label, bad, reason in BAD:
        names = bad.get("names", NAMES)
        pos = bad.get("pos", (0.1, 0.1, 0.0))
        times = bad.get("times", (0.5,))
        vel = bad.get("vel")
        pts = [(t, pos, vel or (), vel and (0.0,) * 3 or ()) for t in times]
        if vel:  # a middle point with the velocity, then rest
            pts = [(0.5, pos, vel, (0, 0, 0)), (1.0, pos, (0, 0, 0), (0, 0, 0))]
        msg = traj_msg(pts, names=names)
        g.pub_traj.publish(msg)
        ev = g.wait_event(digest_of(msg), "refused")
        assert reason in ev["detail"], (label, ev["detail"])
        assert reference_of(g.tick(k)) == core.reference_at(k * 1e-3), label
        k += 1
    assert g.events()[-1]["refused_count"] == str(len(BAD))
    assert g.ctrl.law.source.builtin


def test_default_limits_refuse_a_move_too_fast_at_activation(ros_context, executor):
    """Within limits at its points, too fast from the current reference: refused when it
    would take effect, the cosine goes on."""
    g = Graph(ros_context, executor, stale_timeout=0.0)
    g.pub_traj = g.node.create_publisher(JointTrajectory, TOPIC, 10)
    spin_until(g.ex, lambda: g.pub_traj.get_subscription_count() >= 1, what="matched")
    core = FTCController(params_from_values({}))
    msg = traj_msg([(0.004, (0.02, 0.01, -0.01), (0, 0, 0), (0, 0, 0))])
    g.pub_traj.publish(msg)
    wait_event(g, digest_of(msg), "accepted")
    g.measure(0, y_at(0))
    g.estimate(0, y_at(0), *EST)
    assert reference_of(g.ref_for(0)) == core.reference_at(0.0)
    ev = wait_event(g, digest_of(msg), "refused")
    assert (
        "from the current reference to point 0: joint_1 interpolated to |velocity|"
        in (ev["detail"])
    )


def test_flood_of_replacements(ros_context, executor):
    """200 trajectories between two ticks: the last one received takes effect, the others are
    reported superseded (or dropped by the depth-10 queue), every tick is answered."""
    g = TrajGraph(ros_context, executor)
    g.tick(0)
    msgs = [traj_msg([(0.01, (0.0001 * i, 0.0, 0.0), (0, 0, 0), (0, 0, 0))]) for i in range(200)]
    for m in msgs:
        g.pub_traj.publish(m)
    last = digest_of(msgs[-1])
    g.wait_event(last, "accepted")
    for k in range(1, 15):
        g.tick(k)
    assert g.wait_event(last, "active")["tick_ns"] == str(TICK_NS)
    assert reference_of(g.ref_for(14))[0] == (0.0199, 0.0, 0.0)
    ev = g.events()
    accepted = [e for e in ev if e["event"] == "accepted"]
    superseded = [e for e in ev if e["event"] == "superseded"]
    assert len(superseded) == len(accepted) - 1 >= 1
    assert [e["digest"] for e in ev if e["event"] == "active"] == [last]
