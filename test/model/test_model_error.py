"""Model-error presets of the built-in plant (arm_model.model_error, puma_sim.plant).

``ideal`` is the nominal model itself; ``typical`` and ``hard`` draws stay within their
bounds and repeat per seed; a payload's gravity torque on the PUMA's joint 2 is its weight
times its lever arm; friction makes a released arm lose energy while the ideal one keeps
it; a Panda with ``typical`` runs closed loop; the compiled loop passes the friction as the
per-tick loop does; bad names and seeds are refused with one line."""

from pathlib import Path

import numpy as np
import pytest

from arm_model import dynamics as dyn
from arm_model import kernels as kn
from arm_model import model_error as me
from arm_model.robot import load_robot
from ftc_analysis import headless
from ftc_campaign import methods, sets
from puma_sim.plant import PlantParams, PumaPlant, params_from_values, plant_work, rk4_tick

G = 9.81


def test_ideal_is_the_nominal_model_itself():
    for robot in ("puma560_3dof", "panda"):
        t = me.true_dynamics(robot, "ideal", 5)
        assert t.model is dyn.load(robot) and t.friction is None and t.ideal
    assert isinstance(me.true_dynamics("puma560_3dof").model, dyn.ClosedFormDynamics)
    plant = PumaPlant(PlantParams())
    assert plant.model is dyn.load("puma560_3dof") and plant.friction is None


def test_puma_with_error_takes_the_generic_chain_and_no_error_gives_its_floats():
    """A zero-bound preset other than ideal: the URDF chain unperturbed (the AKB closed form's
    M to 1e-14; g to 0.0135 N m, the fit's)."""
    t = me.true_dynamics("puma560_3dof", me.ModelErrorPreset("none"), 0)
    assert isinstance(t.model, dyn.ChainDynamics)
    nominal = load_robot("puma560_3dof").model
    for f in ("mass", "mc", "inertia", "armature"):
        np.testing.assert_allclose(getattr(t.model.chain, f), getattr(nominal, f), atol=1e-15)
    q = np.array([0.3, -0.7, 1.1])
    akb = dyn.load("puma560_3dof")
    m_akb = dyn.mass_matrix_into(np.empty((3, 3)), akb, q)
    np.testing.assert_allclose(
        dyn.mass_matrix_into(np.empty((3, 3)), t.model, q), m_akb, atol=1e-12
    )
    np.testing.assert_array_equal(t.friction[:2], 0.0)


@pytest.mark.parametrize("robot", ["puma560_3dof", "panda", "ur5"])
@pytest.mark.parametrize("name", ["typical", "hard"])
def test_draws_stay_within_their_bounds_and_repeat_per_seed(robot, name):
    b, r = me.PRESETS[name], load_robot(robot)
    nom, n = r.model, r.n
    for seed in (0, 1, 12345):
        t = me.true_dynamics(robot, name, seed)
        d, c = t.draws, t.model.chain
        assert np.all(np.abs(d["mass"]) <= b.mass) and np.all(np.abs(d["com"]) <= b.com)
        assert np.all(np.abs(d["inertia"]) <= b.inertia)
        assert np.all(np.abs(d["armature"]) <= b.armature)
        m_ref = np.diag(kn.crba(nom, me.reference_pose(r)))
        assert np.all(
            (d["armature_added"] >= 0) & (d["armature_added"] <= b.armature_added * m_ref)
        )
        fv, fc, vs = t.friction
        assert np.all((fv >= 0) & (fv <= b.viscous * r.effort_limit))
        assert np.all((fc >= 0) & (fc <= b.coulomb * r.effort_limit))
        m_true = np.diag(kn.crba(t.model.chain, me.reference_pose(r)))
        np.testing.assert_array_equal(vs, np.maximum(me.SMOOTHING_SPEED, fc * 1e-3 / m_true))
        assert me.stiffness(t, r, 1e-3) < 2.0
        assert 0 <= d["payload_mass"] <= b.payload * nom.mass.sum()
        assert np.all(np.abs(d["payload_com"]) <= b.payload_com)
        # the chain is the draws applied: masses (payload on the last), COMs, armature
        np.testing.assert_allclose(c.mass[:-1] / nom.mass[:-1] - 1.0, d["mass"][:-1], atol=1e-12)
        np.testing.assert_allclose(
            c.mass[-1], nom.mass[-1] * (1 + d["mass"][-1]) + d["payload_mass"], rtol=1e-12
        )
        com = c.mc[:-1] / c.mass[:-1, None] - nom.mc[:-1] / nom.mass[:-1, None]
        np.testing.assert_allclose(com, d["com"][:-1], atol=1e-12)
        want = nom.armature * (1 + d["armature"]) + d["armature_added"]
        np.testing.assert_allclose(c.armature, want, rtol=1e-12)
        for i in range(n):  # physical: inertia about the COM positive definite
            ci = c.mc[i] / c.mass[i]
            ic = c.inertia[i] - c.mass[i] * (ci @ ci * np.eye(3) - np.outer(ci, ci))
            assert np.linalg.eigvalsh(ic).min() > 0.0
        again = me.true_dynamics(robot, name, seed)
        for k in ("mass", "mc", "inertia", "armature"):
            np.testing.assert_array_equal(getattr(again.model.chain, k), getattr(c, k))
        np.testing.assert_array_equal(again.friction, t.friction)
    other = me.true_dynamics(robot, name, 1)
    assert not np.array_equal(
        other.model.chain.mass, me.true_dynamics(robot, name, 0).model.chain.mass
    )
    assert not np.array_equal(other.friction, me.true_dynamics(robot, name, 0).friction)


