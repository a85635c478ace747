"""The AKB PUMA 560 model against the reference values and its physical properties."""

import numpy as np
import pytest

from puma560_model import akb_model as akb

# Reference values of M(q), G(q) and V_m(q, qd) qd at qd = [1, 1, 1] from AKB's closed-form
# terms (rounded).
REFERENCE = [
    (
        [0.0, 0.0, 0.0],
        [[3.928, -0.110631, -0.134431], [6.7735, 0.3245], [1.1625]],
        [0.0, -36.951, 0.249],
        [2.11077, 0.76429, -0.73577],
    ),
    (
        [0.3, 0.5, -0.4],
        [[3.673891, 0.217552, -0.134138], [6.484544, 0.180022], [1.1625]],
        [0.0, -32.75471, -0.59765],
        [0.82347, 1.26933, -0.68572],
    ),
    (
        [0.0, -np.pi / 2, np.pi / 2],
        [[2.57, -0.824431, -0.134431], [7.54198, 0.70874], [1.1625]],
        [0.0, -0.771, 0.249],
        [-0.04199, 0.04761, -0.00029],
    ),
]


@pytest.mark.parametrize("q, m_upper, g, v", REFERENCE)
def test_reference_values(q, m_upper, g, v):
    m = akb.inertia_matrix(q)
    upper = [m[0, 0:3], m[1, 1:3], m[2, 2:3]]
    for row, ref in zip(upper, m_upper, strict=False):
        np.testing.assert_allclose(row, ref, atol=1e-5)
    np.testing.assert_allclose(akb.gravity_torque(q), g, atol=1e-5)
    np.testing.assert_allclose(akb.velocity_torque(q, [1.0, 1.0, 1.0]), v, atol=1e-5)


def test_inertia_symmetric_positive_definite_at_random_poses():
    rng = np.random.default_rng(1)
    for q in rng.uniform(-np.pi, np.pi, size=(1000, 3)):
        m = akb.inertia_matrix(q)
        assert np.array_equal(m, m.T)
        assert np.linalg.eigvalsh(m).min() > 0.0


def christoffel_torque(q, qd, eps=1e-6):
    """V_m(q, qd) qd from Christoffel symbols of a finite-difference dM/dq (not from B, C)."""
    dm = np.empty((3, 3, 3))  # dm[k] = dM/dq_k
    for k in range(3):
        e = np.zeros(3)
        e[k] = eps
        dm[k] = (akb.inertia_matrix(q + e) - akb.inertia_matrix(q - e)) / (2 * eps)
    out = np.zeros(3)
    for i in range(3):
        for j in range(3):
            for k in range(3):
                out[i] += 0.5 * (dm[k][i, j] + dm[j][i, k] - dm[i][j, k]) * qd[j] * qd[k]
    return out


def test_velocity_terms_are_christoffel_symbols_of_inertia():
    rng = np.random.default_rng(2)
    for _ in range(50):
        q, qd = rng.uniform(-np.pi, np.pi, 3), rng.uniform(-2, 2, 3)
        np.testing.assert_allclose(
            akb.velocity_torque(q, qd), christoffel_torque(q, qd), atol=1e-7
        )


def test_gravity_is_gradient_of_potential():
    rng = np.random.default_rng(3)
    eps = 1e-6
    for q in rng.uniform(-np.pi, np.pi, size=(50, 3)):
        grad = [
            (akb.potential_energy(q + e) - akb.potential_energy(q - e)) / (2 * eps)
            for e in np.eye(3) * eps
        ]
        np.testing.assert_allclose(akb.gravity_torque(q), grad, atol=1e-7)


def test_matrix_form_matches_hot_path():
    q, qd = np.array([0.2, -0.7, 1.1]), np.array([0.5, -1.5, 2.0])
    pairs = np.array([qd[0] * qd[1], qd[0] * qd[2], qd[1] * qd[2]])
    v = akb.coriolis_matrix(q) @ pairs + akb.centrifugal_matrix(q) @ qd**2
    np.testing.assert_allclose(v, akb.velocity_torque(q, qd), rtol=1e-13)
    tau = np.array([10.0, -20.0, 5.0])
    expected = np.linalg.solve(akb.inertia_matrix(q), tau - v - akb.gravity_torque(q))
    np.testing.assert_allclose(akb.nominal_acceleration(q, qd, tau), expected, rtol=1e-12)


def _rk4_energy_run(torque_of_q, seconds=5.0, h=1e-4):
    q, qd = np.array([0.3, 0.5, -0.4]), np.array([1.0, -0.8, 1.2])

    def f(q, qd):
        return np.array(akb.nominal_acceleration(q, qd, torque_of_q(q)))

    energies = []
    for _ in range(int(round(seconds / h))):
        k1v, k1a = qd, f(q, qd)
        k2v, k2a = qd + 0.5 * h * k1a, f(q + 0.5 * h * k1v, qd + 0.5 * h * k1a)
        k3v, k3a = qd + 0.5 * h * k2a, f(q + 0.5 * h * k2v, qd + 0.5 * h * k2a)
        k4v, k4a = qd + h * k3a, f(q + h * k3v, qd + h * k3a)
        q = q + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
        qd = qd + h / 6 * (k1a + 2 * k2a + 2 * k3a + k4a)
        energies.append((akb.kinetic_energy(q, qd), akb.potential_energy(q)))
    return np.array(energies)


def test_kinetic_energy_constant_under_gravity_compensation():
    e = _rk4_energy_run(akb.gravity_torque, seconds=5.0)
    ke = e[:, 0]
    assert np.abs(ke - ke[0]).max() / ke[0] < 1e-6


def test_total_energy_constant_with_zero_torque():
    from puma_sim.plant import PlantParams, PumaPlant

    # The plant itself (tau = 0 is exactly constant over a tick, so ZOH changes nothing).
    plant = PumaPlant(
        PlantParams(uncertainty_scale=0.0, q0=(0.3, 0.5, -0.4), qd0=(1.0, -0.8, 1.2))
    )
    e0 = akb.kinetic_energy(plant.q, plant.qd) + akb.potential_energy(plant.q)
    drift = 0.0
    for _ in range(5000):
        plant.step((0.0, 0.0, 0.0))
        e = akb.kinetic_energy(plant.q, plant.qd) + akb.potential_energy(plant.q)
        drift = max(drift, abs(e - e0))
    scale = max(abs(e0), akb.kinetic_energy(plant.params.q0, plant.params.qd0))
    assert drift / scale < 1e-6
