"""ftc_campaign cores: scenario-set validation, metric functions on hand-made series with
known answers, and the momentum residual against a known torque fault."""

import math
import re
from dataclasses import asdict

import numpy as np
import pytest

from ftc_campaign import metrics, momentum, sets

BASE = {
    "name": "t",
    "seed": 1,
    "duration": 10.0,
    "sensors": {"ideal": {"class": "noise_free"}},
    "trajectories": {"p": {"amplitude": [0.6, 0.4, 0.3], "frequency": [0.1, 0.2, 0.3]}},
    "groups": [
        {
            "name": "g",
            "fault_class": ["constant"],
            "joints": [[2]],
            "magnitude": [5.0],
            "onset": [8.0],
        }
    ],
}


def with_group(**kw):
    d = {k: (dict(v) if isinstance(v, dict) else v) for k, v in BASE.items()}
    g = dict(BASE["groups"][0])
    g.update(kw)
    d["groups"] = [g]
    return d


# --- scenario sets --------------------------------------------------------------------


@pytest.mark.parametrize(
    "doc, field",
    [
        (with_group(fault_class=["bogus"]), "groups[0].fault_class[0]"),
        (with_group(joints=[[4]]), "groups[0].joints[0][0]"),
        (with_group(joints=[[2, 2]]), "groups[0].joints[0]"),
        (with_group(magnitude=["big"]), "groups[0].magnitude[0]"),
        (with_group(magnitude={"uniform": [1, 2]}), "groups[0].magnitude"),  # grid mode
        (with_group(sensor=["nope"]), "groups[0].sensor[0]"),
        (with_group(onset=[12.0]), "groups[0] (run 0).onset"),
        (with_group(profile=["incipient"], evolution_rate=[0.0]), "evolution_rate"),
        (with_group(mode="random"), "groups[0].samples"),
        (with_group(colour=["red"]), "groups[0].colour"),
        ({**BASE, "sensors": {"e": {"class": "quantized"}}}, "sensors.e"),
        ({**BASE, "sensors": {"n": {"class": "noisy"}}}, "sensors.n.noise_std"),
        ({**BASE, "trajectories": {"p": {"amplitude": [1, 2]}}}, "trajectories.p"),
        ({**BASE, "seed": -1}, "seed"),
        ({**BASE, "extra": 1}, "extra"),
        ({k: v for k, v in BASE.items() if k != "groups"}, "groups"),
    ],
)
def test_bad_scenario_sets_are_refused_with_the_field_named(doc, field):
    with pytest.raises(sets.SetError) as err:
        sets.parse(doc, "bad.yaml")
    assert field in str(err.value)
    assert str(err.value).startswith("bad.yaml")


def test_bad_yaml_file_names_the_file(tmp_path):
    p = tmp_path / "broken.yaml"
    p.write_text("name: x\ngroups: [\n")
    with pytest.raises(sets.SetError, match="broken.yaml: not valid YAML"):
        sets.load(p)


def test_grid_expansion_and_seeds_are_per_run():
    d = with_group(magnitude=[1.0, 2.0], onset=[8.0, 9.0], repeat=2)
    s = sets.parse(d)
    assert len(s.runs) == 8
    assert sorted({r.magnitude for r in s.runs}) == [1.0, 2.0]
    assert len({r.noise_seed for r in s.runs}) == 8
    # The same group gives the same runs whatever follows it in the file.
    d2 = with_group(magnitude=[1.0, 2.0], onset=[8.0, 9.0], repeat=2)
    d2["groups"].append({"name": "h", "fault_class": ["none"]})
    assert sets.parse(d2).runs[:8] == s.runs


def test_random_sampling_is_seeded_and_in_range():
    d = with_group(mode="random", samples=50, magnitude={"log_uniform": [0.5, 8.0]})
    a, b = sets.parse(d), sets.parse(d)
    assert a.runs == b.runs
    assert all(0.5 <= r.magnitude <= 8.0 for r in a.runs)
    assert len({r.magnitude for r in a.runs}) == 50
    d["seed"] = 2
    assert sets.parse(d).runs != a.runs


def test_quantized_sensor_counts_per_rev():
    d = dict(BASE, sensors={"e": {"class": "quantized", "counts_per_rev": 4096}})
    r = sets.parse(d).runs[0]
    assert r.sensor_class == "quantized" and r.quantization == pytest.approx(2 * math.pi / 4096)


