"""The paper-like scenario of every shipped arm other than the paper's preset, headless.

Each ``src/ftc_analysis/scenarios/<robot>_scenario.yaml`` runs the whole loop (plant,
fault injector, the paper's observer and diagnosis, computed-torque controller) on its
arm's n joints: the series have n columns, the tracking holds before the fault, and the
paper's abrupt 6 rad/s^2 fault on joint 2 at T_f = 10 s is flagged within 50 ms.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from arm_model.robot import load_robot, shipped_robots
from ftc_analysis import headless as hl

SCENARIOS = Path(__file__).resolve().parents[2] / "src" / "ftc_analysis" / "scenarios"
ARMS = [r for r in shipped_robots() if r != "puma560_3dof"]
ONSET = 10.0  # s, fault.onset of every scenario


def test_every_shipped_arm_has_a_scenario_file():
    assert ARMS, "no arm besides the paper's preset is shipped"
    for robot in ARMS:
        assert (SCENARIOS / f"{robot}_scenario.yaml").is_file(), robot


@pytest.fixture(scope="module", params=ARMS)
def arm_run(request):
    robot = request.param
    sc = hl.Scenario.load(SCENARIOS / f"{robot}_scenario.yaml")
    return robot, sc, hl.run(sc, ONSET + 0.3)


def test_the_series_have_one_column_per_joint_of_the_arm(arm_run):
    robot, sc, s = arm_run
    n = load_robot(robot).n
    assert sc.plant["robot"] == robot
    for name in ("q", "qd", "y", "x2_hat", "delta_hat", "fault_hat", "tau", "q_ref", "status"):
        assert getattr(s, name).shape == (len(s.t), n), name
    assert s.detection_time.shape == (n,)
    assert not s.info["diverged"]


def test_the_arm_tracks_its_reference_before_the_fault(arm_run):
    _, _, s = arm_run
    pre = s.t < ONSET
    rms = np.sqrt(np.mean((s.q[pre] - s.q_ref[pre]) ** 2, axis=0))
    assert np.all(rms < 5e-4), rms  # rad; measured 1e-5 to 1e-4
    lim = np.asarray(load_robot(arm_run[0]).effort_limit)
    assert np.all(np.abs(s.tau) <= lim + 1e-9)


def test_the_paper_fault_on_joint_2_is_flagged_within_50_ms(arm_run):
    _, _, s = arm_run
    flag = s.info["flag_time"][1]  # joint 2: 6 rad/s^2 from T_f
    assert ONSET <= flag <= ONSET + 0.05, flag
    # The fault estimate follows the true fault on joint 2 once flagged.
    after = s.t > ONSET + 0.1
    assert np.abs(s.fault_hat[after, 1] - s.fault[after, 1]).max() < 1.0  # rad/s^2; 0.1-0.56


@pytest.mark.parametrize("robot", ARMS)
def test_every_shipped_arm_has_robust_weights_and_bounds_of_its_own(robot):
    """The robust method on the arm's scenario loads its packaged weights (made for it)."""
    from ftc_observers import pipeline as obs

    sc = hl.Scenario.load(SCENARIOS / f"{robot}_scenario.yaml", ROBUST)
    pipe = obs.ObserverPipeline(obs.params_from_values(sc.observer))
    assert obs.pretrained_weights(robot).name == f"nn_weights_{robot}.npz"
    assert pipe.nn.robot == robot and pipe.n == load_robot(robot).n
    assert len(sc.observer["diag_model_bound"]) == pipe.n


ROBUST = {"ftc_observers": {"method": "robust"}}


def test_fit_diagnosis_writes_weights_the_robust_method_takes(tmp_path, capsys):
    from ftc_analysis import fit_diagnosis

    out = tmp_path / "w.npz"
    argv = ["--robot", "ur5", "--runs", "2", "--hold-out", "1", "--duration", "3",
            "--hidden", "12", "--out", str(out)]  # fmt: skip
    assert fit_diagnosis.main(argv) == 0
    text = capsys.readouterr().out
    bound = [ln for ln in text.splitlines() if "diag_model_bound:" in ln][0]
    values = [float(x) for x in bound.split("[")[1].split("]")[0].split(",")]
    assert len(values) == 6 and all(v > 0.0 for v in values)
    ov = {"ftc_observers": {"method": "robust", "weights_file": str(out)}}
    s = hl.run(hl.Scenario.load(SCENARIOS / "ur5_scenario.yaml", ov), 0.5)
    assert s.delta_hat.shape == (500, 6) and np.all(np.isfinite(s.delta_hat))
    # a file for this arm is refused on another
    with pytest.raises(ValueError, match="ur5"):
        hl.run(hl.Scenario.load(SCENARIOS / "panda_scenario.yaml", ov), 0.1)


def test_fit_diagnosis_names_the_shipped_scenarios_for_an_arm_without_one(capsys):
    from ftc_analysis import fit_diagnosis

    assert fit_diagnosis.main(["--robot", "no_such_arm"]) == 2
    assert "no_such_arm" in capsys.readouterr().err
