"""The MuJoCo plant (puma_sim.mujoco_plant): agreement with arm_model and the AKB plant, the
extra terms' physics, faults, the wiring into PumaPlant, and its one-line refusals."""

import numpy as np
import pytest

from arm_model import crba, gravity, load_robot
from puma_sim import mujoco_plant as mp
from puma_sim.plant import PlantParams, PumaPlant, params_from_values

PANDA_READY = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]


@pytest.mark.parametrize("name, q0", [("puma560_3dof", None), ("panda", PANDA_READY)])
def test_ideal_mujoco_equals_rk4_of_arm_model(name, q0):
    # Measured (python -m puma_sim.mujoco_plant): <= 4e-16 rad, 3.4e-15 rad/s over 2 s.
    eq, ev = mp.agreement(load_robot(name), 2.0, q0=q0)
    assert eq < 1e-12 and ev < 1e-12


def test_ideal_puma_open_loop_equals_rk4_of_arm_model():
    # The PUMA under the open-loop profile swings through 2 s: 7.5e-15 rad, 1.8e-14 rad/s.
    eq, ev = mp.agreement(load_robot("puma560_3dof"), 2.0, feedback=False)
    assert eq < 1e-12 and ev < 1e-12


def test_uncertainty_and_fault_against_the_per_stage_reference():
    robot = load_robot("puma560_3dof")
    # The uncertainty's position term held per substep (midpoint): measured 4.3e-11 rad,
    # 1.7e-10 rad/s; evaluated at the substep's start instead it was 4.7e-5 rad.
    eq, ev = mp.agreement(robot, 2.0, uncertainty_scale=1.0)
    assert eq < 1e-9 and ev < 1e-8
    eq, ev = mp.agreement(robot, 1.0, fault=(1.0, -2.0, 3.0))
    assert eq < 1e-12 and ev < 1e-12


def test_mujoco_against_the_builtin_akb_plant():
    # arm_model's puma560_3dof has AKB's M(q) exactly but its g(q) differs by up to
    # 0.0135 N m (AKB's rounded constants admit no rigid body matching both): measured over
    # 2 s 7.2e-5 rad, 1.3e-4 rad/s; with eq. 27 6.6e-5, 1.1e-4; under the paper's fault
    # (the torque M(q_k) a_f held over a tick) 3.3e-4 rad, 7.0e-4 rad/s.
    eq, ev = mp.builtin_difference(2.0)
    assert 1e-6 < eq < 1.5e-4 and ev < 3e-4
    eq, ev = mp.builtin_difference(2.0, uncertainty_scale=1.0)
    assert 1e-6 < eq < 1.5e-4 and ev < 3e-4
    eq, ev = mp.builtin_difference(2.0, fault=(0.0, 6.0, 4.0))
    assert eq < 7e-4 and ev < 1.5e-3


def test_the_gravity_difference_is_the_documented_one():
    robot = load_robot("puma560_3dof")
    plant = mp.MujocoPlant(robot)
    m, d = plant.model, plant.data
    import mujoco

    worst = 0.0
    rng = np.random.default_rng(1)
    for _ in range(50):
        q = rng.uniform(-np.pi, np.pi, 3)
        d.qpos[:], d.qvel[:] = q, 0.0
        mujoco.mj_forward(m, d)
        worst = max(worst, float(np.max(np.abs(d.qfrc_bias - gravity(robot.model, q)))))
    assert worst < 1e-12  # MuJoCo's gravity is arm_model's; AKB's differs as the README says


