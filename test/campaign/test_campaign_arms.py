"""The campaign on any arm: the robot axis of a scenario set, runs of the UR5 scored by every
method, joints checked against each arm's n, and the summary keyed per arm."""

import math

import numpy as np
import pytest

from ftc_campaign import methods, momentum, report, runner, sets

PAPER_COSINE = {"amplitude": [0.6, 0.4, 0.3], "frequency": [0.1, 0.2, 0.3]}


def doc(robot, trajectories=None, **group):
    """A set of one group on ``robot``; by default a 3-joint cosine (if the preset is among
    the set's arms: a cosine that serves no arm of the set is refused) and each arm's own
    scenario reference."""
    own = {"own": {"from_scenario": True}}
    if trajectories is None and "puma560_3dof" in (robot if isinstance(robot, list) else [robot]):
        trajectories = {"paper": PAPER_COSINE, **own}
    g = {"name": "g", "fault_class": ["constant"], "joints": [[2]], "magnitude": [5.0]}
    g.update(onset=[8.0], **group)
    return {
        "name": "t",
        "seed": 1,
        "duration": 9.0,
        "robot": robot,
        "sensors": {
            "ideal": {"class": "noise_free"},
            "enc": {"class": "quantized", "resolution_rad": 2.4e-5},
        },
        "trajectories": trajectories or own,
        "groups": [g],
    }


def test_a_robot_axis_expands_into_runs_of_each_arm_sized_by_its_joints():
    s = sets.parse(doc(["puma560_3dof", "ur5"], sensor=["ideal", "enc"]))
    assert s.robots == ("puma560_3dof", "ur5")
    assert sorted(r.robot for r in s.runs) == ["puma560_3dof"] * 2 + ["ur5"] * 2
    n = {"puma560_3dof": 3, "ur5": 6}
    for r in s.runs:
        # each arm on the file's first trajectory that serves it: the 3-joint cosine on
        # the preset, the UR5 scenario's own reference on the UR5
        assert r.trajectory == ("paper" if r.robot == "puma560_3dof" else "own")
        assert len(r.amplitude) == len(r.traj_frequency) == n[r.robot]
        ov = methods.overrides_for(r)
        f = ov["fault_injector"]
        assert len(f["fault.magnitude"]) == len(f["fault.frequency"]) == n[r.robot]
        assert f["fault.magnitude"][1] == 5.0 and sum(f["fault.magnitude"]) == 5.0
        assert len(methods.robust_overrides(r)["sensor_resolution"]) == n[r.robot]
        assert len(methods.scenario(r, ov).controller["kp"]) == n[r.robot]
    ur5 = next(r for r in s.runs if r.robot == "ur5")
    assert ur5.amplitude == (0.4, 0.3, 0.3, 0.3, 0.4, 0.4)  # ur5_scenario.yaml
    # calibration per arm and sensor; the preset's keep their ids (and seeds)
    ids = [c.run_id for c in s.calibration]
    assert "calibration-ideal-000" in ids and "calibration-ur5-enc-001" in ids
    assert {(c.robot, c.sensor) for c in s.calibration} == {
        (rb, sn) for rb in n for sn in ("ideal", "enc")
    }
    # the preset's runs as in a set of it alone, but for the ids and seeds of the grid
    alone = sets.parse(doc("puma560_3dof", sensor=["ideal", "enc"]))

    def same(r):
        return {k: v for k, v in r.as_dict().items() if k not in ("run_id", "noise_seed")}

    assert [same(r) for r in alone.runs] == [same(r) for r in s.runs if r.robot != "ur5"]
    mine = [c for c in s.calibration if c.robot == "puma560_3dof"]
    assert repr(alone.calibration) == repr(mine)  # (repr: the onset of none is NaN)
    # the paper's fault stays on joints 2 and 3 of every arm
    p = sets.parse(doc(["ur5", "panda"], fault_class=["paper"], joints=[[1, 2, 3]]))
    assert {(r.robot, r.joints) for r in p.runs} == {("ur5", (2, 3)), ("panda", (2, 3))}
    # a reference family is generated per arm
    fam = {"p2p": {"family": "point_to_point", "seed": 3, "moves": 3, "move_time": 2.0}}
    f = sets.parse(doc(["puma560_3dof", "panda"], fam))
    assert {len(r.amplitude) for r in f.runs} == {3, 7}
    assert len({r.trajectory_spec for r in f.runs}) == 1 and f.runs[0].trajectory_spec


