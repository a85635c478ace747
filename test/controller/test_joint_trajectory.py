"""The trajectory core: interpolation as the JTC's, the checks, the reference source, files."""

import math

import numpy as np
import pytest

from ftc_controller import families
from ftc_controller import joint_trajectory as jt
from ftc_controller.law import FTCController, params_from_values

NAMES = ("joint_1", "joint_2", "joint_3")
LIM = params_from_values({}).limits
S = 1_000_000_000  # ns per s


def sample_at(tr, t, start=0.0, t_e=0.0, c=((0.0,) * 3,) * 3):
    times, P, V, A, mode = tr.arrays()
    n = len(tr.names)
    q, qd, qdd = np.empty(n), np.empty(n), np.empty(n)
    cp, cv, ca = (np.asarray(x, dtype=float) for x in c)
    jt.sample(t, t_e, start, times, P, V, A, mode, cp, cv, ca, q, qd, qdd)
    return q, qd, qdd


def test_linear_with_positions_only():
    tr = jt.from_points(NAMES, [S, 3 * S], [[0.2, 0.0, 0.0], [0.6, -0.4, 0.2]])
    assert tr.mode == jt.LINEAR
    q, qd, qdd = sample_at(tr, 2.0)
    assert q == pytest.approx([0.4, -0.2, 0.1]) and qd == pytest.approx([0.2, -0.2, 0.1])
    assert (qdd == 0).all()
    # Before point 0: from the state at t_e (here 0 at t = 0) to point 0, linearly.
    q, qd, _ = sample_at(tr, 0.5)
    assert q == pytest.approx([0.1, 0, 0]) and qd == pytest.approx([0.2, 0, 0])
    # After the last point: held at rest.
    q, qd, qdd = sample_at(tr, 10.0)
    assert q.tolist() == [0.6, -0.4, 0.2] and not qd.any() and not qdd.any()


def test_cubic_hits_positions_and_velocities():
    tr = jt.from_points(NAMES, [S, 2 * S], [[0.1] * 3, [0.3] * 3], [[0.2] * 3, [0.0] * 3])
    assert tr.mode == jt.CUBIC
    for t, p, v in ((1.0, 0.1, 0.2), (2.0 - 1e-12, 0.3, 0.0)):
        q, qd, _ = sample_at(tr, t)
        assert q == pytest.approx([p] * 3, abs=1e-9) and qd == pytest.approx([v] * 3, abs=1e-9)


def test_quintic_is_minimum_jerk_from_rest():
    tr = jt.move_to(NAMES, [0.5, -0.5, 0.25], 2.0)
    assert tr.mode == jt.QUINTIC
    q, qd, qdd = sample_at(tr, 1.0)  # midpoint of a min-jerk move: half way, peak 15/8 d/T
    assert q == pytest.approx([0.25, -0.25, 0.125])
    assert qd == pytest.approx([15 / 8 * 0.5 / 2, -15 / 8 * 0.5 / 2, 15 / 8 * 0.25 / 2])
    assert qdd == pytest.approx([0, 0, 0], abs=1e-12)
    # the segment from the current state (t_e = 0.5, moving) is C2 at t_e
    c = ((0.1, 0.0, 0.0), (0.3, 0.0, 0.0), (0.5, 0.0, 0.0))
    q, qd, qdd = sample_at(tr, 0.5, start=0.5, t_e=0.5, c=c)
    assert q.tolist() == [0.1, 0, 0] and qd.tolist() == [0.3, 0, 0] and qdd.tolist() == [0.5, 0, 0]


def test_dimension_generic():
    names = ("a", "b", "c", "d", "e")
    lim = jt.Limits((-1,) * 5, (1,) * 5, (5,) * 5, (50,) * 5)
    tr = jt.check(jt.move_to(names, [0.1, 0.2, 0.3, 0.4, 0.5], 1.0), names, lim)
    q, _, _ = sample_at(tr, 1.0)
    assert q.tolist() == [0.1, 0.2, 0.3, 0.4, 0.5]


def test_names_matched_in_any_order():
    tr = jt.from_points(("joint_3", "joint_1", "joint_2"), [S], [[0.3, 0.1, 0.2]])
    assert jt.check(tr, NAMES, LIM).positions.tolist() == [[0.1, 0.2, 0.3]]


