"""The offline analysis and the campaign's scoring for an arm of any number of joints: a
hand-made 7-joint series (known errors, flag times and faulty joints) through the metrics,
the report tables and the figures, and the campaign's per-joint scoring, confusion labels and
set checks sized by n."""

import math
from types import SimpleNamespace

import matplotlib.image
import numpy as np
import pytest

from ftc_analysis import bag_series, figures, metrics, report
from ftc_campaign import metrics as cmetrics
from ftc_campaign import report as creport
from ftc_campaign import sets

N_J, H, ONSET, END = 7, 1e-3, 2.0, 4.0
NAN = math.nan
#: Tracking error q_d - q per joint: before the fault, and with it.
E_PRE = np.array([1.0, -2.0, 3.0, -4.0, 5.0, -6.0, 7.0]) * 1e-4
E_POST = np.array([2.0, 1.0, -1.0, 3.0, 40.0, 1.0, -30.0]) * 1e-4
#: The fault acts on joints 5 and 7 (1-based), flagged 5 and 8 ticks after the onset.
FAULT = np.array([0.0, 0.0, 0.0, 0.0, 3.0, 0.0, -2.0])
FLAG_TICKS = {4: 5, 6: 8}


def series(early_flag: int | None = None):
    """A 7-joint run; ``early_flag`` (0-based) a joint flagged from 1.5 s (a false alarm)."""
    t = np.arange(int(round(END / H)) + 1) * H
    during = (t >= ONSET)[:, None]
    q_ref = np.zeros((len(t), N_J))
    q = q_ref - np.where(during, E_POST, E_PRE)
    qd = np.zeros_like(q)
    delta = np.sin(t)[:, None] * np.arange(1, N_J + 1)
    fault = np.where(during, FAULT, 0.0)
    status = np.zeros((len(t), N_J), dtype=int)
    flag_time = [NAN] * N_J
    detection = np.full(N_J, NAN)
    for i, k in FLAG_TICKS.items():
        status[t >= ONSET + k * H - 1e-12, i] = 1
        flag_time[i] = ONSET + k * H
        detection[i] = ONSET + H
    if early_flag is not None:
        status[t >= 1.5 - 1e-12, early_flag] = 1
        flag_time[early_flag] = 1.5
        detection[early_flag] = 1.5
    return SimpleNamespace(
        mode="ftc",
        t=t,
        q=q,
        q_ref=q_ref,
        qd=qd,
        x2_hat=qd + 0.01 * np.arange(1, N_J + 1),
        delta=delta,
        delta_hat=delta + 0.1,
        fault=fault,
        fault_hat=fault.copy(),
        status=status,
        detection_time=detection,
        learning=np.zeros(len(t), dtype=bool),
        fault_onset=ONSET,
        info={"flag_time": flag_time, "fault_shape": "constant", "fault_joints": [5, 7]},
    )


def test_metrics_of_a_seven_joint_series():
    m = metrics.of_series(series())
    assert m["rms_error_pre"] == pytest.approx(np.abs(E_PRE), rel=1e-12)
    assert m["rms_error_post"] == pytest.approx(np.abs(E_POST), rel=1e-12)
    assert m["rms_velocity_error"] == pytest.approx(0.01 * np.arange(1, N_J + 1), rel=1e-9)
    assert m["rms_uncertainty_error_pre"] == pytest.approx([0.1] * N_J, rel=1e-9)
    assert m["faulty_joints"] == [5, 7]
    assert m["flagged_joints"] == [5, 7] and m["false_alarm_joints"] == []
    delay = m["flag_delay"]
    assert len(delay) == N_J
    assert delay[4] == pytest.approx(0.005) and delay[6] == pytest.approx(0.008)
    assert [d for i, d in enumerate(delay) if i not in FLAG_TICKS] == [None] * 5
    assert m["isolation_truth"] == {"kind": "joints", "set": [5, 7]}
    assert m["isolation_correct"] is True


def test_a_false_alarm_on_joint_six_makes_isolation_wrong():
    m = metrics.of_series(series(early_flag=5))
    assert m["flagged_joints"] == [5, 6, 7]
    assert m["false_alarm_joints"] == [6]
    assert m["isolation_correct"] is False


@pytest.mark.parametrize("joints", [[8], [0], [2, 9]])
def test_fault_joints_beyond_the_arm_are_refused(joints):
    with pytest.raises(ValueError, match=r"fault_joints: joint -?\d+ .*joints 1\.\.7"):
        metrics.of_series(series(), fault_shape="torque_bias", fault_joints=joints)


def test_per_joint_times_of_another_length_are_refused():
    s = series()
    s.detection_time = s.detection_time[:3]
    with pytest.raises(ValueError, match="detection_time: 3 values for an arm of 7 joints"):
        metrics.of_series(s)


