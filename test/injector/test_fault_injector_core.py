"""fault_injector core: eq. 2 profiles, fault shapes, actuator faults, validation, states."""

import math
from pathlib import Path

import numpy as np
import pytest

from fault_injector.faults import FaultSpec, check_field, paper_fault
from fault_injector.injector import (
    ACTIVE,
    ARMED,
    CLEARED,
    FAULT_PARAMETERS,
    IDLE,
    NODE_PARAMETERS,
    FaultInjector,
    spec_from_values,
)
from fault_injector.profiles import beta
from ftc_common.parameters import load_node_parameters, resolve
from puma560_model import akb_model as akb
from puma_sim.plant import PlantParams, PumaPlant

Q, QD = (0.3, -0.6, 0.9), (0.5, -0.2, 0.1)


# --- eq. 2 ------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "profile, rate", [("abrupt", 0.0), ("incipient", 0.5), ("incipient", 50.0)]
)
def test_beta_is_zero_before_onset(profile, rate):
    for t in (0.0, 3.0, 9.9, 10.0 - 1e-6):
        assert beta(t, 10.0, profile, rate) == 0.0


def test_beta_follows_eq_2_after_onset():
    for dt in (0.0, 0.1, 1.0, 7.3):
        assert beta(10.0 + dt, 10.0, "incipient", 2.0) == pytest.approx(
            1.0 - math.exp(-2.0 * dt), rel=1e-14, abs=1e-300
        )
        assert beta(10.0 + dt, 10.0, "abrupt") == 1.0


def test_incipient_profile_is_continuous_at_onset():
    rate = 3.0
    assert beta(10.0, 10.0, "incipient", rate) == 0.0
    for h in (1e-2, 1e-4, 1e-6, 1e-8):
        t = 10.0 + h
        b = beta(t, 10.0, "incipient", rate)
        assert 0.0 < b <= rate * (t - 10.0)  # 1 - exp(-x) <= x: no jump at T_f
    # the abrupt profile is the discontinuous one
    assert beta(10.0 + 1e-8, 10.0, "abrupt") == 1.0


def test_incipient_converges_to_abrupt_step_as_rate_grows():
    ts = np.linspace(0.0, 20.0, 2001)
    step = np.array([beta(t, 10.0, "abrupt") for t in ts])
    after = ts >= 10.0 + 0.01  # away from the onset, where the step jumps
    errs = []
    for rate in (1.0, 10.0, 100.0, 1000.0):
        inc = np.array([beta(t, 10.0, "incipient", rate) for t in ts])
        assert np.all(inc[ts < 10.0] == 0.0)
        errs.append(np.abs(inc - step)[after].max())
    assert all(b < a for a, b in zip(errs, errs[1:], strict=False))
    assert errs[-1] < 1e-4  # exp(-1000 * 0.01) = 4.5e-5


def test_paper_preset_at_sample_times():
    inj = FaultInjector()
    inj.arm(FaultSpec(shape="paper", onset=10.0), now=0.0)
    zero = (0.0, 0.0, 0.0)
    assert inj.acceleration(9.999, Q, QD, zero) == zero
    assert inj.state == ARMED
    for t in (10.0, 10.5, 12.0, 10.0 + math.pi):
        got = inj.acceleration(t, Q, QD, zero)
        assert got == pytest.approx((0.0, 6.0, 4.0 * math.sin(t)), rel=1e-15)
    assert inj.state == ACTIVE
    # sin(t) of the absolute time (rad): at t = 10 s joint 3 is 4 sin(10) = -2.176 rad/s^2
    assert paper_fault(10.0)[2] == pytest.approx(-2.17608, abs=1e-5)