REFUSALS = [
    (("joint_1", "joint_2", "elbow"), [S], [[0, 0, 0]], None, None, "unknown joint names"),
    (("joint_1", "joint_2"), [S], [[0, 0]], None, None, "joint names missing"),
    (("joint_1", "joint_1", "joint_2", "joint_3"), [S], [[0] * 4], None, None, "given twice"),
    (NAMES, [S], [[0, math.nan, 0]], None, None, "NaN or inf"),
    (NAMES, [S], [[0, 0, 0]], [[math.inf, 0, 0]], None, "NaN or inf"),
    (NAMES, [2 * S, S], [[0] * 3, [0.1] * 3], None, None, "not strictly increasing"),
    (NAMES, [S, S], [[0] * 3, [0.1] * 3], None, None, "not strictly increasing"),
    (NAMES, [-S], [[0] * 3], None, None, "before the start"),
    (NAMES, [S], [[0, 3.5, 0]], None, None, "joint_2 position 3.5 rad beyond"),
    (NAMES, [S, 2 * S], [[0] * 3, [0.1] * 3], [[4, 0, 0], [0] * 3], None, "velocity 4 rad/s"),
    (NAMES, [S], [[0] * 3], [[0] * 3], [[0, 0, 20]], "acceleration 20"),
    (NAMES, [S], [[0] * 3], [[0.5, 0, 0]], None, "must end at rest"),
    # points within limits, interpolation not: 0.5 rad in 0.1 s linearly is 5 rad/s
    (NAMES, [S, S + S // 10], [[0] * 3, [0.5, 0, 0]], None, None, "|velocity| 5 rad/s"),
    # a cubic overshooting the position limit between two points inside it
    (
        NAMES,
        [S, 2 * S],
        [[3.0, 0, 0], [3.1, 0, 0]],
        [[3.0, 0, 0], [0] * 3],
        None,
        "beyond its limits [-3.142, 3.142]",
    ),
    (NAMES, [S], [[0] * 3], None, [[0] * 3], "accelerations without velocities"),
    (NAMES, [S, 2 * S], [[0] * 3, [0] * 3], [[0] * 3, []], None, "some points but not all"),
    (NAMES, [S], [[0, 0]], None, None, "2 positions for 3 joints"),
]


@pytest.mark.parametrize("names,times,pos,vel,acc,reason", REFUSALS)
def test_each_refusal_says_why(names, times, pos, vel, acc, reason):
    with pytest.raises(jt.Refused, match=None) as err:
        jt.check(jt.from_points(names, times, pos, vel, acc), NAMES, LIM)
    assert reason in str(err.value) and "\n" not in str(err.value)


def test_too_many_points_refused():
    with pytest.raises(jt.Refused, match="more than"):
        jt.from_points(NAMES, list(range(1, jt.MAX_POINTS + 2)), [[0] * 3] * (jt.MAX_POINTS + 1))


def source():
    return FTCController(params_from_values({})).source


def test_source_replaces_from_start_and_keeps_the_old_before():
    s = source()
    cos = [s.sample(k * 1e-3) for k in range(1000)]  # built-in until then
    tr = jt.check(jt.move_to(NAMES, [0.2, 0.1, 0.0], 1.0), NAMES, LIM)
    s.submit(tr, "d1", 1.5)
    before = s.sample(1.4)
    ref_c = FTCController(params_from_values({})).reference_at(1.4)
    assert before == ref_c and cos[0] == FTCController().reference_at(0.0)
    at = s.sample(1.5)
    assert at == FTCController().reference_at(1.5)  # takes effect from the current reference
    assert s.events[-1][:3] == ("active", "d1", 1.5)
    assert s.sample(2.5)[0] == (0.2, 0.1, 0.0) and s.events[-1][0] == "done"


def test_source_stop_holds_the_current_position():
    s = source()
    s.sample(0.0)
    s.submit(None, "stop", None)
    ref = s.sample(0.7)
    assert ref[0] == FTCController().reference_at(0.7)[0] and ref[1] == (0.0,) * 3
    assert s.sample(5.0) == ref


def test_source_refuses_at_activation():
    s = source()
    tr = jt.check(jt.move_to(NAMES, [0.2, 0.1, 0.0], 1.0), NAMES, LIM)
    s.submit(tr, "late", 0.5)  # ends at 1.5 s, takes effect at 2.0 s
    before = FTCController().reference_at(2.0)
    assert s.sample(2.0) == before and s.events[-1][:2] == ("refused", "late")
    assert "before it could take effect" in s.events[-1][3]
    # from the current reference to point 0 too fast: 3 rad in 0.05 s
    s2 = source()
    s2.submit(jt.check(jt.move_to(NAMES, [3.0, 0, 0], 0.05), NAMES, LIM), "fast", None)
    s2.sample(0.0)
    assert (
        s2.events[-1][:2] == ("refused", "fast")
        and "from the current reference" in (s2.events[-1][3])
    )
    assert s2.active is None


def test_flood_of_replacements_keeps_the_last():
    s = source()
    for i in range(500):
        s.submit(jt.check(jt.move_to(NAMES, [0.001 * i, 0, 0], 1.0), NAMES, LIM), f"d{i}", None)
    s.sample(0.0)
    kinds = [e[0] for e in s.events]
    assert kinds.count("superseded") == 499 and kinds[-1] == "active"
    assert s.active.digest == "d499" and s.sample(1.0)[0] == (0.499, 0.0, 0.0)


def test_files_yaml_and_csv(tmp_path):
    y = tmp_path / "t.yaml"
    y.write_text(
        "joint_names: [joint_2, joint_1, joint_3]\nstart: 1.5\npoints:\n"
        "  - {time_from_start: 1.0, positions: [0.2, 0.1, 0.3]}\n"
        "  - {time_from_start: 2.5, positions: [0.0, 0.0, 0.0]}\n"
    )
    tr, start = jt.load_file(y)
    assert start == 1.5 and jt.check(tr, NAMES, LIM).positions[0].tolist() == [0.1, 0.2, 0.3]
    c = tmp_path / "t.csv"
    c.write_text(
        "time_from_start,joint_1,joint_2,joint_3,joint_1.velocity,joint_2.velocity,"
        "joint_3.velocity\n1.0,0.1,0.2,0.3,0.1,0,0\n2.0,0,0,0,0,0,0\n"
    )
    tr, start = jt.load_file(c)
    assert start is None and tr.mode == jt.CUBIC and tr.times.tolist() == [1.0, 2.0]
    back, _ = jt.from_mapping(jt.to_mapping(tr))
    assert back.positions.tolist() == tr.positions.tolist()


@pytest.mark.parametrize(
    "spec",
    [
        {"family": "point_to_point", "seed": 4, "moves": 3},
        {"family": "pick_and_place", "cycles": 1},
        {"family": "spline", "seed": 2, "knots": 4},
    ],
)
def test_families_start_and_end_at_q0_within_limits(spec):
    q0 = (0.1, -0.2, 0.3)
    tr = families.generate(spec, q0, NAMES, LIM)
    assert tr.positions[-1] == pytest.approx(q0)
    again = families.generate(spec, q0, NAMES, LIM)
    assert (again.positions == tr.positions).all()  # seeded: the same every time


def test_family_errors():
    with pytest.raises(jt.Refused, match="one of cosine"):
        families.generate({"family": "zigzag"}, (0,) * 3, NAMES, LIM)
    with pytest.raises(jt.Refused, match="unknown keys"):
        families.generate({"family": "spline", "speed": 3}, (0,) * 3, NAMES, LIM)
    with pytest.raises(jt.Refused, match="velocity"):  # 0.6 rad spans in 0.1 s
        families.generate(
            {"family": "point_to_point", "move_time": 0.1, "seed": 1}, (0,) * 3, NAMES, LIM
        )


def test_controller_parameters_take_a_trajectory():
    c = FTCController(params_from_values({"trajectory": "{family: spline, seed: 1}"}))
    assert not c.source.builtin and c.reference_at(0.0)[0] == (0.0, 0.0, 0.0)
    c = FTCController(params_from_values({"trajectory": "{family: cosine, amplitude: 0.1}"}))
    assert c.source.builtin and c.trajectory.params.amplitude == (0.1, 0.1, 0.1)
    with pytest.raises(ValueError, match="trajectory: .*unknown keys"):
        FTCController(params_from_values({"trajectory": "{family: spline, bad: 1}"}))
