"""The diagnosis methods compared, and one run of a campaign scored by each.

:data:`METHODS` maps a method name to how it is obtained:

* ``robust``: the project's default diagnosis (``ftc_observers`` README: an extended-state
  observer tuned to the sensor's noise, a pretrained NN, noise-model thresholds armed from
  start-up, actuator-space isolation), designed for the run's sensor (its noise std and
  resolution, as a datasheet gives them), **in its own closed loop**: the controller
  applies its estimates, so its runs are the same scenarios (same y noise draws, fault,
  trajectory) but not the same trajectories as the ``paper_implicit`` loop.  It alarms on
  either view; a torque fault is isolated on its actuator-space flags, an acceleration
  fault on its joint flags.
* ``paper_implicit``: the paper's method (``method: paper``: super-twisting observer and
  EOI of eq. 15-23, NN learnt in the run, thresholds calibrated on a fault-free window,
  ``FaultDiagnoser``) with the project's set-valued (implicit) super-twisting step,
  inside the closed loop (:data:`LOOP_OBSERVER`): the alarms are the ones its own
  diagnosis raised in the loop.
* ``paper_explicit``: the paper's diagnosis as printed — the same pipeline with the
  parameter overrides below (explicit Euler super-twisting, a = 0.002 s), **replayed**
  over the recorded measurement y and torque τ of the ``paper_implicit`` loop.  The paper
  gives no threshold rule (it reads detection off its Fig. 4): its φ̂ is judged by the
  project's ``FaultDiagnoser`` with the scenario's calibration parameters.
* ``momentum``: the generalized-momentum residual (:mod:`ftc_campaign.momentum`) fed by
  the ``paper_implicit`` loop's y, x̂2 and τ, with thresholds from held-out fault-free
  runs of the same sensor: the method a practitioner picks without a dynamic observer.
* ``momentum_tuned``: the same residual given what the robust method has, as a
  practitioner would set it up: the robust loop's velocity x̂2 (its extended-state
  observer tuned to the sensor: the best velocity the project has for it, see
  ``velocity_rmse_robust`` beside ``velocity_rmse_loop`` in the rows), the robust
  method's learnt uncertainty M(y) Δ̂ in its nominal model (its NN: the friction-like
  term of eq. 27, and a model error's, where the robust design identified one), and its
  gain K_I chosen per arm, sensor, model error and plant from :data:`TUNED_GAINS` on the
  held-out fault-free calibration runs (:func:`tuned_momentum`), with thresholds from the
  same runs and the same rule as ``momentum``.  It scores the robust method's loop.

Same runs, and where that holds: in mode ``ftc`` the controller applies φ̂ of the *loop's*
observer whatever any diagnosis says, so a diagnoser that only reads the loop's series
(``paper_implicit``'s thresholding, ``momentum``) scores exactly the run the graph would
make with ``method: paper``.  A method that changes the observer itself
(``paper_explicit``: another STO discretisation) would, run in the loop, feed the
controller another x̂2 and φ̂ and so change the trajectory; its replay is open-loop on the
loop's y and τ: the same measurements, but not the run in which its own estimates would
have been compensated.  The numbers for ``paper_explicit`` are therefore those of its
diagnosis on identical sensor data, not of its closed loop.

Every run is of its spec's arm (``spec.robot``): its base is that arm's shipped scenario
file (:func:`ftc_analysis.headless.scenario_for`), per-joint overrides have its n values,
and the momentum residual uses its model.  ``robust`` on an arm other than the PUMA
preset needs that arm's packaged NN weights (:func:`robust_weights_missing`).

A new diagnosis drops in as another entry here (its ``ftc_observers`` overrides).
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from arm_model import dynamics as dyn
from ftc_analysis import closed_loop, headless
from ftc_campaign import metrics, momentum
from ftc_campaign.sets import PRESET_ROBOT
from ftc_observers import pipeline as obs

#: name -> how the method is obtained (see the module docstring).
#: The observer of the loop the ``paper_implicit``, ``paper_explicit`` and ``momentum``
#: columns read (the graph's ``ftc_observers.method: paper``, its default implicit scheme).
LOOP_OBSERVER = {"method": "paper"}
METHODS = {
    "paper_explicit": {
        "kind": "replay",
        "overrides": {"scheme": "explicit", "filter_time_constant": 0.002},
    },
    "paper_implicit": {"kind": "loop", "overrides": LOOP_OBSERVER},
    "robust": {"kind": "loop", "overrides": {"method": "robust"}},
    "momentum": {
        "kind": "momentum",
        "gain": momentum.DEFAULT_GAIN,  # K_I (1/s)
        "factor": 1.5,  # threshold = factor * max calibration persistent peak + floor
        "floor": 0.5,  # N*m
        "persistence": 5,  # ticks
    },
    "momentum_tuned": {"kind": "momentum", "loop": "robust"},  # gain: tuned_momentum
}
#: The gains K_I (1/s) ``momentum_tuned`` chooses from (residual bandwidths 0.8-16 Hz).
TUNED_GAINS = (5.0, 10.0, 20.0, 50.0, 100.0)
#: The fault size ``momentum_tuned``'s gain is chosen for: a step of this joint
#: acceleration (rad/s²) on one joint at the arm's start, as torque M_jj(q0) x it.
TUNED_FOR_FAULT = 2.0
METHOD_NAMES = tuple(METHODS)
#: Former method names -> their names now: rows written before a rename carry the old
#: name's columns (``paper_detected``, ``velocity_rmse_paper``, ...), which no method
#: reads any more (:func:`ftc_campaign.runner.check_names` refuses them).
RENAMED = {"paper": "paper_explicit"}


def joints_of(spec) -> int:
    """n, the joint count of the run's arm."""
    return int(model_of(spec).chain.mass.shape[0])


