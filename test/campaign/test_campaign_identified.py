"""Campaign sets whose model-error plants are a few arms, each identified on its own
fault-free operation before the runs (``model_error_arms``, ``identify``)."""

from __future__ import annotations

import pytest

from ftc_campaign import methods, runner, sets

BASE = {
    "name": "ident",
    "seed": 3,
    "duration": 2.0,
    "calibration_runs": 1,
    "sensors": {"enc": {"class": "quantized", "counts_per_rev": 262144}},
    "trajectories": {"p": {"amplitude": [0.6, 0.4, 0.3], "frequency": [0.1, 0.2, 0.3]}},
    "groups": [
        {
            "name": "g",
            "mode": "random",
            "samples": 6,
            "fault_class": ["constant"],
            "joints": [[2]],
            "magnitude": [6.0],
            "onset": [1.2],
            "model_error": ["typical"],
        }
    ],
}
TINY = {"runs": 1, "hold_out": 1, "duration": 1.5, "hidden": 5, "step_speed": 0.01}


def test_the_runs_of_a_preset_are_on_its_few_arms():
    free = sets.parse(BASE)
    two = sets.parse(dict(BASE, model_error_arms=2))
    assert len({r.model_error_seed for r in free.runs}) == 6
    seeds = {r.model_error_seed for r in two.runs + two.calibration if r.model_error != "ideal"}
    assert len(seeds) == 2 and seeds == {a[2] for a in runner.arms_to_identify(two)}
    assert [r.noise_seed for r in two.runs] == [r.noise_seed for r in free.runs]


@pytest.mark.parametrize(
    "extra, field",
    [
        ({"identify": TINY}, "identify: needs model_error_arms"),
        ({"model_error_arms": 0}, "model_error_arms: must be >= 1"),
        ({"model_error_arms": 2, "identify": {"gain": 1}}, "identify.gain: unknown field"),
        ({"model_error_arms": 2, "identify": {"frequency": [0.4, 0.1]}}, "identify.frequency"),
        ({"model_error_arms": 2, "identify": {"runs": 0}}, "identify.runs: must be >= 1"),
        ({"model_error_arms": 2, "identify": {"amplitude": 0.05}}, "identify.amplitude"),
    ],
)
def test_bad_identification_fields_are_refused_with_the_field_named(extra, field):
    with pytest.raises(sets.SetError) as err:
        sets.parse(dict(BASE, **extra), "bad.yaml")
    assert str(err.value).startswith("bad.yaml") and field in str(err.value)


def test_each_arm_is_identified_once_and_its_design_is_the_robust_method_s(tmp_path, monkeypatch):
    sset = sets.parse(dict(BASE, model_error_arms=1, identify=TINY))
    sset.runs = sset.runs[:2]
    names = ("robust", "momentum_tuned")
    _, rows, _ = runner.run_campaign(sset, tmp_path, serial=True, quiet=True, names=names)
    (arm,) = runner.arms_to_identify(sset)
    design = runner.design_file(tmp_path, *arm)
    assert design.is_file() and design.with_suffix(".npz").is_file()
    log = design.with_suffix(".log").read_text()
    assert f"--model-error-seed {arm[2]}" in log and "--hidden 5" in log
    assert {r["robust_design"] for r in rows} == {design.name}
    spec = runner.with_designs(sset.runs, {arm: str(design)})[0]
    assert methods.robust_overrides(spec)["weights_file"] == str(design.with_suffix(".npz"))
    # a rerun (another output's rows gone, the designs kept) identifies nothing anew

    def refuse(*a, **k):
        raise AssertionError("identified again")

    monkeypatch.setattr(runner, "identify_one", refuse)
    (tmp_path / "runs.csv").unlink()
    _, again, _ = runner.run_campaign(sset, tmp_path, serial=True, quiet=True, names=names)
    assert len(again) == 2