def test_shapes_and_joint_selection():
    spec = FaultSpec(
        shape="sinusoid",
        joints=(1, 3),
        magnitude=(2.0, 5.0, 3.0),
        frequency=(0.5, 1.0, 2.0),
        phase=(0.1, 0.0, -0.3),
        onset=1.0,
    )
    t = 1.7
    got = spec.validate().acceleration(t, 1.0, Q, (0.0,) * 3, (1.0,) * 3)
    assert got == pytest.approx(
        (2.0 * math.sin(math.pi * t + 0.1), 0.0, 3.0 * math.sin(4.0 * math.pi * t - 0.3)),
        rel=1e-14,
    )
    spec = FaultSpec(
        shape="constant",
        joints=(2,),
        magnitude=(1.0, 6.0, 1.0),
        profile="incipient",
        evolution_rate=(9.0, 2.0, 9.0),
    ).validate()
    assert spec.acceleration(1.5, 1.0, Q, (0.0,) * 3, (1.0,) * 3) == pytest.approx(
        (0.0, 6.0 * (1.0 - math.exp(-1.0)), 0.0), rel=1e-14
    )


# --- actuator faults, checked against the plant's own dynamics ----------------------------


def test_torque_bias_is_an_extra_actuator_torque():
    plant = PumaPlant(PlantParams())
    tau, bias = (5.0, 30.0, -2.0), (0.0, 8.0, -3.0)
    spec = FaultSpec(shape="torque_bias", magnitude=bias, joints=(2, 3), onset=0.0).validate()
    fault = spec.acceleration(1.0, 0.0, Q, tau, plant.params.torque_limits)
    with_fault = plant.acceleration(Q, QD, tau, fault)
    biased = plant.acceleration(
        Q, QD, tuple(a + b for a, b in zip(tau, bias, strict=False)), (0.0,) * 3
    )
    np.testing.assert_allclose(with_fault, biased, rtol=1e-12, atol=1e-12)
    assert abs(fault[0]) > 1e-3  # M(q)^-1 couples the joints: joint 1 feels it too


def test_loss_of_effectiveness_removes_a_fraction_of_the_saturated_torque():
    plant = PumaPlant(PlantParams())
    limits = plant.params.torque_limits
    tau, eta = (50.0, 400.0, -20.0), (0.25, 0.5, 0.0)  # joint 2 beyond its limit
    spec = FaultSpec(shape="loss_of_effectiveness", magnitude=eta, onset=0.0).validate()
    fault = spec.acceleration(1.0, 0.0, Q, tau, limits)
    sat, _ = plant.saturate(tau)
    weakened = tuple((1.0 - e) * x for e, x in zip(eta, sat, strict=False))
    np.testing.assert_allclose(
        plant.acceleration(Q, QD, sat, fault),  # the plant applies sat(tau)
        plant.acceleration(Q, QD, weakened, (0.0,) * 3),
        rtol=1e-12,
    )
    # incipient: beta scales each actuator's lost torque
    spec = FaultSpec(
        shape="loss_of_effectiveness",
        magnitude=eta,
        profile="incipient",
        evolution_rate=(1.0, 1.0, 1.0),
        onset=0.0,
    ).validate()
    b = 1.0 - math.exp(-0.5)
    half = spec.acceleration(0.5, 0.0, Q, tau, limits)
    expected = -np.array(
        akb.solve_inertia(
            akb.inertia_terms(Q), tuple(b * e * x for e, x in zip(eta, sat, strict=False))
        )
    )
    np.testing.assert_allclose(half, expected, rtol=1e-12)


# --- validation ---------------------------------------------------------------------------