def model_of(spec):
    """The run's arm's ``arm_model.dynamics.Dynamics`` (loaded once per process)."""
    return dyn.load(spec.robot)


def scenario(spec, overrides=None) -> headless.Scenario:
    """The run's arm's scenario file (:func:`headless.scenario_for`) with ``overrides``."""
    return headless.Scenario.load(headless.scenario_for(spec.robot), overrides)


def overrides_for(spec) -> dict:
    """Per-node parameter overrides of the run's arm's scenario file for one run."""
    fault = {"arm_on_start": spec.faulty}
    n = joints_of(spec)
    if spec.faulty:
        mag = [0.0] * n
        for j in spec.joints:
            mag[j - 1] = spec.magnitude
        fault.update(
            {
                "fault.shape": spec.fault_class,
                "fault.joints": list(spec.joints),
                "fault.magnitude": mag,
                "fault.frequency": [spec.frequency] * n,
                "fault.phase": [0.0] * n,
                "fault.profile": spec.profile,
                "fault.evolution_rate": [spec.evolution_rate] * n,
                "fault.onset": spec.onset,
            }
        )
    return {
        "puma_sim": {
            "duration": spec.duration,
            "noise_std": spec.noise_std,
            "quantization": spec.quantization,
            "noise_seed": spec.noise_seed,
            "model_error": spec.model_error,
            "model_error_seed": spec.model_error_seed,
            **dict(spec.plant_overrides),  # the set's plants entry (MuJoCo and its terms)
        },
        "fault_injector": fault,
        "ftc_observers": {"nn_seed": spec.nn_seed, **LOOP_OBSERVER},
        "ftc_controller": {
            "traj_amplitude": list(spec.amplitude),
            "traj_frequency": list(spec.traj_frequency),
            # a family of ftc_controller.families instead of the cosine (JSON is YAML)
            **({"trajectory": spec.trajectory_spec} if spec.trajectory_spec else {}),
        },
    }


def replay(sc: headless.Scenario, series, overrides: dict):
    """The observer pipeline with ``overrides`` stepped over the series' y and τ (open loop).

    Returns (fault_hat N x n, x2_hat N x n, flag_time, onset_estimate, thresholds, armed).
    """
    values = dict(sc.observer)
    values.update(overrides)
    pipe = obs.ObserverPipeline(obs.params_from_values(values))
    y, tau, t = series.y, series.tau, series.t
    pipe.reset(tuple(y[0]), float(t[0]))
    fh, x2 = closed_loop.observe(pipe, y, tau, t)
    d = pipe.diag
    return fh, x2, list(d.flag_time), list(d.onset), list(d.thresholds), float(d.armed_time)


