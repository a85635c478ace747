"""The headless run following a trajectory from the scenario: the compiled loop is the
per-tick loop over the cores' classes, bit for bit, and the reference is the trajectory's."""

import numpy as np
import pytest

from ftc_analysis import headless
from ftc_controller import families
from ftc_controller import joint_trajectory as jt
from ftc_controller.law import ControllerParams

NAMES = ("joint_1", "joint_2", "joint_3")
P2P = "{family: point_to_point, seed: 2, moves: 2, move_time: 0.6, rest: 0.2}"
SERIES = ("q", "qd", "y", "x2_hat", "delta_hat", "fault_hat", "tau", "q_ref", "qd_ref", "qdd_ref")


def scenario(**controller):
    ov = {"ftc_controller": controller, "fault_injector": {"arm_on_start": False}}
    return headless.Scenario.load(None, ov)


def test_compiled_loop_follows_a_family_as_the_per_tick_loop():
    a = headless.run(scenario(trajectory=P2P), duration=1.0)
    b = headless.run(scenario(trajectory=P2P), duration=1.0, compiled=False)
    for name in SERIES:
        assert (getattr(a, name) == getattr(b, name)).all(), name
    spec = {"family": "point_to_point", "seed": 2, "moves": 2, "move_time": 0.6, "rest": 0.2}
    tr = families.generate(spec, (0.0,) * 3, NAMES, ControllerParams().limits)
    k = int(round(0.7 / 1e-3))  # resting after the first move
    assert a.q_ref[k].tolist() == tr.positions[0].tolist() and not a.qd_ref[k].any()
    assert np.abs(a.q_ref - a.q).max() < 0.01  # tracked (rad)


def test_trajectory_file_of_the_scenario(tmp_path):
    f = tmp_path / "t.yaml"
    tr = jt.move_to(NAMES, (0.1, -0.1, 0.05), 0.5)
    import yaml

    f.write_text(yaml.safe_dump(jt.to_mapping(tr, start=0.2)))
    s = headless.run(scenario(trajectory_file=str(f)), duration=1.0)
    k0, k1 = 200, 700
    base = headless.run(scenario(), duration=1.0)
    assert (s.q_ref[:k0] == base.q_ref[:k0]).all()  # the cosine until the start
    assert s.q_ref[k1].tolist() == [0.1, -0.1, 0.05] and (s.q_ref[k1:] == s.q_ref[k1]).all()


def test_a_bad_trajectory_parameter_is_refused_by_name():
    with pytest.raises(ValueError, match="trajectory: .*beyond"):
        bad = "{points: [{time_from_start: 1, positions: [9, 0, 0]}]}"
        headless.build(scenario(trajectory=bad))
    with pytest.raises(ValueError, match="trajectory_file: "):
        headless.build(scenario(trajectory_file="/nonexistent/t.yaml"))
