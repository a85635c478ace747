"""Campaign sets over more than one plant: the ``plants`` field (the built-in plant and
MuJoCo with its terms), every run on each with the same draws, scored and reported per plant."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ftc_campaign import methods, report, sets

MJ = {"plant": "mujoco", "damping": 0.5, "frictionloss": [0.1, 0.2, 0.3], "joint_limits": True}
BASE = {
    "name": "t",
    "seed": 1,
    "duration": 2.0,
    "calibration_runs": 1,
    "sensors": {"ideal": {"class": "noise_free"}},
    "trajectories": {"p": {"amplitude": [0.6, 0.4, 0.3], "frequency": [0.1, 0.2, 0.3]}},
    "groups": [
        {
            "name": "g",
            "mode": "random",
            "samples": 3,
            "fault_class": ["constant"],
            "joints": [[2]],
            "magnitude": {"uniform": [2.0, 8.0]},
            "onset": [1.0],
        }
    ],
}


def with_plants(plants, **group):
    d = dict(BASE, plants=plants)
    d["groups"] = [dict(BASE["groups"][0], **group)]
    return d


def test_every_run_is_on_each_plant_with_the_same_draws_and_its_terms_per_joint():
    one = sets.parse(BASE)
    two = sets.parse(with_plants({"builtin": {}, "mj": MJ}))
    assert one.plants == ("builtin",) and two.plants == ("builtin", "mj")
    assert [r.run_id for r in two.runs] == [
        "g-00000", "g-00000@mj", "g-00001", "g-00001@mj", "g-00002", "g-00002@mj",
    ]  # fmt: skip
    built, mj = two.runs[0::2], two.runs[1::2]
    assert built == one.runs  # the first plant's runs are the set's without plants
    for a, b in zip(built, mj, strict=True):
        assert dataclasses.replace(b, run_id=a.run_id, plant="builtin", plant_overrides=()) == a
    assert dict(mj[0].plant_overrides) == {
        "plant": "mujoco",
        "mujoco_damping": (0.5, 0.5, 0.5),
        "mujoco_frictionloss": (0.1, 0.2, 0.3),
        "mujoco_joint_limits": True,
    }
    assert [c.run_id for c in two.calibration] == [
        "calibration-ideal-000",
        "calibration-ideal-000@mj",
    ]
    keys = {
        methods.threshold_key(c.robot, c.sensor, c.model_error, c.plant) for c in two.calibration
    }
    assert keys == {"ideal", "ideal:mj"}
    assert methods.overrides_for(mj[0])["puma_sim"]["mujoco_frictionloss"] == (0.1, 0.2, 0.3)
    assert "plant" not in methods.overrides_for(built[0])["puma_sim"]


@pytest.mark.parametrize(
    "plants, group, field",
    [
        ([], {}, "plants: must be a non-empty mapping"),
        ({"x": {"plant": "ode"}}, {}, "plants.x.plant: must be one of builtin, mujoco"),
        ({"x": {"damping": 1.0}}, {}, "plants.x.damping: a MuJoCo term"),
        ({"x": {"plant": "mujoco", "damping": [1.0, 2.0]}}, {}, "plants.x.damping: 2 numbers"),
        ({"x": {"plant": "mujoco", "damping": [-1.0]}}, {}, "plants.x.damping[0]: must be >= 0"),
        ({"x": {"plant": "mujoco", "joint_limits": 1}}, {}, "plants.x.joint_limits"),
        ({"x": {"plant": "mujoco", "gear": 2}}, {}, "plants.x.gear: unknown field"),
        ({"x": {"plant": "mujoco"}}, {"model_error": ["typical"]}, "model_error: typical"),
    ],
)
def test_bad_plants_are_refused_with_the_field_named(plants, group, field):
    with pytest.raises(sets.SetError) as err:
        sets.parse(with_plants(plants, **group), "bad.yaml")
    assert str(err.value).startswith("bad.yaml") and field in str(err.value)


def test_a_run_is_scored_on_each_plant_and_reported_per_plant():
    """The same draw on the built-in plant and on MuJoCo: with no MuJoCo term the two plants
    agree (the plants' agreement of test_mujoco_plant), with friction and damping the arm
    moves otherwise; the summary has a key per plant, the report a table."""
    bare = sets.parse(with_plants({"builtin": {}, "bare": {"plant": "mujoco"}, "mj": MJ}))
    rows = [methods.run_one(r, methods=("paper_implicit", "robust")) for r in bare.runs[:3]]
    assert [r["plant"] for r in rows] == ["builtin", "bare", "mj"]
    assert "plant_overrides" not in rows[0]
    track = [r["tracking_rms_ftc_rad"] for r in rows]
    # rad; the bare engine's part: the AKB closed form's gravity beside the URDF's
    assert abs(track[1] - track[0]) < 1e-8
    assert abs(track[2] - track[0]) > 100 * abs(track[1] - track[0])
    for r in rows:  # a 2 to 8 rad/s² constant fault on joint 2 is flagged on each plant
        assert r["robust_detected"] and np.isfinite(r["robust_flag_delay_s"])
    summary = report.summarize(rows, "t")
    assert list(summary["plants"]) == ["bare", "builtin", "mj"]
    assert summary["plants"]["mj"]["robust"]["all"]["faulty_runs"] == 1
    assert "| mj | robust | all |" in report.markdown(summary, [], "t")
    assert "plants" not in report.summarize(rows[:1], "t")


def test_a_plant_s_design_is_the_robust_method_s_on_its_runs(tmp_path):
    """A ``plants`` entry's ``design`` (fit_diagnosis on that plant): its weights and bounds
    are the robust method's on that plant's runs alone; a file that is no design is refused."""
    from ftc_analysis.fit_diagnosis import read_design

    s = sets.load("plants")
    built, mj = s.runs[0], s.runs[1]
    assert built.robust_design == "" and mj.robust_design.endswith("_mujoco_plants.yaml")
    design = read_design(mj.robust_design)
    got = methods.robust_overrides(mj)
    assert got["weights_file"] == design["weights_file"]
    assert got["diag_model_bound"] == design["diag_model_bound"]
    assert "weights_file" not in methods.robust_overrides(built)
    bad = tmp_path / "d.yaml"
    bad.write_text("hidden: 3\n")
    with pytest.raises(sets.SetError, match="plants.mj.design: .*d.yaml: not a design file"):
        sets.parse(with_plants({"builtin": {}, "mj": dict(MJ, design=str(bad))}), "bad.yaml")