def tuned_residual(rs, gain, model):
    """``momentum_tuned``'s residual (N·m) over the robust loop's series ``rs``: y, its x̂2,
    and τ + M(y) Δ̂ (the robust method's learnt uncertainty as a torque)."""
    y = np.ascontiguousarray(rs.y)
    learnt = momentum.acceleration_to_torque(y, np.ascontiguousarray(rs.delta_hat), model)
    h = float(rs.t[1] - rs.t[0]) if len(rs.t) > 1 else 1e-3
    return momentum.residual(y, rs.x2_hat, np.asarray(rs.tau) + learnt, h, gain, model)


def _tuned_row(spec, rs, tuned, model, n, width):
    """The ``momentum_tuned`` columns of a run: on a calibration run its persistent peaks
    per gain of :data:`TUNED_GAINS` (``momentum_tuned_calibration_peak_<K>``); with
    ``tuned`` ({gain, thresholds}) its scores."""
    m = METHODS["momentum"]
    t, armed = rs.t, float(rs.info["armed_time"])
    row = {}
    if spec.calibration:
        for k in TUNED_GAINS:
            r = tuned_residual(rs, k, model)
            pk = metrics.peaks(t, r, (1.0,) * n, m["persistence"], armed, math.nan)[0]
            row[f"momentum_tuned_calibration_peak_{k:g}"] = " ".join(f"{v!r}" for v in pk)
    if tuned is None:
        return row
    r = tuned_residual(rs, tuned["gain"], model)
    row.update(
        _momentum_row("momentum_tuned", spec, rs, r, tuned["thresholds"], armed, model, width)
    )
    row["momentum_tuned_gain"] = float(tuned["gain"])
    row["momentum_tuned_true_fault_peak_rad_s2"] = float(np.abs(rs.fault).max())
    return row


def _momentum_row(prefix, spec, series, r, thresholds, armed, model, width):
    """A momentum residual's columns: its alarms (|r_i| over its threshold on
    ``persistence`` ticks from ``armed``) scored, and its identification error on
    M(y)⁻¹ r (rad/s², like the others') against the true fault (``<prefix>_fault_rmse``)."""
    m = METHODS["momentum"]
    t, thr = series.t, list(thresholds)
    flag, onset_est = metrics.first_alarm_fast(t, r, thr, m["persistence"], armed)
    row = _method_row(
        prefix, spec, series, r, flag, onset_est, thr, armed, m["persistence"], width=width
    )
    on = t >= spec.onset - 1e-9 if spec.faulty else t >= armed
    r_acc = momentum.torque_to_acceleration(np.ascontiguousarray(series.y), r, model)
    row[f"{prefix}_fault_rmse"] = metrics.rms(r_acc[on] - series.fault[on])
    return row


def tuned_momentum(calibration_rows, factor=None, floor=None) -> dict:
    """``momentum_tuned`` per arm, sensor, model error and plant (:func:`threshold_key`):
    {"gain", "thresholds"}.  For each gain K of :data:`TUNED_GAINS` the thresholds are
    factor x the largest persistent peak of its calibration runs + floor (N·m, as
    ``momentum``'s); the gain taken is the one that flags a step fault of
    :data:`TUNED_FOR_FAULT` rad/s² on each joint soonest at those thresholds, by the
    residual's first-order response r = F (1 - e^(-K t)) (F = M_jj(q0) x the step):
    least max_j -ln(1 - T_j / F_j) / K; where no gain has every T_j < F_j, the least
    max_j T_j / F_j."""
    m = METHODS["momentum"]
    factor = m["factor"] if factor is None else factor
    floor = m["floor"] if floor is None else floor
    peaks, robots = {}, {}
    for row in calibration_rows:
        if not row.get(f"momentum_tuned_calibration_peak_{TUNED_GAINS[0]:g}"):
            continue
        robot = row.get("robot", PRESET_ROBOT)
        key = threshold_key(
            robot, row["sensor"], row.get("model_error") or "ideal", row.get("plant") or ""
        )
        robots[key] = robot
        for k in TUNED_GAINS:
            p = [float(x) for x in str(row[f"momentum_tuned_calibration_peak_{k:g}"]).split()]
            old = peaks.setdefault(key, {}).get(k, [0.0] * len(p))
            peaks[key][k] = [max(a, b) for a, b in zip(old, p, strict=True)]
    out = {}
    for key, per_gain in peaks.items():
        f = _step_torque(robots[key])
        best = None
        for k, p in per_gain.items():
            thr = np.array([factor * v + floor for v in p])
            ratio = thr / f
            delay = np.max(-np.log1p(-ratio) / k) if np.all(ratio < 1.0) else math.inf
            score = (delay, float(ratio.max()))
            if best is None or score < best[0]:
                best = (score, k, thr)
        out[key] = {"gain": best[1], "thresholds": [float(x) for x in best[2]]}
    return out