def test_payload_raises_the_puma_joint_2_gravity_torque_by_its_weight_times_its_lever():
    """A payload alone (at the wrist centre, the tip frame): Δg = -J_p^T m g, and at q = 0 the
    lever arms of AKB's a2 = 0.4318 m and a3 = -0.0203 m: Δg2 = -m g (a2 + a3)."""
    r = load_robot("puma560_3dof")
    t = me.true_dynamics(r, me.ModelErrorPreset("payload", payload=0.2), 3)
    m = t.draws["payload_mass"]
    assert m > 1.0  # kg, a payload to see
    dg0 = kn.gravity(t.model.chain, np.zeros(3)) - kn.gravity(r.model, np.zeros(3))
    np.testing.assert_allclose(dg0, [0.0, -m * G * (0.4318 - 0.0203), m * G * 0.0203], atol=1e-9)
    for q in (np.array([0.3, -0.7, 1.1]), np.array([1.0, 0.5, -2.0])):
        dg = kn.gravity(t.model.chain, q) - kn.gravity(r.model, q)
        p = kn.forward_kinematics(r.model, q)[-1, :3, 3]  # the wrist centre, base frame
        rot, pos = kn.body_placements(r.model, q)
        weight = np.array([0.0, 0.0, -m * G])
        for i in range(3):
            axis = rot[i] @ r.model.axis[i]
            assert dg[i] == pytest.approx(-np.cross(axis, p - pos[i]) @ weight, abs=1e-9)
        assert abs(dg[1]) > 1.0  # N m


def energy(chain, q, qd) -> float:
    """0.5 qd^T M qd + the potential energy of the links (J), from the chain's kinematics."""
    rot, pos = kn.body_placements(chain, q)
    v = 0.0
    for i in range(q.shape[0]):
        c = pos[i] + rot[i] @ (chain.mc[i] / chain.mass[i])
        v -= chain.mass[i] * (chain.gravity @ c)
    return 0.5 * qd @ kn.crba(chain, q) @ qd + v


def release(true, seconds=1.0):
    """The energy per tick of the arm released at rest, zero torque, no eq. 27 term."""
    model, n = true.model, true.model.chain.mass.shape[0]
    q, qd = np.array([0.0, 0.8, -0.5, 0.3, 0.6, 0.0][:n]), np.zeros(n)
    z, work = np.zeros(n), plant_work(n)
    out = [energy(model.chain, q, qd)]
    for _ in range(int(seconds * 1000)):
        rk4_tick(model, q, qd, z, z, 1e-4, 10, 0.0, *work, true.friction)
        out.append(energy(model.chain, q, qd))
    return np.array(out), qd