@pytest.mark.parametrize("name", ["paper", "smoke", "standard", "trajectories", "families"])
def test_shipped_sets_validate(name):
    s = sets.load(name)
    classes = {r.fault_class for r in s.runs}
    if name == "families":  # every family, faulty and fault-free, realistic sensors only
        from ftc_campaign.report import family_of

        fams = {"cosine", "point_to_point", "pick_and_place", "spline"}
        for c in sets.FAULT_CLASSES:
            mine = [r for r in s.runs if r.fault_class == c]
            assert {family_of(asdict(r)) for r in mine} == fams, c
            assert {r.sensor_class for r in mine} == {"quantized", "noisy"}, c
        free_h = sum(r.duration - 0.5 for r in s.runs if r.fault_class == "none") / 3600
        assert free_h >= 5.0  # monitored by the robust method, armed from 0.5 s
    if name == "trajectories":
        assert len(s.runs) == 8 and classes == {"paper", "none"}
        specs = {r.trajectory: r.trajectory_spec for r in s.runs}
        assert specs["cosine"] == "" and '"family": "pick_and_place"' in specs["pick_place"]
        from ftc_campaign.methods import overrides_for

        ov = overrides_for(next(r for r in s.runs if r.trajectory == "spline"))
        assert ov["ftc_controller"]["trajectory"] == specs["spline"]
    if name == "paper":
        assert len(s.runs) == 1 and classes == {"paper"}
    if name == "smoke":
        assert 15 <= len(s.runs) <= 30
    if name == "standard":
        assert len(s.runs) >= 2000
        assert set(sets.FAULT_CLASSES) <= classes
        for c in sets.FAULT_CLASSES:
            assert {r.sensor_class for r in s.runs if r.fault_class == c} == set(
                sets.SENSOR_CLASSES
            ), c


def test_trajectory_family_errors_name_the_field():
    d = dict(BASE, trajectories={"t": {"family": "spline", "knot_time": 0.01}})
    with pytest.raises(sets.SetError, match="trajectories.t: .*velocity"):
        sets.parse(d)
    d = dict(BASE, trajectories={"t": {"family": "zigzag"}})
    with pytest.raises(sets.SetError, match="trajectories.t: a trajectory family must be one"):
        sets.parse(d)


# --- metric functions on hand-made series ----------------------------------------------

T = np.arange(1000) * 1e-3  # 1 s at 1 kHz


def series_with(pulses):
    """|stat| = 0 except pulses {(joint, first tick, ticks): value}."""
    s = np.zeros((len(T), 3))
    for (j, k0, n), v in pulses.items():
        s[k0 : k0 + n, j] = v
    return s


def test_detection_at_a_known_tick():
    stat = series_with({(1, 600, 400): 3.0})
    flag, onset = metrics.first_alarm(T, stat, (1.0, 1.0, 1.0), 5, 0.2)
    assert flag[1] == pytest.approx(T[604]) and onset[1] == pytest.approx(T[600])
    assert math.isnan(flag[0]) and math.isnan(flag[2])
    assert metrics.first_alarm_fast(T, stat, (1.0, 1.0, 1.0), 5, 0.2) == (flag, onset)
    row = metrics.score_alarms(flag, onset, 0.6, (2,), 0.2, 1.0)
    assert row["detected"] and row["isolation_correct"]
    assert row["flag_delay_s"] == pytest.approx(0.004)
    assert row["onset_error_s"] == pytest.approx(0.0)
    assert row["false_alarms"] == 0 and row["monitored_fault_free_s"] == pytest.approx(0.4)


def test_short_excursion_is_not_an_alarm_and_before_start_is_ignored():
    stat = series_with({(0, 300, 4): 9.0, (2, 50, 100): 9.0})
    flag, _ = metrics.first_alarm(T, stat, (1.0, 1.0, 1.0), 5, 0.2)
    assert all(math.isnan(f) for f in flag)


def test_false_alarm_before_the_onset():
    stat = series_with({(0, 300, 10): 2.0, (1, 700, 300): 2.0})
    flag, onset = metrics.first_alarm_fast(T, stat, (1.0, 1.0, 1.0), 5, 0.2)
    row = metrics.score_alarms(flag, onset, 0.7, (2,), 0.2, 1.0)
    assert row["false_alarms"] == 1
    assert row["detected"] and row["flagged"] == "1 2"
    assert not row["isolation_correct"]  # joint 1 was flagged too
    assert row["monitored_fault_free_s"] == pytest.approx(0.5)
    free = metrics.score_alarms(flag, onset, math.nan, (), 0.2, 1.0)
    assert free["false_alarms"] == 2 and not free["detected"]
    assert free["monitored_fault_free_s"] == pytest.approx(0.8)