def calibrate(calibration_rows) -> dict:
    """What the calibration runs give the momentum methods, per :func:`threshold_key`:
    {"momentum": thresholds, "momentum_tuned": {gain, thresholds}}."""
    return {
        "momentum": momentum_thresholds(calibration_rows),
        "momentum_tuned": tuned_momentum(calibration_rows),
    }


def _step_torque(robot) -> np.ndarray:
    """M_jj(q0) x :data:`TUNED_FOR_FAULT` per joint (N·m), q0 the arm's scenario start."""
    model = dyn.load(robot)
    q0 = np.asarray(headless.Scenario.load(headless.scenario_for(robot)).plant["q0"], float)
    n = len(q0)
    acc = TUNED_FOR_FAULT * np.eye(n)
    return np.diag(momentum.acceleration_to_torque(np.tile(q0, (n, 1)), acc, model)).copy()


def _true_torque_fault(series, model=None):
    return momentum.acceleration_to_torque(
        np.ascontiguousarray(series.q), np.ascontiguousarray(series.fault), model
    )


TORQUE_FAULTS = ("torque_bias", "loss_of_effectiveness")


def robust_overrides(spec) -> dict:
    """``ftc_observers`` overrides of the ``robust`` method, designed for the run's sensor,
    and for a plant with model error, for the preset's population of plants where a design
    ships (``ftc_analysis.fit_diagnosis --model-error``: its weights and bounds), or the
    design its set's ``plants`` entry names (identified on that plant); without one the
    nominal design runs."""
    from ftc_analysis.fit_diagnosis import load_design, read_design

    if spec.robust_design:  # identified on the run's plant (its set's plants entry)
        design = read_design(spec.robust_design)
    elif spec.model_error != "ideal":
        design = load_design(spec.robot, spec.model_error)
    else:
        design = None
    return {
        **METHODS["robust"]["overrides"],
        **(design or {}),
        "sensor_noise_std": spec.noise_std,
        "sensor_resolution": [spec.quantization] * joints_of(spec),
    }


def robust_weights_missing(robot: str) -> str:
    """Why the ``robust`` method cannot run on ``robot`` ("" if it can): it loads the
    arm's packaged NN weights ``ftc_observers/data/nn_weights_<robot>.npz`` (the PUMA
    preset's ship), which must exist and be made for that arm."""
    if robot == PRESET_ROBOT:
        return ""
    path = obs.pretrained_weights(robot)
    made_for = None
    if path is not None:
        try:
            with np.load(path) as d:
                made_for = str(d["robot"]) if "robot" in d else None
        except (OSError, ValueError):
            made_for = None
    if path is not None and made_for == robot:
        return ""
    have = f"{path.name} is for {made_for}" if path is not None else "none ship"
    return (
        f"the robust method on robot {robot} needs its packaged NN weights "
        f"ftc_observers/data/nn_weights_{robot}.npz ({have}), and the residual bounds in "
        f"its scenario file: make them with `python -m ftc_analysis.fit_diagnosis --robot "
        f"{robot}`, or run without robust (--methods paper_explicit,paper_implicit,momentum)"
    )


def _earliest(a, b) -> list:
    return [float(np.fmin(x, y)) for x, y in zip(a, b, strict=True)]


