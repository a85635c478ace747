"""The compiled loop (ftc_analysis.closed_loop) gives the per-tick loop's floats, bit for bit.

``headless.tick_loop`` calls the cores' Python interface once per core and tick, as the
nodes do; ``closed_loop.run_loop`` is one numba function calling the same compiled tick
functions.  Every fault class, both observer methods and schemes, the three controller
modes, noisy and quantized sensors and a diverging plant are compared on every recorded
series and on the cores' state after the loop.
"""

import numpy as np
import pytest

from ftc_analysis import closed_loop, headless

FIELDS = (
    "t", "q", "qd", "y", "x1_hat", "x2_hat", "delta_hat", "delta", "fault_hat", "z_eq",
    "fault", "tau", "saturated", "q_ref", "qd_ref", "qdd_ref", "status", "learning",
    "detection_time", "torque_fault_hat", "actuator_status",
)  # fmt: skip


def fault(shape, joints, magnitude, onset, **extra):
    return {
        "arm_on_start": True,
        "fault.shape": shape,
        "fault.joints": joints,
        "fault.magnitude": magnitude,
        "fault.onset": onset,
        **{f"fault.{k}": v for k, v in extra.items()},
    }


CASES = {
    "paper_ftc": {"fault_injector": {"fault.onset": 0.8}},
    "explicit_sinusoid_ctc_nn": {
        "ftc_observers": {"scheme": "explicit"},
        "ftc_controller": {"mode": "ctc_nn"},
        "fault_injector": fault("sinusoid", [3], [0, 0, 3.0], 0.6, frequency=[0, 0, 0.7]),
    },
    "robust_noisy_quantized_incipient_loe": {
        "puma_sim": {"noise_std": 2e-5, "quantization": 2.5e-5, "noise_seed": 3},
        "ftc_observers": {
            "method": "robust",
            "sensor_noise_std": 2e-5,
            "sensor_resolution": [2.5e-5] * 3,
        },
        "fault_injector": fault(
            "loss_of_effectiveness",
            [2],
            [0, 0.4, 0],
            0.7,
            profile="incipient",
            evolution_rate=[4.0, 4.0, 4.0],
        ),  # fmt: skip
    },
    "robust_learning_torque_bias_ctc": {
        "ftc_observers": {"method": "robust", "nn_pretrained": False, "learning_start": 0.1},
        "ftc_controller": {"mode": "ctc"},
        "fault_injector": fault("torque_bias", [1, 3], [12.0, 0, -4.0], 0.5),
    },
    "constant_fault_diverges": {
        "fault_injector": {**fault("constant", [2], [0, 400.0, 0], 0.2), "max_fault": 1000.0},
        "puma_sim": {"max_speed": 5.0, "max_fault": 1000.0},
    },
    "no_fault": {"fault_injector": {"arm_on_start": False}},
}


def _run(overrides, compiled=True):
    ov = {k: dict(v) for k, v in overrides.items()}
    return headless.run(headless.Scenario.load(None, ov), duration=1.2, compiled=compiled)


@pytest.mark.parametrize("name", sorted(CASES))
def test_compiled_loop_equals_the_per_tick_loop(name):
    a = _run(CASES[name], compiled=True)
    b = _run(CASES[name], compiled=False)
    assert a.info["compiled"] and not b.info["compiled"]
    for f in FIELDS:
        x, y = getattr(a, f), getattr(b, f)
        assert x.shape == y.shape and np.array_equal(x, y, equal_nan=True), f
    for key in ("diverged", "saturation_counts", "thresholds", "armed_time", "flag_time"):
        assert np.array_equal(a.info[key], b.info[key], equal_nan=True), key
    if name == "constant_fault_diverges":
        assert a.info["diverged"]
    if name == "no_fault":
        assert not a.fault.any()
    else:
        assert a.fault.any()


@pytest.mark.parametrize("compiled", (True, False))
def test_without_the_truth_only_delta_is_left_out(compiled):
    """``truth=False`` (a campaign run) skips the plant's true uncertainty: ``delta`` is NaN
    and every other series is the run's with it, bit for bit."""
    ov = CASES["robust_noisy_quantized_incipient_loe"]
    sc = headless.Scenario.load(None, {k: dict(v) for k, v in ov.items()})
    a = headless.run(sc, duration=0.6, compiled=compiled)
    b = headless.run(sc, duration=0.6, compiled=compiled, truth=False)
    assert np.isfinite(a.delta).all() and np.abs(a.delta).max() > 0.0
    assert np.isnan(b.delta).all()
    for f in FIELDS:
        if f != "delta":
            assert np.array_equal(getattr(a, f), getattr(b, f), equal_nan=True), f


def test_cores_are_left_as_the_per_tick_loop_leaves_them():
    ov = CASES["robust_noisy_quantized_incipient_loe"]
    after = []
    for compiled in (True, False):
        sc = headless.Scenario.load(None, {k: dict(v) for k, v in ov.items()})
        plant, inj, observer, ctrl = headless.build(sc)
        y = plant.measure()
        observer.reset(y)
        loop = closed_loop.run if compiled else headless.tick_loop
        loop(plant, inj, observer, ctrl, y, 900, 1_000_000)
        # one more tick through the Python interface continues from the same state
        est = observer.estimate()
        tau = ctrl.torque(0.9, y, est)
        after.append(
            (plant.q, plant.qd, plant.k, inj.state, tuple(ctrl.saturation_counts),
             ctrl.reference, tau, observer.update(plant.measure(), tau, 0.901),
             observer.nn.W.copy(), plant.measure())
        )  # fmt: skip
    a, b = after
    for x, y in zip(a, b, strict=True):
        if isinstance(x, np.ndarray):
            assert np.array_equal(x, y)
        else:
            assert x == y or repr(x) == repr(y)


def test_the_actuator_view_series():
    """``torque_fault_hat``: M(x̂1) φ̂ for the paper method, the robust test's own M(x̂1) d̂;
    ``actuator_status``: 0 until the actuator's flag time, 1 from it."""
    from puma560_model.akb_model import inertia_matrix

    torque = {"fault.shape": "torque_bias", "fault.joints": [2], "fault.magnitude": [0, 30, 0]}
    ov = {"fault_injector": dict(torque, **{"fault.onset": 0.8})}
    paper = _run({**ov, "ftc_observers": {"method": "paper"}})
    for k in (100, 700, 1100):
        m = inertia_matrix(paper.x1_hat[k])
        np.testing.assert_allclose(paper.torque_fault_hat[k], m @ paper.fault_hat[k], rtol=1e-12)
    assert not paper.actuator_status.any()
    robust = _run(ov)
    flag = np.array(robust.info["actuator_flag_time"])
    assert np.isfinite(flag[1]) and 0.8 < flag[1] < 0.85 and np.isnan(flag[[0, 2]]).all()
    expected = robust.t[:, None] >= np.where(np.isfinite(flag), flag, np.inf)[None, :]
    assert np.array_equal(robust.actuator_status, expected.astype(int))
    k = int(np.searchsorted(robust.t, 1.1))
    assert robust.torque_fault_hat[k, 1] == pytest.approx(30.0, abs=3.0)