def test_damping_dissipates_energy_at_the_rate_qd_D_qd():
    robot = load_robot("puma560_3dof")
    damp = np.array([2.0, 3.0, 1.5])
    plant = mp.MujocoPlant(robot, damping=damp, qd0=[1.0, -0.5, 2.0], q0=[0.0, 0.3, -0.2])
    m, d = plant.model, plant.data
    import mujoco

    m.opt.enableflags |= int(mujoco.mjtEnableBit.mjENBL_ENERGY)

    def energy():
        mujoco.mj_forward(m, d)
        return float(d.energy[0] + d.energy[1])

    e0, lost = energy(), 0.0
    for _ in range(200):  # 0.2 s
        qd0 = np.array(plant.qd)
        plant.step(np.zeros(3))
        qd1 = np.array(plant.qd)
        # trapezoid of qd^T D qd over the 1 ms tick
        lost += 0.5e-3 * (qd0 @ (damp * qd0) + qd1 @ (damp * qd1))
    e1 = energy()
    assert lost > 0.1
    assert abs((e0 - e1) - lost) < 2e-3 * lost
    ideal = mp.MujocoPlant(robot, qd0=[1.0, -0.5, 2.0], q0=[0.0, 0.3, -0.2])
    ideal.model.opt.enableflags |= int(mujoco.mjtEnableBit.mjENBL_ENERGY)
    mujoco.mj_forward(ideal.model, ideal.data)
    f0 = float(sum(ideal.data.energy))
    for _ in range(200):
        ideal.step(np.zeros(3))
    mujoco.mj_forward(ideal.model, ideal.data)
    assert abs(float(sum(ideal.data.energy)) - f0) < 1e-8 * abs(f0) + 1e-9


def test_frictionloss_holds_the_arm_under_a_torque_below_it():
    robot = load_robot("puma560_3dof")
    q0 = np.array([0.2, -0.4, 0.5])
    g = gravity(robot.model, q0)
    extra = np.array([3.0, -4.0, 2.0])  # N m beyond gravity, below the friction of 5 N m
    held = mp.MujocoPlant(robot, q0=q0, frictionloss=[5.0, 5.0, 5.0])
    free = mp.MujocoPlant(robot, q0=q0)
    for _ in range(500):
        held.step(g + extra)
        free.step(g + extra)
    assert np.max(np.abs(np.array(held.q) - q0)) < 1e-3  # soft constraint: a slow creep
    assert np.max(np.abs(np.array(free.q) - q0)) > 0.05
    above = mp.MujocoPlant(robot, q0=q0, frictionloss=[1.0, 1.0, 1.0])
    for _ in range(500):
        above.step(g + extra)
    assert np.max(np.abs(np.array(above.q) - q0)) > 0.02


def test_armature_adds_to_the_mass_matrix_and_limits_hold():
    robot = load_robot("panda")
    extra = np.arange(1.0, 8.0) * 0.1
    q = np.array(PANDA_READY)
    plant = mp.MujocoPlant(robot, q0=q, armature=extra)
    np.testing.assert_allclose(
        plant.mass_matrix(), crba(robot.model, q) + np.diag(extra), 0, 1e-12
    )
    # Joint 4 of the Panda: upper limit -0.0698 rad; pushed up by 20 N m beyond gravity.
    tau = gravity(robot.model, q)
    tau[3] += 20.0
    limited = mp.MujocoPlant(robot, q0=q, joint_limits=True)
    free = mp.MujocoPlant(robot, q0=q)
    for _ in range(1500):
        limited.step(tau)
        free.step(tau)
    assert free.q[3] > robot.upper[3] + 0.5
    assert limited.q[3] < robot.upper[3] + 0.02


def test_pumaplant_with_mujoco_keeps_its_interface():
    p = PumaPlant(PlantParams(plant="mujoco", uncertainty_scale=0.0, quantization=1e-3))
    b = PumaPlant(PlantParams(uncertainty_scale=0.0, quantization=1e-3))
    for k in range(50):
        tau = (500.0, 10.0 * np.sin(k * 1e-2), -5.0)
        p.step(tau, (0.0, 1.0, 0.0))
        b.step(tau, (0.0, 1.0, 0.0))
    assert p.time == b.time and p.k == 50
    assert p.saturated == b.saturated == (True, False, False)
    assert p.applied_torque == b.applied_torque
    assert 0.0 < np.max(np.abs(np.subtract(p.q, b.q))) < 1e-4
    y = p.measure()
    assert all(abs(round(v / 1e-3) * 1e-3 - v) < 1e-15 for v in y)
    assert params_from_values({"plant": "mujoco"}).plant == "mujoco"
    with pytest.raises(ValueError, match="plant must be one of builtin, mujoco"):
        PumaPlant(PlantParams(plant="bullet"))
    with pytest.raises(ValueError, match="mujoco_damping must be 3 finite numbers >= 0"):
        PumaPlant(PlantParams(plant="mujoco", mujoco_damping=(0.0, -1.0, 0.0)))