def _method_row(
    prefix,
    spec,
    series,
    fault_est,
    flag,
    onset_est,
    thr,
    armed,
    persistence,
    isolated=None,
    width=None,
):
    """One method's columns; per-joint columns for ``width`` joints (default the arm's n;
    NaN beyond it, so the rows of a set of several arms share one header)."""
    t = series.t
    truth = metrics.true_joints(spec)
    t_end = float(t[-1]) + (t[1] - t[0])
    row = metrics.score_alarms(flag, onset_est, spec.onset, truth, armed, t_end, isolated)
    pre, post = metrics.peaks(t, fault_est, thr, persistence, armed, spec.onset)
    n = len(thr)
    for i in range(n if width is None else max(n, width)):
        row[f"peak_pre_j{i + 1}"] = pre[i] if i < n else math.nan
        row[f"peak_post_j{i + 1}"] = post[i] if i < n else math.nan
        row[f"threshold_j{i + 1}"] = float(thr[i]) if i < n else math.nan
    if spec.faulty:
        on = t >= spec.onset - 1e-9
        row["fault_rmse"] = metrics.rms(fault_est[on] - series.fault[on])
    else:
        row["fault_rmse"] = metrics.rms(fault_est[t >= armed] - series.fault[t >= armed])
    return {f"{prefix}_{k}": v for k, v in row.items()}


def run_one(
    spec,
    momentum_thresholds=None,
    ctc_nn: bool = False,
    methods=METHOD_NAMES,
    width=None,
    tuned=None,
) -> dict:
    """Run ``spec`` closed loop (mode ftc) on its arm and score every method on it: one row
    (per-joint columns for ``width`` joints, default the arm's n).  ``tuned``: the
    ``momentum_tuned`` gain and thresholds of the run's key (:func:`tuned_momentum`)."""
    wall0 = time.perf_counter()
    sc = scenario(spec, overrides_for(spec))
    model = model_of(spec)
    n = joints_of(spec)
    s = headless.run(sc, truth=False)  # the true Δ: never read here
    wall_loop = time.perf_counter() - wall0
    t = s.t
    row = spec.as_dict()
    del row["plant_overrides"]  # the set file's plants entry; the plant's name is a column
    row["robust_design"] = Path(spec.robust_design).name
    row["joints"] = " ".join(str(j) for j in spec.joints)
    row["amplitude"] = " ".join(f"{a:g}" for a in spec.amplitude)
    row["traj_frequency"] = " ".join(f"{f:g}" for f in spec.traj_frequency)
    row["torque_fault"] = spec.fault_class in ("torque_bias", "loss_of_effectiveness")
    persistence = int(sc.observer["diag_persistence"])
    settled = t >= sc.observer["diag_startup_time"]
    after = t >= spec.onset - 1e-9 if spec.faulty else settled
    row["tracking_rms_ftc_rad"] = metrics.rms((s.q_ref - s.q)[after])
    row["saturated_ticks"] = int(np.sum(s.saturated.any(axis=1)))
    row["diverged"] = bool(s.info["diverged"])
    row["ticks"] = int(s.info["ticks"])
    armed = float(s.info["armed_time"])
    row["armed_time_s"] = armed
    row["velocity_rmse_loop"] = metrics.rms((s.x2_hat - s.qd)[settled])
    # Size of the true fault as a joint acceleration (rad/s^2), whatever its class.
    row["true_fault_peak_rad_s2"] = float(np.abs(s.fault).max()) if len(t) else math.nan
    if "paper_implicit" in methods:
        row.update(
            _method_row(
                "paper_implicit",
                spec,
                s,
                s.fault_hat,
                s.info["flag_time"],
                list(s.detection_time),
                s.info["thresholds"],
                armed,
                persistence,
                width=width,
            )
        )
    if "paper_explicit" in methods:
        ov = METHODS["paper_explicit"]["overrides"]
        fh, x2, flag, onset_est, thr, armed_p = replay(sc, s, ov)
        row.update(
            _method_row(
                "paper_explicit",
                spec,
                s,
                fh,
                flag,
                onset_est,
                thr,
                armed_p,
                persistence,
                width=width,
            )
        )
        row["velocity_rmse_paper_explicit"] = metrics.rms((x2 - s.qd)[settled])
    m = METHODS["momentum"]
    r = momentum.residual(s.y, s.x2_hat, s.tau, 1.0 / sc.plant["rate"], m["gain"], model)
    row["momentum_calibration_peak"] = " ".join(
        f"{v!r}" for v in metrics.peaks(t, r, (1.0,) * n, m["persistence"], armed, math.nan)[0]
    )
    if "momentum" in methods and momentum_thresholds is not None:
        row.update(_momentum_row("momentum", spec, s, r, momentum_thresholds, armed, model, width))
        on = t >= spec.onset - 1e-9 if spec.faulty else t >= armed
        row["momentum_fault_torque_rmse_nm"] = metrics.rms(
            r[on] - _true_torque_fault(s, model)[on]
        )
    if "robust" in methods or "momentum_tuned" in methods:
        ov = overrides_for(spec)
        ov["ftc_observers"].update(robust_overrides(spec))
        sc_r = scenario(spec, ov)
        rs = headless.run(sc_r, truth=False)
        i = rs.info
        if "momentum_tuned" in methods:
            row.update(_tuned_row(spec, rs, tuned, model, n, width))
    if "robust" in methods:
        flag = _earliest(i["flag_time"], i["actuator_flag_time"])
        onset_est = _earliest(list(rs.detection_time), i["actuator_onset"])
        torque = spec.fault_class in TORQUE_FAULTS
        row.update(
            _method_row(
                "robust",
                spec,
                rs,
                rs.z_eq,  # d̂, the statistic its test judges (fault_hat leads it by h/2 d̂')
                flag,
                onset_est,
                i["thresholds"],
                float(i["armed_time"]),
                int(sc_r.observer["diag_confirm_ticks"]),
                i["actuator_flag_time"] if torque else i["flag_time"],
                width,
            )  # fmt: skip
        )
        row["robust_flagged_actuators"] = " ".join(
            str(j + 1) for j in range(n) if math.isfinite(i["actuator_flag_time"][j])
        )
        row["tracking_rms_robust_rad"] = metrics.rms((rs.q_ref - rs.q)[after])
        # the fault as the robust loop applied it (a loss of effectiveness scales its τ)
        row["robust_true_fault_peak_rad_s2"] = float(np.abs(rs.fault).max())
        row["velocity_rmse_robust"] = metrics.rms((rs.x2_hat - rs.qd)[settled])
    row["tracking_rms_ctc_nn_rad"] = math.nan
    if ctc_nn:
        ov = overrides_for(spec)
        ov["ftc_controller"]["mode"] = "ctc_nn"
        b = headless.run(scenario(spec, ov), truth=False)
        row["tracking_rms_ctc_nn_rad"] = metrics.rms((b.q_ref - b.q)[after])
    row["wall_loop_s"] = wall_loop
    row["wall_s"] = time.perf_counter() - wall0
    return row


