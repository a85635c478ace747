"""A short headless run of the paper's loop from the cores: the FTC's advantage, with margins."""

import numpy as np
import pytest

from ftc_analysis import headless, metrics

# 3 s with the fault at 1.5 s; the NN learns briefly, the diagnosis calibrates in time.
SHORT = {
    "puma_sim": {"duration": 3.0},
    "fault_injector": {"fault.onset": 1.5},
    "ftc_observers": {
        "method": "paper",
        "learning_duration": 0.8,
        "diag_startup_time": 0.3,
        "diag_calibration_time": 0.4,
    },
}


@pytest.fixture(scope="module")
def runs():
    return {mode: headless.run_mode(mode, overrides=SHORT) for mode in ("ctc_nn", "ftc")}


def test_fault_compensation_keeps_tracking_under_the_paper_fault(runs):
    m = {
        mode: metrics.compute(s.t, s.q, s.q_ref, fault=s.fault, settle=0.5)
        for mode, s in runs.items()
    }
    for j in (1, 2):  # joints 2 and 3 carry the fault
        # without tau_f the fault shows (joint 2: ~ phi/K_P = 0.06 rad) ...
        assert m["ctc_nn"]["rms_error_post"][j] > 5 * m["ctc_nn"]["rms_error_pre"][j]
        # ... with it the error stays a small fraction (measured: < 1 %), near the pre-fault level
        assert m["ftc"]["rms_error_post"][j] < 0.1 * m["ctc_nn"]["rms_error_post"][j]
        assert m["ftc"]["rms_error_post"][j] < 3 * m["ftc"]["rms_error_pre"][j]


def test_observer_detects_and_isolates_the_fault(runs):
    s = runs["ftc"]
    m = metrics.of_series(s, settle=0.5)
    assert m["faulty_joints"] == [2, 3]
    assert m["flagged_joints"] == [2, 3] and m["false_alarm_joints"] == []
    assert all(0.0 <= m["onset_error"][j] < m["flag_delay"][j] < 0.1 for j in (1, 2))
    # the velocity estimate the law runs on is close to the true velocity
    assert max(m["rms_velocity_error"]) < 0.01


def test_constant_fault_steady_state_error_removed_with_the_observer():
    hold = {
        "puma_sim": {"duration": 2.5},
        "fault_injector": {
            "fault.shape": "constant",
            "fault.magnitude": [0.0, 6.0, 4.0],
            "fault.onset": 1.0,
        },
        "ftc_observers": {"learning_duration": 0.0},
        "ftc_controller": {"traj_amplitude": [0.0, 0.0, 0.0]},
    }
    e = {
        mode: (lambda s: s.q_ref[-1] - s.q[-1])(headless.run_mode(mode, overrides=hold))
        for mode in ("ctc_nn", "ftc")
    }
    # ctc_nn: e_ss = -phi/K_P (plus the uncompensated eq. 27 offset); ftc: the estimate removes it
    np.testing.assert_allclose(e["ctc_nn"][1:], [-0.06, -0.04], atol=0.01)
    assert np.abs(e["ftc"]).max() < 1e-3


def test_headless_is_deterministic_and_follows_the_scenario_file(runs):
    again = headless.run_mode("ftc", overrides=SHORT)
    np.testing.assert_array_equal(again.q, runs["ftc"].q)
    np.testing.assert_array_equal(again.tau, runs["ftc"].tau)
    sc = headless.Scenario.load()
    assert sc.plant["duration"] == 20.0 and sc.injector["fault.onset"] == 10.0
    assert sc.injector["fault.joints"] == [2, 3]
    with pytest.raises(ValueError, match="ftc_controller"):
        headless.Scenario.load(overrides={"ftc_controller": {"no_such_gain": 1.0}})
    with pytest.raises(ValueError, match="q0"):
        headless.run(headless.Scenario.load(overrides={"puma_sim": {"q0": [0.1, 0.0, 0.0]}}))


# --- the observer designs for the scenario's sensor -------------------------------------------


def test_the_observer_designs_for_the_plant_sensor_unless_the_scenario_says_otherwise():
    from ftc_analysis import headless
    from ftc_bringup.scenario_files import resolve_scenario

    enc = {"puma_sim": {"sensor_preset": "puma560_encoder"}}
    assert headless.Scenario.load(None, enc).observer["sensor_preset"] == "puma560_encoder"
    graph = resolve_scenario(headless.scenario_file(), enc)  # the graph runner: the same
    assert graph["ftc_observers"]["ros__parameters"]["sensor_preset"] == "puma560_encoder"
    raw = headless.Scenario.load(None, {"puma_sim": {"quantization": 2.5e-5, "noise_std": 1e-5}})
    assert raw.observer["sensor_resolution"] == [2.5e-5] * 3
    assert raw.observer["sensor_noise_std"] == 1e-5 and raw.observer["sensor_preset"] == "none"
    # stated for the observer: kept, a deliberate mismatch is the user's to make
    own = headless.Scenario.load(None, enc | {"ftc_observers": {"sensor_noise_std": 3e-5}})
    assert own.observer["sensor_preset"] == "none" and own.observer["sensor_noise_std"] == 3e-5
    assert own.observer["sensor_resolution"] == [0.0] * 3
    # and a run with only the plant's sensor set is quiet until the fault, which it finds
    s = headless.run(headless.Scenario.load(None, enc))
    flag = np.array(s.info["flag_time"])
    assert np.isnan(flag[0]) and np.all((flag[1:] > 10.0) & (flag[1:] < 10.05))


# --- the exact-observer reference (evaluation only) -------------------------------------------


def test_oracle_run_feeds_the_controller_the_true_velocity_and_uncertainty():
    ov = {"puma_sim": {"duration": 1.5}, "ftc_controller": {"mode": "ctc_nn"}}
    sc = headless.Scenario.load(None, ov)
    exact = headless.run(sc, oracle=True)
    # the series record what the controller read: the plant's q̇ and Δ(q, q̇), at every tick
    np.testing.assert_array_equal(exact.x2_hat, exact.qd)
    np.testing.assert_array_equal(exact.delta_hat, exact.delta)
    assert exact.info["compiled"] is False  # the wrapper runs over the cores' classes
    # with Δ̂ = Δ the computed-torque law cancels eq. 27: what is left of ctc's error (the
    # uncertainty uncompensated) is the zero-order hold's, a few % at most
    ctc = headless.run(headless.Scenario.load(None, ov | {"ftc_controller": {"mode": "ctc"}}))
    on = exact.t >= 1.0

    def rms(s):
        return np.sqrt(np.mean((s.q_ref - s.q)[on] ** 2, axis=0))

    assert np.all(rms(exact) < 0.05 * rms(ctc))
    # the fault estimate and flags stay the pipeline's: nothing flagged without a fault here
    assert np.all(np.isnan(exact.info["flag_time"]))