def test_a_cosine_of_another_joint_count_is_refused_for_an_arm():
    with pytest.raises(sets.SetError, match=r"groups\[0\].trajectory: 'paper' .*robot ur5"):
        sets.parse(doc(["puma560_3dof", "ur5"], trajectory=["paper"]))
    group_robot = doc("puma560_3dof", {"paper": PAPER_COSINE})
    group_robot["groups"][0]["robot"] = ["ur5"]
    with pytest.raises(sets.SetError, match="none serves robot ur5"):
        sets.parse(group_robot)
    group_robot["groups"][0]["robot"] = ["puma560_3dof", "kuka"]
    with pytest.raises(
        sets.SetError, match=r"groups\[0\].robot\[1\]: robot 'kuka' has no shipped scenario"
    ):
        sets.parse(group_robot)


def test_a_fault_on_joint_seven_is_refused_for_the_ur5_and_taken_for_the_panda():
    with pytest.raises(sets.SetError) as err:
        sets.parse(doc(["panda", "ur5"], joints=[[7]]), "arms.yaml")
    msg = str(err.value)
    assert msg.startswith("arms.yaml: groups[0].joints[0]: joint 7 is beyond robot ur5's 6")
    with pytest.raises(sets.SetError, match=r"groups\[0\].joints\[0\]\[0\]: must be <= 6"):
        sets.parse(doc("ur5", joints=[[7]]))
    s = sets.parse(doc("panda", joints=[[7], [2, 7]]))
    assert [r.joints for r in s.runs] == [(7,), (2, 7)]
    assert methods.overrides_for(s.runs[1])["fault_injector"]["fault.magnitude"] == [
        0.0, 5.0, 0.0, 0.0, 0.0, 0.0, 5.0
    ]  # fmt: skip


def test_a_ur5_run_is_scored_by_each_method():
    s = sets.parse(doc("ur5", fault_class=["torque_bias"], magnitude=[10.0], duration=[9.4]))
    spec = s.runs[0]
    names = ("paper_implicit", "paper_explicit", "momentum")
    row = methods.run_one(spec, [3.0] * 6, methods=names, width=7)
    assert row["robot"] == "ur5" and not row["diverged"]
    for m in names:
        assert isinstance(row[f"{m}_detected"], bool)
        assert math.isfinite(row[f"{m}_threshold_j6"]) and math.isnan(row[f"{m}_threshold_j7"])
    # 10 N*m on actuator 2: the momentum residual of the UR5's model flags it alone
    assert row["momentum_detected"] and row["momentum_flagged"] == "2"
    assert 0.0 < row["momentum_flag_delay_s"] < 0.5
    assert len(row["momentum_calibration_peak"].split()) == 6
    why = methods.robust_weights_missing("ur5")
    if why:  # no packaged weights for the UR5: the campaign refuses robust, naming the fix
        assert "python -m ftc_analysis.fit_diagnosis --robot ur5" in why
        with pytest.raises(ValueError, match="nn_weights_ur5.npz"):
            runner.check_methods(s, ("robust",))
    else:
        r = methods.run_one(spec, None, methods=("robust",))
        assert r["robust_detected"] and "2" in r["robust_flagged_actuators"].split()
        assert math.isnan(r.get("robust_threshold_j7", math.nan))


