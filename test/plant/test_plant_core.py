"""The plant core: eq. 1/3 with uncertainty and fault, RK4, limits, measurement model."""

import math

import numpy as np
import pytest

from puma560_model import akb_model as akb
from puma_sim.plant import PlantParams, PumaPlant, uncertainty_acceleration, uncertainty_torque


def test_acceleration_is_paper_eq_3():
    plant = PumaPlant(PlantParams())
    q, qd, tau, fault = (0.3, 0.5, -0.4), (1.0, -0.5, 0.2), (5.0, 30.0, 2.0), (0.0, 6.0, 4.0)
    got = np.array(plant.acceleration(q, qd, tau, fault))
    nominal = np.array(akb.nominal_acceleration(q, qd, tau))
    expected = nominal + uncertainty_acceleration(q, qd) + np.array(fault)
    np.testing.assert_allclose(got, expected, rtol=1e-12)
    # Delta = -M^-1 Delta' (eq. 3), with Delta' of eq. 27 read with velocities
    d = np.array(uncertainty_torque(q, qd))
    np.testing.assert_allclose(
        d,
        [1.0 + math.sin(0.9), 1.1 * -0.5 + 0.8 * math.sin(1.0), 0.8 * 0.2 + 1.1 * math.sin(-0.4)],
    )


def test_uncertainty_scale_switches_term_off():
    on, off = PumaPlant(PlantParams()), PumaPlant(PlantParams(uncertainty_scale=0.0))
    args = ((0.3, 0.5, -0.4), (1.0, -0.5, 0.2), (5.0, 30.0, 2.0), (0.0, 0.0, 0.0))
    np.testing.assert_allclose(off.acceleration(*args), akb.nominal_acceleration(*args[:3]))
    assert not np.allclose(on.acceleration(*args), off.acceleration(*args))


def test_rk4_converges_at_fourth_order():
    def final_state(h):
        p = PumaPlant(
            PlantParams(tick=1e-2, internal_step=h, q0=(0.3, 0.5, -0.4), qd0=(1.0, -0.8, 1.2))
        )
        for _ in range(20):
            p.step((1.0, 20.0, 2.0), (0.0, 1.0, 0.0))
        return np.array(p.q + p.qd)

    ref = final_state(1e-4)
    e1, e2 = (np.abs(final_state(h) - ref).max() for h in (1e-2, 5e-3))
    assert 12 < e1 / e2 < 20  # 2^4 = 16 for a fourth-order method


def test_fault_adds_its_acceleration():
    base = PumaPlant(PlantParams(q0=(0.0, 0.2, 0.1)))
    faulty = PumaPlant(PlantParams(q0=(0.0, 0.2, 0.1)))
    tau = tuple(akb.gravity_torque((0.0, 0.2, 0.1)))
    base.step(tau)
    faulty.step(tau, (0.0, 6.0, -4.0))
    dv = np.array(faulty.qd) - np.array(base.qd)
    np.testing.assert_allclose(dv, [0.0, 6.0e-3, -4.0e-3], atol=2e-6)


def test_torque_limits_saturate_and_report():
    plant = PumaPlant(PlantParams())
    plant.step((500.0, -500.0, 10.0))
    assert plant.applied_torque == (97.6, -186.4, 10.0)
    assert plant.saturated == (True, True, False)


@pytest.mark.parametrize(
    "field, value",
    [
        ("tick", 0.0),
        ("internal_step", -1e-4),
        ("internal_step", 3e-4),
        ("uncertainty_scale", float("nan")),
        ("q0", (0.0, 0.0)),
        ("qd0", (0.0, float("inf"), 0.0)),
        ("torque_limits", (1.0, 0.0, 1.0)),
        ("noise_std", -1.0),
        ("max_speed", 0.0),
    ],
)
def test_bad_parameters_are_refused_with_reason(field, value):
    with pytest.raises(ValueError, match=field):
        PumaPlant(PlantParams(**{field: value}))


def test_divergence_holds_last_finite_state():
    plant = PumaPlant(PlantParams(max_speed=5.0))
    for _ in range(10):
        plant.step((0.0, 0.0, 0.0), (0.0, 1e4, 0.0))
    assert plant.diverged
    assert all(math.isfinite(x) for x in plant.q + plant.qd)
    assert max(map(abs, plant.qd)) <= 5.0


def test_measurement_noise_and_quantization():
    exact = PumaPlant(PlantParams(q0=(0.1, 0.2, 0.3)))
    assert exact.measure() == (0.1, 0.2, 0.3)
    noisy = PumaPlant(PlantParams(q0=(0.1, 0.2, 0.3), noise_std=1e-3, noise_seed=7))
    measured = [noisy.measure() for _ in range(4000)]
    samples = np.array(measured) - [0.1, 0.2, 0.3]
    assert abs(samples.std() - 1e-3) < 5e-5 and abs(samples.mean()) < 1e-4
    again = PumaPlant(PlantParams(q0=(0.1, 0.2, 0.3), noise_std=1e-3, noise_seed=7))
    assert again.measure() == measured[0]  # same seed, same noise
    res = 2 * math.pi / 4096
    quant = PumaPlant(PlantParams(q0=(0.1, 0.2, 0.3), quantization=res))
    y = np.array(quant.measure())
    np.testing.assert_allclose(y / res, np.round(y / res), atol=1e-9)
    assert np.abs(y - [0.1, 0.2, 0.3]).max() <= res / 2