def test_report_tables_list_seven_joints():
    m = metrics.of_series(series())
    table = report.results_table({"ctc_nn": m, "ftc": m}, None)
    assert "| metric (joints 1 / 2 / 3 / 4 / 5 / 6 / 7) | ctc_nn | ftc |" in table
    row = next(r for r in table.splitlines() if r.startswith("| flag delay after T_f"))
    cell = row.split(" | ")[1]
    assert cell.split(" / ") == ["–", "–", "–", "–", "0.005", "–", "0.008"]
    assert "joint flags [5, 7], faulty joints [5, 7], false alarms []: correct" in table
    claims = report.claims({"ctc_nn": m, "ftc": m})
    fig4 = next(c for c in claims if c[0] == "Fig. 4")
    assert "flag delay – / – / – / – / 0.0050 / – / 0.0080 s after T_f" in fig4[2]
    assert report.joints_label(3) == "1 / 2 / 3"  # the PUMA tables as before


def test_figures_have_a_row_per_joint(tmp_path):
    s = series()
    assert figures.summary_joints(s) == (4, 6)
    paths = figures.write_all({"ctc_nn": s, "ftc": s}, tmp_path)
    assert {p.name for p in paths} == {
        "fig2_uncertainty.png",
        "fig3_joints_ctc_nn.png",
        "fig4_fault_estimate.png",
        "fig5_joints_ftc.png",
        "fig_velocity.png",
        "fig_tracking_error.png",
        "fig_summary.png",
    }
    # Seven rows of ROW_HEIGHT inches at DPI: taller than the 3-joint layout.
    height = matplotlib.image.imread(tmp_path / "fig4_fault_estimate.png").shape[0]
    assert height == round(figures.ROW_HEIGHT * N_J * figures.DPI)
    assert height > figures.HEIGHT * figures.DPI


def test_campaign_scoring_of_seven_joints():
    t = np.arange(1000) * H
    stat = np.zeros((len(t), N_J))
    stat[500:, 6] = 2.0  # joint 7 above its threshold of 1 from tick 500
    thr = [1.0] * N_J
    flag, onset = cmetrics.first_alarm_fast(t, stat, thr, 4, 0.1)
    assert (flag, onset) == cmetrics.first_alarm(t, stat, thr, 4, 0.1)
    assert flag[6] == pytest.approx(0.503) and onset[6] == pytest.approx(0.5)
    assert all(math.isnan(x) for x in flag[:6])
    got = cmetrics.score_alarms(flag, onset, 0.5, (7,), 0.1, 1.0)
    assert got["detected"] and got["isolation_correct"] and got["flagged"] == "7"
    assert got["flag_delay_s"] == pytest.approx(0.003)
    pre, post = cmetrics.peaks(t, stat, thr, 4, 0.1, 0.5)
    assert len(pre) == len(post) == N_J and post[6] == pytest.approx(2.0)
    true, pred = cmetrics.confusion_axes(N_J)
    assert true == ("none", "1", "2", "3", "4", "5", "6", "7") and pred[-1] == "multiple"
    assert cmetrics.confusion_axes(3) == (cmetrics.CONFUSION_TRUE, cmetrics.CONFUSION_PRED)
    row = {"fault_class": "constant", "joints": "7", "m_peak_pre_j7": "0.1"}
    row |= {f"m_peak_pre_j{i}": "0.1" for i in range(1, N_J)}
    assert creport.joint_count([row]) == N_J


def test_campaign_set_checks_follow_the_number_of_joints():
    seven = [0.1] * N_J
    assert sets._triple("t.amplitude", seven, n=N_J) == tuple(seven)
    with pytest.raises(sets.SetError, match="t.amplitude: must be a list of 7 numbers"):
        sets._triple("t.amplitude", [0.1] * 3, n=N_J)
    assert sets._check_value("g.joints[0]", "joints", [7, 5], {"n": N_J}) == (5, 7)
    with pytest.raises(sets.SetError, match=r"g.joints\[0\]\[0\]: must be <= 7"):
        sets._check_value("g.joints[0]", "joints", [8], {"n": N_J})
    doc = {
        "name": "x",
        "robot": "panda",
        "sensors": {"ideal": {"class": "noise_free"}},
        "trajectories": {"paper": {"amplitude": [0.6, 0.4, 0.3], "frequency": [0.1, 0.2, 0.3]}},
        "groups": [{"name": "g"}],
    }
    # a cosine of 3 joints does not size the Panda's reference
    with pytest.raises(sets.SetError, match="trajectories.paper.amplitude: .*list of 7 numbers"):
        sets.parse(doc, "x.yaml")
    assert sets.parse({**doc, "robot": "puma560_3dof"}, "x.yaml").robot == "puma560_3dof"
    with pytest.raises(
        sets.SetError, match="x.yaml: robot: robot 'kuka' has no shipped scenario file"
    ):
        sets.parse({**doc, "robot": "kuka"}, "x.yaml")


def test_bag_joint_count_from_the_joint_state_names():
    def js(names, position):
        return SimpleNamespace(msg=SimpleNamespace(name=names, position=position))

    names = [f"j{i}" for i in range(N_J)]
    received = [js(names, [0.0] * N_J)] * 3 + [js(["a"], [0.0])]  # one malformed
    assert bag_series.joint_count(received) == N_J
    assert bag_series.joint_count([js([], [0.0] * 6)]) == 6  # no names: the positions
    assert bag_series.joint_count([]) == 3