def test_the_momentum_residual_of_the_ur5_recovers_a_torque_bias():
    """With the UR5's model, the exact velocity and no modelling error, the residual is the
    bias on its actuator (a first-order lag of 1/K_I = 20 ms)."""
    from arm_model import dynamics as dyn
    from ftc_analysis import headless

    ov = {
        "puma_sim": {"duration": 1.6, "uncertainty_scale": 0.0},
        "fault_injector": {
            "arm_on_start": True,
            "fault.shape": "torque_bias",
            "fault.joints": [2, 5],
            "fault.magnitude": [0.0, 8.0, 0.0, 0.0, -2.0, 0.0],
            "fault.onset": 1.0,
        },
    }
    s = headless.run(headless.Scenario.load(headless.scenario_for("ur5"), ov))
    r = momentum.residual(s.q, s.qd, s.tau, 1e-3, model=dyn.load("ur5"))
    assert r.shape == (len(s.t), 6)
    assert np.abs(r[(s.t > 0.1) & (s.t < 1.0)]).max() < 0.05
    assert r[s.t > 1.4].mean(axis=0) == pytest.approx([0, 8.0, 0, 0, -2.0, 0], abs=0.05)


def test_the_summary_is_keyed_per_robot(tmp_path):
    sset = sets.load("arms_tiny")
    assert sset.robots == ("puma560_3dof", "ur5") and len(sset.runs) == 3
    names = ("paper_implicit", "momentum")
    cal, rows, thr = runner.run_campaign(sset, tmp_path, serial=True, quiet=True, names=names)
    assert {r["robot"] for r in rows} == {"puma560_3dof", "ur5"}
    assert set(thr) == {"ideal", "ur5/ideal"} and len(thr["ur5/ideal"]) == 6
    # one header for both arms: per-joint columns up to the UR5's 6, empty on the PUMA's
    puma = next(r for r in rows if r["robot"] == "puma560_3dof")
    assert puma["momentum_threshold_j6"] == "nan" and puma["momentum_threshold_j3"] != "nan"
    summary = report.write(rows, tmp_path, sset.name, thresholds=thr)
    per = summary["robots"]
    assert list(per) == ["puma560_3dof", "ur5"] and set(per["ur5"]) == set(names)
    assert per["ur5"]["momentum"]["all"]["runs"] == 2
    assert per["ur5"]["momentum"]["all"]["fault_free_runs"] == 1
    assert per["puma560_3dof"]["paper_implicit"]["all"]["runs"] == 1
    assert list(per["ur5"]["momentum"]["all"]["confusion"]) == ["none", *"123456"]
    assert list(per["puma560_3dof"]["momentum"]["all"]["confusion"]) == ["none", "1", "2", "3"]
    assert summary["methods"]["momentum"]["all"]["runs"] == 3
    md = (tmp_path / "report.md").read_text()
    assert "| ur5 | momentum | all | 2 | 1 |" in md
    assert "| puma560_3dof | constant |" in md
    # a set of the preset alone: no per-arm key, as before the robot column existed
    alone = [{k: v for k, v in r.items() if k != "robot"} for r in rows if r is puma]
    assert "robots" not in report.summarize(alone, "x")
    assert "robots" not in report.summarize([puma], "x")


def test_the_arms_set_covers_every_arm_fault_class_and_sensor_class():
    s = sets.load("arms")
    assert s.robots == ("puma560_3dof", "puma560", "panda", "ur5")
    for rb in s.robots:
        mine = [r for r in s.runs if r.robot == rb]
        assert {r.fault_class for r in mine} == set(sets.FAULT_CLASSES), rb
        assert {r.sensor_class for r in mine} == set(sets.SENSOR_CLASSES), rb
        assert {c.sensor for c in s.calibration if c.robot == rb} == set(s.sensors)
    assert len(s.runs) + len(s.calibration) <= 60  # a few minutes on two cores
    # every fault is one its arm's injector takes (sized per arm)
    runner.check_methods(s, ("paper_implicit", "paper_explicit", "momentum"))
    bad = sets.parse(doc("panda", fault_class=["torque_bias"], magnitude=[20.0]))
    with pytest.raises(ValueError, match=r"run g-00000 \(robot panda, torque_bias"):
        runner.check_methods(bad, ("momentum",))