def test_measurement_is_the_builtin_plants_per_joint():
    r = np.array([1e-3, 0.0, 2e-3, 5e-4, 0.0, 1e-2, 3e-3])
    q = np.linspace(-1.0, 1.0, 7) + 1.234e-4
    z = np.linspace(-2.0, 2.0, 7)
    y = mp.measure_n(q, 1e-3, z, r)
    expect = [
        (np.rint(v / ri) * ri if ri > 0 else v) for v, ri in zip(q + 1e-3 * z, r, strict=True)
    ]
    assert y == tuple(float(v) for v in expect)


def test_one_line_errors(monkeypatch):
    import dataclasses
    import re

    import mujoco

    robot = load_robot("puma560_3dof")
    bad = robot.urdf_xml.replace("<robot", "<robot><broken", 1)
    broken = dataclasses.replace(robot, urdf_xml=bad)  # the Robot is frozen: a copy
    with pytest.raises(mp.MujocoPlantError) as e:
        mp.MujocoPlant(broken)
    assert "\n" not in str(e.value) and "MuJoCo: XML parse error" in str(e.value)
    # A body MuJoCo does not compile (arm_model would refuse it first): MuJoCo's own message.
    tiny = re.sub(r'(ixx|iyy|izz)="[^"]*"', r'\1="0"', robot.urdf_xml)
    with pytest.raises(mp.MujocoPlantError) as e:
        mp.build_model(dataclasses.replace(robot, urdf_xml=tiny), 1e-4)
    message = str(e.value)
    assert "\n" not in message and "puma560_3dof (" in message
    assert "MuJoCo: Error: error 'inertia must have positive eigenvalues'" in message
    monkeypatch.setattr(mujoco, "__version__", "3.9.9")
    with pytest.raises(mp.MujocoPlantError, match=r"needs mujoco==4.0.0 .*found 3.9.9$"):
        PumaPlant(PlantParams(plant="mujoco"))


def test_the_builtin_plant_does_not_import_mujoco():
    import subprocess
    import sys

    code = (
        "import sys; from puma_sim.plant import PumaPlant, PlantParams; PumaPlant(PlantParams());"
        "print('mujoco' in sys.modules, 'arm_model' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "True"]  # arm_model: the plant's model


def test_graph_with_the_mujoco_plant_is_its_headless_run(ros_env, tmp_path):
    """``run_scenario --plant mujoco``: the bag says which plant ran, and every series is the
    headless run's (which takes the per-tick loop for MuJoCo), bit for bit."""
    from ftc_analysis.analyze import COMPARED, compare_headless
    from ftc_analysis.bag_series import scenario_of_bag, series_from_bag

    from rosutil import record_run

    _, out = record_run(tmp_path, "mj", 1.5, 1.0, ("--plant", "mujoco", "--no-analysis"))
    assert "plant mujoco" in out.stdout.splitlines()[0], out.stdout
    bag = tmp_path / "bags" / "mj"
    s = series_from_bag(bag)
    assert s.info["plant"] == "mujoco"
    recorded = tmp_path / "recorded.yaml"
    recorded.write_text(scenario_of_bag(bag)[0])
    diff = compare_headless(s, recorded)
    assert diff["ticks_compared"] == 1500
    assert {k: v for k, v in diff.items() if k != "ticks_compared"} == dict.fromkeys(COMPARED, 0.0)