def threshold_key(
    robot: str, sensor: str, model_error: str = "ideal", plant: str = "builtin"
) -> str:
    """The key of an arm's sensor in :func:`momentum_thresholds`: the sensor's name on the
    PUMA preset, ``<robot>/<sensor>`` on another arm; ``@<preset>`` after it for plants of a
    model error preset other than ideal (``enc18@typical``), ``:<plant>`` for a plant of
    the set's ``plants`` other than ``builtin`` (``enc18:mujoco``)."""
    key = sensor if robot in ("", PRESET_ROBOT) else f"{robot}/{sensor}"
    key = key if model_error in ("", "ideal") else f"{key}@{model_error}"
    return key if plant in ("", "builtin") else f"{key}:{plant}"


def momentum_thresholds(calibration_rows, factor=None, floor=None) -> dict:
    """Per arm, sensor, model error and plant (:func:`threshold_key`): factor * max persistent peak
    of |r| over its calibration runs + floor (N·m), one per joint of the arm."""
    m = METHODS["momentum"]
    factor = m["factor"] if factor is None else factor
    floor = m["floor"] if floor is None else floor
    peaks = {}
    for row in calibration_rows:
        p = [float(x) for x in str(row["momentum_calibration_peak"]).split()]
        key = threshold_key(
            row.get("robot", PRESET_ROBOT),
            row["sensor"],
            row.get("model_error") or "ideal",
            row.get("plant") or "builtin",
        )
        old = peaks.get(key, [0.0] * len(p))
        peaks[key] = [max(a, b) for a, b in zip(old, p, strict=True)]
    return {k: [factor * v + floor for v in p] for k, p in peaks.items()}