BAD = [
    ({"joints": (4,)}, "fault.joints"),
    ({"joints": (0, 2)}, "fault.joints"),
    ({"joints": ()}, "fault.joints"),
    ({"joints": (2, 2)}, "fault.joints"),
    ({"joints": (1.0,)}, "fault.joints"),
    ({"shape": "constant", "magnitude": (0.0, math.nan, 0.0)}, "fault.magnitude"),
    ({"shape": "constant", "magnitude": (0.0, math.inf, 0.0)}, "fault.magnitude"),
    ({"shape": "constant", "magnitude": (1.0, 2.0)}, "fault.magnitude"),
    ({"shape": "constant", "magnitude": (0.0, 2e3, 0.0)}, "fault.magnitude"),
    ({"frequency": (0.0, -1.0, 0.0)}, "fault.frequency"),
    ({"phase": (0.0, 0.0, math.inf)}, "fault.phase"),
    ({"evolution_rate": (1.0, -2.0, 1.0)}, "fault.evolution_rate"),
    ({"profile": "incipient", "evolution_rate": (1.0, 0.0, 1.0)}, "fault.evolution_rate"),
    ({"shape": "square"}, "fault.shape"),
    ({"shape": "none"}, "fault.shape"),
    ({"profile": "sudden"}, "fault.profile"),
    ({"onset": math.nan}, "fault.onset"),
    ({"shape": "loss_of_effectiveness", "magnitude": (0.0, 1.5, 0.0)}, "fault.magnitude"),
]


@pytest.mark.parametrize("fields, name", BAD)
def test_bad_requests_are_refused_naming_the_field_and_change_nothing(fields, name):
    inj = FaultInjector(max_fault=1000.0)
    good = FaultSpec(shape="constant", joints=(2,), magnitude=(0.0, 6.0, 0.0), onset=0.5)
    inj.arm(good, now=0.0)
    with pytest.raises(ValueError, match=name):
        inj.arm(FaultSpec(**fields), now=1.0)
    assert (inj.state, inj.spec, inj.onset) == (ARMED, good, 0.5)
    assert inj.acceleration(1.0, Q, QD, (0.0,) * 3) == (0.0, 6.0, 0.0)


def test_onset_in_the_past_is_refused_and_negative_means_now():
    inj = FaultInjector()
    with pytest.raises(ValueError, match="fault.onset"):
        inj.arm(FaultSpec(onset=2.0), now=3.0)
    assert inj.state == IDLE
    inj.arm(FaultSpec(shape="constant", magnitude=(1.0, 1.0, 1.0), onset=-1.0), now=3.0)
    assert (inj.state, inj.onset) == (ACTIVE, 3.0)
    inj.arm(FaultSpec(onset=3.0), now=3.0)  # exactly now: accepted, replaces
    assert (inj.state, inj.spec.shape) == (ACTIVE, "paper")


def test_clear_and_clear_with_nothing_to_clear():
    inj = FaultInjector()
    with pytest.raises(ValueError, match="nothing to clear"):
        inj.clear(0.0)
    inj.arm(FaultSpec(shape="constant", magnitude=(1.0, 2.0, 3.0)), now=1.0)
    assert inj.acceleration(1.1, Q, QD, (0.0,) * 3) == (1.0, 2.0, 3.0)
    inj.clear(1.2)
    assert (inj.state, inj.cleared_at) == (CLEARED, 1.2)
    assert inj.acceleration(1.3, Q, QD, (0.0,) * 3) == (0.0, 0.0, 0.0)
    assert inj.report()["cleared_s"] == "1.200000000"
    with pytest.raises(ValueError, match="nothing to clear"):
        inj.clear(1.4)


def test_check_field_normalises():
    assert check_field("joints", [3, 1]) == (1, 3)
    assert check_field("magnitude", [0, 6, 4]) == (0.0, 6.0, 4.0)
    assert check_field("onset", 10) == 10.0


def test_default_parameter_file_is_the_paper_case():
    path = Path(__file__).parents[2] / "src/fault_injector/config/injector.yaml"
    raw = load_node_parameters(path, "fault_injector")
    values = resolve(NODE_PARAMETERS + FAULT_PARAMETERS, raw)
    inj = FaultInjector(values["torque_limits"], values["max_fault"])
    inj.arm(spec_from_values(values), now=0.0)
    assert (inj.state, inj.onset, inj.spec.shape) == (ARMED, 10.0, "paper")
    assert inj.acceleration(11.0, Q, QD, (0.0,) * 3) == pytest.approx(
        (0.0, 6.0, 4 * math.sin(11.0))
    )