def test_wrong_isolation_and_confusion_labels():
    stat = series_with({(2, 700, 300): 5.0})
    flag, onset = metrics.first_alarm(T, stat, (1.0, 1.0, 1.0), 5, 0.2)
    row = metrics.score_alarms(flag, onset, 0.7, (1,), 0.2, 1.0)
    assert row["detected"] and not row["isolation_correct"] and row["flagged"] == "3"
    assert metrics.confusion_labels((1,), row["flagged"]) == ("1", "3")
    assert metrics.confusion_labels((), "") == ("none", "none")
    assert metrics.confusion_labels((2,), "1 2") == ("2", "multiple")
    assert metrics.confusion_labels((2, 3), "2 3") is None


def test_persistent_peaks_give_the_largest_alarming_threshold_scale():
    stat = series_with({(0, 300, 3): 9.0, (0, 320, 5): 2.5, (1, 800, 200): 4.0})
    pre, post = metrics.peaks(T, stat, (1.0, 2.0, 1.0), 5, 0.2, 0.7)
    assert pre == [2.5, 0.0, 0.0]  # the 3-tick spike of 9 does not persist
    assert post == [0.0, 2.0, 0.0]
    assert metrics.quantiles([1.0, 2.0, math.nan, 3.0])["max"] == 3.0


# --- the momentum residual ------------------------------------------------------------


def test_momentum_residual_recovers_a_torque_bias_with_the_true_velocity():
    from ftc_analysis import headless

    ov = {
        "puma_sim": {"duration": 2.0, "uncertainty_scale": 0.0},
        "fault_injector": {
            "arm_on_start": True,
            "fault.shape": "torque_bias",
            "fault.joints": [1, 3],
            "fault.magnitude": [20.0, 0.0, -8.0],
            "fault.onset": 1.0,
        },
    }
    s = headless.run(headless.Scenario.load(None, ov))
    r = momentum.residual(s.q, s.qd, s.tau, 1e-3, gain=50.0)
    before = np.abs(r[(s.t > 0.1) & (s.t < 1.0)]).max()
    assert before < 0.05  # N*m: nominal model exact, nothing to see
    end = r[s.t > 1.5].mean(axis=0)  # 25 time constants after the onset
    assert end == pytest.approx([20.0, 0.0, -8.0], abs=0.05)
    # First-order response: 63 % of the bias one time constant (1/K_I = 20 ms) after.
    k = int(np.searchsorted(s.t, 1.0 + 0.02))
    assert r[k, 0] == pytest.approx(20.0 * (1 - math.exp(-1)), rel=0.1)


def test_paper_implicit_rows_agree_with_an_independent_scoring_of_the_series():
    """The loop's own diagnosis flags (the row) equal a re-scoring of the recorded φ̂ with
    the recorded thresholds; the momentum row equals a re-scoring of its residual."""
    from ftc_analysis import headless
    from ftc_campaign import methods

    spec = sets.parse(
        with_group(fault_class=["constant"], joints=[[3]], magnitude=[4.0], onset=[8.5])
    ).runs[0]
    thr = (3.0, 3.0, 3.0)
    row = methods.run_one(spec, thr, methods=("paper_implicit", "momentum"))
    s = headless.run(headless.Scenario.load(None, methods.overrides_for(spec)))
    armed = s.info["armed_time"]
    # The diagnoser judges the ticks after the one it armed on.
    later = s.t > armed + 1e-9
    flag, _ = metrics.first_alarm(s.t[later], s.fault_hat[later], s.info["thresholds"], 5, armed)
    assert row["paper_implicit_detected"] and row["paper_implicit_flagged"] == "3"
    first = min(f for f in flag if f == f)
    assert row["paper_implicit_flag_delay_s"] == pytest.approx(first - 8.5)
    r = momentum.residual(s.y, s.x2_hat, s.tau, 1e-3)
    mflag, _ = metrics.first_alarm(s.t, r, thr, 5, armed)
    got = [math.isfinite(f) for f in mflag]
    assert row["momentum_flagged"] == " ".join(str(i + 1) for i in range(3) if got[i])