def test_friction_makes_a_released_arm_lose_energy_the_ideal_one_keeps_it():
    ideal = me.true_dynamics("puma560", "ideal")
    e, qd = release(ideal)
    assert np.abs(qd).max() > 1.0  # it swings
    assert np.abs(e - e[0]).max() < 1e-6 * (e.max() - e.min() + 1.0)
    rub = me.true_dynamics("puma560", me.ModelErrorPreset("friction", viscous=0.02, coulomb=0.02))
    ef, _ = release(rub)
    assert np.all(np.diff(ef) <= 1e-9)  # monotonic, to the RK4's rounding
    assert ef[-1] < ef[0] - 1.0  # J lost


def test_plant_tick_with_friction_is_rk4_on_the_true_dynamics_plus_friction():
    """One tick of the compiled RK4 against an RK4 written here on arm_model.forward_dynamics
    of the perturbed chain, with eq. 27 and Fv qd + Fc tanh(qd / v_s)."""
    t = me.true_dynamics("ur5", "typical", 4)
    r = load_robot("ur5")
    u, c = r.uncertainty, t.model.chain
    fv, fc, vs = t.friction
    q, qd = 0.3 * np.sin(np.arange(6) + 1.0), 0.5 * np.cos(np.arange(6))
    tau, fault = np.linspace(-5.0, 5.0, 6), np.zeros(6)

    def f(q, v):
        extra = (
            u.viscous * v + u.amplitude * np.sin(u.frequency * q) + fv * v + fc * np.tanh(v / vs)
        )
        return v, kn.forward_dynamics(c, q, v, tau - extra)

    h, qa, va = 1e-4, q.copy(), qd.copy()
    for _ in range(10):
        k1 = f(qa, va)
        k2 = f(qa + h / 2 * k1[0], va + h / 2 * k1[1])
        k3 = f(qa + h / 2 * k2[0], va + h / 2 * k2[1])
        k4 = f(qa + h * k3[0], va + h * k3[1])
        qa = qa + h / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
        va = va + h / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
    qb, vb = q.copy(), qd.copy()
    rk4_tick(t.model, qb, vb, tau, fault, h, 10, 1.0, *plant_work(6), t.friction)
    np.testing.assert_allclose(qb, qa, atol=1e-12)
    np.testing.assert_allclose(vb, va, atol=1e-10)
    rk4_tick(t.model, q, qd, tau, fault, h, 10, 1.0, *plant_work(6))  # no friction: other
    assert np.abs(qd - vb).max() > 1e-6


def test_panda_with_typical_runs_one_second_closed_loop_without_divergence():
    sc = headless.Scenario.load(
        headless.scenario_for("panda"),
        {"puma_sim": {"model_error": "typical", "model_error_seed": 7, "duration": 1.0}},
    )
    s = headless.run(sc)
    assert not s.info["diverged"] and s.info["ticks"] == 1000
    assert np.all(np.isfinite(s.q)) and np.abs(s.q_ref - s.q).max() < 0.5
    nominal = headless.run(headless.Scenario.load(headless.scenario_for("panda"), {
        "puma_sim": {"duration": 1.0}}))  # fmt: skip
    assert not np.array_equal(nominal.q, s.q)  # the error reaches the plant


def test_compiled_loop_passes_the_friction_as_the_per_tick_loop():
    sc = headless.Scenario.load(
        None, {"puma_sim": {"model_error": "hard", "model_error_seed": 2, "duration": 0.3}}
    )
    a, b = headless.run(sc), headless.run(sc, compiled=False)
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(a.tau, b.tau)
    nominal = headless.run(headless.Scenario.load(None, {"puma_sim": {"duration": 0.3}}))
    assert np.abs(nominal.q - a.q).max() > 1e-6


@pytest.mark.parametrize(
    "values, message",
    [
        ({"model_error": "worst"}, "model_error must be one of ideal, typical, hard, got 'worst'"),
        ({"model_error_seed": 1.5}, "model_error_seed must be an integer, got 1.5"),
        ({"model_error_seed": True}, "model_error_seed must be an integer"),
        ({"model_error_seed": -1}, "model_error_seed must be in [0, 2147483647], got -1"),
        (
            {"model_error": "typical", "plant": "mujoco"},
            "model_error 'typical' needs plant builtin",
        ),
    ],
)
def test_bad_model_error_is_refused_with_one_line(values, message):
    with pytest.raises(ValueError) as err:
        PumaPlant(PlantParams(**values))
    assert message in str(err.value) and "\n" not in str(err.value)


def test_friction_too_stiff_for_the_rk4_step_is_refused():
    """hard on the Panda's wrist: h (Fv + Fc / v_s) / M_77 at most 1.08 at 1 ms (v_s sized for
    it), over 5 at a 5 ms step."""
    r = load_robot("panda")
    values = {"robot": "panda", "torque_limits": r.effort_limit.tolist(), "q0": [0.0] * 7,
              "qd0": [0.0] * 7, "encoder_gear_ratio": [1.0] * 7, "mujoco_armature": [0.0] * 7,
              "mujoco_damping": [0.0] * 7, "mujoco_frictionloss": [0.0] * 7,
              "model_error": "hard", "model_error_seed": 1}  # fmt: skip
    PumaPlant(params_from_values(dict(values, internal_step=1e-3)))
    with pytest.raises(ValueError, match="the friction is too stiff for internal_step 0.005 s"):
        PumaPlant(params_from_values(dict(values, rate=200.0, internal_step=5e-3)))


def test_node_parameters_refuse_an_unknown_preset_and_a_non_integer_seed():
    with pytest.raises(ValueError, match="model_error"):
        params_from_values({"model_error": "worst"})
    with pytest.raises(ValueError, match="model_error_seed"):
        params_from_values({"model_error_seed": "seven"})
    assert params_from_values({"model_error": "hard", "model_error_seed": 9}).model_error == "hard"


def test_campaign_axis_model_error():
    doc = {
        "name": "me",
        "sensors": {"ideal": {"class": "noise_free"}},
        "trajectories": {"paper": {"amplitude": [0.6, 0.4, 0.3], "frequency": [0.1, 0.2, 0.3]}},
        "groups": [{"name": "g", "fault_class": ["constant"], "joints": [[1]],
                    "magnitude": [5.0], "model_error": ["ideal", "typical", "hard"]}],
    }  # fmt: skip
    s = sets.parse(doc)
    assert [r.model_error for r in s.runs] == ["ideal", "typical", "hard"]
    assert (
        s.runs[0].model_error_seed == 0
        and s.runs[1].model_error_seed != s.runs[2].model_error_seed
    )
    # calibration runs per model error (the momentum thresholds of each), ideal's first and
    # as a set without the axis has them; a preset's runs each their own draw
    cal = {e: [r for r in s.calibration if r.model_error == e] for e in me.PRESET_NAMES}
    assert [len(c) for c in cal.values()] == [s.calibration_runs] * 3
    assert [r.run_id for r in cal["hard"]] == [f"calibration-hard-ideal-{c:03d}" for c in range(2)]
    assert len({r.model_error_seed for r in cal["typical"] + cal["hard"]}) == 4
    del doc["groups"][0]["model_error"]
    plain_set = sets.parse(doc)
    plain = plain_set.runs[0]
    assert plain.model_error == "ideal" and plain.noise_seed == s.runs[0].noise_seed
    assert [r.run_id for r in plain_set.calibration] == [r.run_id for r in cal["ideal"]]
    assert methods.threshold_key("puma560_3dof", "enc18", "typical") == "enc18@typical"
    assert methods.threshold_key("ur5", "enc18", "ideal") == "ur5/enc18"
    doc["groups"][0]["model_error"] = ["worst"]
    with pytest.raises(sets.SetError, match=r"groups\[0\].model_error\[0\]: must be one of ideal"):
        sets.parse(doc)