def test_replay_with_no_overrides_reproduces_the_loop_observer_bit_for_bit():
    """The open-loop replay the ``paper_explicit`` method uses, given the loop's own observer
    parameters, recomputes exactly the estimates the loop's observer produced."""
    from ftc_analysis import headless
    from ftc_campaign import methods

    ov = {
        "puma_sim": {"duration": 1.5, "noise_std": 1e-4, "noise_seed": 3},
        "ftc_observers": methods.LOOP_OBSERVER,
    }
    sc = headless.Scenario.load(None, ov)
    s = headless.run(sc)
    fh, x2, *_ = methods.replay(sc, s, {})
    assert np.array_equal(fh[1:], s.fault_hat[1:])
    assert np.array_equal(x2[1:], s.x2_hat[1:])


def test_poisson_upper_bound():
    assert metrics.poisson_upper(0) == pytest.approx(-math.log(0.05), rel=1e-9)
    assert metrics.poisson_upper(3) == pytest.approx(7.7537, abs=1e-3)  # chi2(0.95, 8) / 2


def test_detection_by_fault_size_bins_each_method_by_its_own_loop():
    from ftc_campaign import report

    def row(size, own, det_paper, det_robust):
        return {
            "true_fault_peak_rad_s2": repr(size),
            "robust_true_fault_peak_rad_s2": repr(own),
            "paper_implicit_detected": "1" if det_paper else "0",
            "robust_detected": "1" if det_robust else "0",
            "paper_implicit_isolation_correct": "1" if det_paper else "0",
            "robust_isolation_correct": "0",
            "profile": "abrupt",
            "paper_implicit_flag_delay_s": "0.01" if det_paper else "nan",
            "robust_flag_delay_s": "0.02" if det_robust else "nan",
        }

    rows = [row(3.0, 0.3, True, False), row(0.3, 3.0, False, True), row(6.0, 6.0, True, True)]
    d = {tuple(b["peak_rad_s2"]): b for b in report.by_fault_size(rows, "paper_implicit")}
    r = {tuple(b["peak_rad_s2"]): b for b in report.by_fault_size(rows, "robust")}
    assert d[(2.0, 5.0)]["runs"] == 1 and d[(2.0, 5.0)]["detection_rate"] == 1.0
    assert d[(0.25, 0.5)]["detection_rate"] == 0.0
    # robust's own loop applied 3.0 to the second run and 0.3 to the first
    assert r[(2.0, 5.0)]["detection_rate"] == 1.0 and r[(0.25, 0.5)]["detection_rate"] == 0.0
    assert r[(5.0, None)]["runs"] == 1 and r[(5.0, None)]["isolation_accuracy"] == 0.0
    big = report._big_abrupt(rows, "robust")
    assert big["runs"] == 2 and big["detection_rate"] == 1.0
    assert big["abrupt_flag_delay_s"]["p50"] == 0.02


def test_a_campaign_runs_the_methods_asked_for_and_refuses_to_resume_with_others(tmp_path):
    from ftc_campaign import runner, sets

    smoke = sets.load("smoke")
    smoke.calibration = smoke.calibration[:1]
    _, rows, _ = runner.run_campaign(
        smoke,
        tmp_path,
        serial=True,
        limit=2,
        quiet=True,
        names=("paper_implicit", "paper_explicit"),
    )
    assert len(rows) == 2
    assert "paper_implicit_detected" in rows[0] and "paper_explicit_detected" in rows[0]
    assert "robust_detected" not in rows[0] and "momentum_detected" not in rows[0]
    with pytest.raises(ValueError, match="holds rows of the methods"):
        runner.run_campaign(smoke, tmp_path, serial=True, limit=2, quiet=True)
    with pytest.raises(ValueError, match="methods must be among"):
        runner.run_campaign(smoke, tmp_path / "x", serial=True, names=("nope",))
    with pytest.raises(ValueError, match=r"got paper \(paper is now paper_explicit\)"):
        runner.run_campaign(smoke, tmp_path / "x", serial=True, names=("paper",))


def test_rows_of_a_method_under_its_former_name_are_refused_in_one_line(tmp_path, capsys):
    """A directory written before ``paper`` was renamed ``paper_explicit`` (its columns
    ``paper_detected``, ``velocity_rmse_paper``, ...): neither resumed nor reported."""
    from ftc_campaign import cli, runner, sets

    smoke = sets.load("smoke")
    smoke.calibration = smoke.calibration[:1]
    (tmp_path / "runs.csv").write_text(
        "run_id,paper_implicit_detected,paper_detected,velocity_rmse_paper\nr-0,0,0,0.1\n"
    )
    why = r"runs.csv holds rows of the method paper \(now paper_explicit\).*--fresh.*--out"
    with pytest.raises(ValueError, match=why):
        runner.run_campaign(smoke, tmp_path, serial=True, limit=1, quiet=True)
    assert cli.main(["report", "smoke", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and re.search(why, err)
    assert not (tmp_path / "summary.json").exists()
    # --fresh discards them and runs under the new name
    args = dict(serial=True, limit=1, quiet=True, names=("paper_explicit",), fresh=True)
    _, rows, _ = runner.run_campaign(smoke, tmp_path, **args)
    assert len(rows) == 1 and "paper_explicit_detected" in rows[0]
    assert "paper_detected" not in rows[0] and "velocity_rmse_paper_explicit" in rows[0]


def test_a_campaign_resumes_only_with_the_inputs_its_rows_were_made_with(tmp_path, monkeypatch):
    import json

    from ftc_campaign import runner, sets
    from ftc_observers import pipeline

    smoke = sets.load("smoke")
    smoke.calibration = smoke.calibration[:1]
    args = dict(serial=True, limit=1, quiet=True, names=("paper_explicit",))
    _, rows, _ = runner.run_campaign(smoke, tmp_path, **args)
    record = json.loads((tmp_path / runner.INPUTS_FILE).read_text())
    assert record == runner.inputs(smoke) and len(rows) == 1
    assert len(runner.run_campaign(smoke, tmp_path, **args)[1]) == 1  # same inputs: resumed
    # the fingerprint follows the set and the packaged network
    other = sets.load("smoke")
    assert runner.inputs(other)["set"] != record["set"]
    weights = tmp_path / "w.npz"
    weights.write_bytes(pipeline.PRETRAINED_WEIGHTS.read_bytes() + b"\0")
    monkeypatch.setattr(pipeline, "PRETRAINED_WEIGHTS", weights)
    assert runner.inputs(smoke)["nn_weights"] != record["nn_weights"]
    with pytest.raises(ValueError, match=r"other inputs \(changed: nn_weights\).*--fresh"):
        runner.run_campaign(smoke, tmp_path, **args)
    # fresh: the old rows go, the new ones are made and recorded with the new inputs
    _, rows, _ = runner.run_campaign(smoke, tmp_path, fresh=True, **args)
    assert len(rows) == 1
    assert json.loads((tmp_path / runner.INPUTS_FILE).read_text()) == runner.inputs(smoke)
    (tmp_path / runner.INPUTS_FILE).unlink()  # rows of unknown inputs are refused too
    with pytest.raises(ValueError, match="no record of them"):
        runner.run_campaign(smoke, tmp_path, **args)


def test_the_summary_and_report_are_per_reference_family(tmp_path):
    """Runs of two families (the cosine fault-free, a point-to-point move with the paper's
    fault): summary.json keys both under ``families``, and report.md has a row per family;
    a set of one family has no such key."""
    import dataclasses

    from ftc_campaign import report, runner

    full = sets.load("trajectories")
    pick = [
        next(r for r in full.runs if r.trajectory == "cosine" and r.fault_class == "none"),
        next(r for r in full.runs if r.trajectory == "p2p" and r.fault_class == "paper"),
    ]
    sset = dataclasses.replace(full, runs=pick, calibration=[])
    _, rows, _ = runner.run_campaign(sset, tmp_path, serial=True, quiet=True, names=("robust",))
    summary = report.write(rows, tmp_path, sset.name)
    per = summary["families"]
    assert list(per) == ["cosine", "point_to_point"]
    assert per["cosine"]["robust"]["all"]["fault_free_runs"] == 1
    assert per["point_to_point"]["robust"]["all"]["faulty_runs"] == 1
    assert per["point_to_point"]["robust"]["all"]["detection_rate"] == 1.0
    md = (tmp_path / "report.md").read_text()
    assert "| point_to_point | robust | all | 1 | 1 | 1 |" in md
    assert "| cosine | none |" in md
    assert "families" not in report.summarize(rows[:1], "x")
    # the paper fault: 2 rad/s² or more, abrupt (its flag delay after the semicolon)
    assert "| point_to_point | 1 / 1 (1); 0.0" in md