def test_fit_diagnosis_over_a_preset_writes_a_design_with_step_units(tmp_path, capsys):
    """``--model-error typical``: each run's plant another draw; the design file beside the
    weights names them, the hidden units (one step unit per joint added) and the bounds."""
    import yaml

    from ftc_analysis import fit_diagnosis

    out = tmp_path / "w.npz"
    argv = ["--robot", "puma560_3dof", "--model-error", "typical", "--runs", "2",
            "--hold-out", "1", "--duration", "2", "--hidden", "10", "--step-speed", "0.01",
            "--out", str(out)]  # fmt: skip
    assert fit_diagnosis.main(argv) == 0
    design = yaml.safe_load(out.with_suffix(".yaml").read_text())
    assert design["weights_file"] == "w.npz" and design["hidden"] == 13
    assert len(design["diag_model_bound"]) == 3 and min(design["diag_model_bound"]) > 0.0
    with np.load(out) as w:
        V = w["V"]
    assert V.shape == (13, 10)
    # the step units: one per joint, on its velocity input alone, no bias
    assert np.count_nonzero(V[10:]) == 3 and np.all(np.diag(V[10:, 3:6]) > 0.0)
    assert fit_diagnosis.main(["--robot", "puma560_3dof", "--model-error", "nope"]) == 2
    assert "ideal, typical, hard" in capsys.readouterr().err


def test_campaign_robust_takes_the_shipped_design_for_its_preset_only():
    from ftc_analysis.fit_diagnosis import load_design

    design = load_design("puma560_3dof", "typical")
    assert design is not None and Path(design["weights_file"]).is_file()
    s = sets.load("model_error")
    typ = next(r for r in s.runs if r.model_error == "typical")
    ideal = next(r for r in s.runs if r.model_error == "ideal")
    ov = methods.robust_overrides(typ)
    assert ov["weights_file"] == design["weights_file"]
    assert ov["diag_model_bound"] == design["diag_model_bound"]
    assert "weights_file" not in methods.robust_overrides(ideal)
    assert load_design("puma560_3dof", "hard") is None  # none ships: the nominal design


def test_run_scenario_takes_the_preset_s_design_for_the_robust_method(tmp_path):
    """``run_scenario --model-error typical``: the observers get the shipped design of the
    preset (its weights and bounds); not with ``--set ftc_observers.method=paper`` nor for
    the nominal plant."""
    from ftc_analysis.fit_diagnosis import load_design
    from ftc_bringup import run_scenario as rs
    from ftc_bringup.phases import GraphRun

    def design(*argv):
        run = GraphRun(rs.parse_args(["--results", str(tmp_path), *argv]))
        return run.design_for({})

    shipped = load_design("puma560_3dof", "typical")
    assert shipped is not None and design("--model-error", "typical") == shipped
    assert design("--model-error", "typical", "--set", "ftc_observers.method=paper") == {}
    assert design("--model-error", "ideal") == {} and design() == {}


def test_fit_diagnosis_identifies_one_arm_on_its_own_with_amplitudes_per_joint(
    tmp_path, monkeypatch, capsys
):
    """``--model-error-seed S``: every fit and hold-out run on the one draw S (an arm
    identified on its own); ``--amplitude A1,A2,A3``: each joint's references within its own."""
    from ftc_analysis import fit_diagnosis

    seen = []
    real_run = fit_diagnosis.hl.run

    def spy(sc, *args, **kw):
        seen.append((sc.plant["model_error_seed"], sc.controller["traj_amplitude"]))
        return real_run(sc, *args, **kw)

    monkeypatch.setattr(fit_diagnosis.hl, "run", spy)
    argv = ["--robot", "puma560_3dof", "--model-error", "typical", "--model-error-seed", "4",
            "--runs", "2", "--hold-out", "2", "--duration", "1.5", "--hidden", "10",
            "--amplitude", "0.8,0.3,0.2", "--out", str(tmp_path / "w.npz")]  # fmt: skip
    assert fit_diagnosis.main(argv) == 0
    assert [s for s, _ in seen] == [4, 4, 4, 4]
    amps = np.abs([a for _, a in seen])
    assert np.all(amps <= [0.8, 0.3, 0.2]) and np.all(amps >= 0.1 - 1e-12)
    assert "--model-error-seed 4" in (tmp_path / "w.yaml").read_text()
    capsys.readouterr()
    assert fit_diagnosis.main(["--robot", "puma560_3dof", "--model-error-seed", "4"]) == 2
    assert "needs --model-error" in capsys.readouterr().err
    assert fit_diagnosis.main(["--robot", "puma560_3dof", "--amplitude", "0.5,0.5"]) == 2
    assert "give one value or 3" in capsys.readouterr().err
