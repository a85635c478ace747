"""The observer pipeline of one graph tick: NN observer, super-twisting observer, diagnosis.

One :class:`ObserverPipeline` serves the ``observer`` node and the headless run
(docs/graph_contract.md, "The same loop without ROS")::

    est = pipe.reset(y0)                         # k = 0: x̂1 = y0, x̂2 = 0
    est = pipe.update(y_k, tau_{k-1}, t_k)       # every tick

Within ``update`` (t_{k-1} -> t_k, step h):

1. Δ̂ = Ŵσ(V̂ x̄_{k-1}), x̄_{k-1} = [y_{k-1}, x̂2_{k-1}, τ_{k-1}] (eq. 9/14): the uncertainty
   estimate used over the step, and the value published for t_k.
2. super-twisting step (eq. 15) with y_k; EOI z_eq (eq. 20) and z̄ (eq. 21) = φ̂ (eq. 23).
3. NN observer state ω (eq. 8) and, during the learning phase, eq. 10-11 with
   ω̃ = x̂2_k - ω_k: the STO's velocity estimate stands in for the unmeasured x2.
4. diagnosis of φ̂ (:mod:`ftc_observers.diagnosis`).

The tick is one compiled function, :func:`observer_step` (numba), on the state arrays of
the parts; :class:`ObserverPipeline` holds them and :meth:`ObserverPipeline.kernel_args`
hands them to a compiled loop (``ftc_analysis.closed_loop``), which so runs the node's code.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numba import njit

from ftc_common.lockstep import WAIT_REPORT_AFTER
from ftc_common.parameters import NODE_ONLY, Param, build, period
from ftc_observers import diagnosis as dg
from ftc_observers import eso as es
from ftc_observers import super_twisting as st
from ftc_observers.diagnosis import FaultDiagnoser, NoiseModelDiagnoser
from ftc_observers.eso import (
    ExtendedStateObserver,
    design_bandwidth,
    disturbance_noise,
    filtered_disturbance_noise,
)
from ftc_observers.nn_observer import NNUncertaintyObserver, nn_learn, nn_output, nn_state_step
from ftc_observers.state import floats3, triple
from ftc_observers.super_twisting import SCHEMES, SuperTwistingObserver
from puma560_model.akb_model import inertia_terms, mass_times
from puma560_model.jit import refresh
from puma560_model.sensors import SENSOR_PRESET_NAMES, measurement_error_std, resolve_sensor

#: Diagnosis methods: ``robust`` (extended-state observer tuned to the sensor noise,
#: thresholds from a stated model bound and the noise model, armed from start-up, actuator
#: space isolation) and ``paper`` (super-twisting observer and EOI of eq. 15-23, thresholds
#: calibrated on a fault-free window after learning).
METHODS = ("robust", "paper")
#: NN weights trained once on fault-free operation of the simulated PUMA 560 over varied
#: trajectories (bench/diagnosis_pretrain.py); the robust method loads them by default.
PRETRAINED_WEIGHTS = Path(__file__).resolve().parent / "data" / "nn_weights_puma560.npz"


@dataclass
class ObserverParams:
    """All parameters of the pipeline; defaults are the paper's values where it gives one."""

    #: Graph step (s).
    tick: float = 1e-3
    #: Diagnosis method, one of METHODS: 'robust' (default: the extended-state observer
    #: designed for the sensor, noise-model thresholds, actuator-space isolation) or
    #: 'paper' (the paper's preset: eq. 15-23 with the calibrated thresholds of
    #: ftc_observers.diagnosis.FaultDiagnoser).
    method: str = "robust"
    #: STO discretization: 'implicit' (set-valued, chattering-free) or 'explicit' (paper's Euler).
    scheme: str = "implicit"
    #: Sliding gains of eq. 15 (paper Sec. 6: α = 12, λ = 8; the paper calls λ "β").
    alpha: float = 12.0
    lam: float = 8.0
    #: Time constant a of the EOI filter, eq. 21 (s) (paper: 0.002).
    filter_time_constant: float = 0.002
    #: NN: hidden units (paper: 20), learning rates ρ1..ρ4 (paper: 5, 0.03, 5, 0.03).
    hidden: int = 20
    rho: tuple = (5.0, 0.03, 5.0, 0.03)
    #: NN observer gains k of A = -diag(k) (1/s) (the paper gives none).
    nn_k: tuple = (3.0, 3.0, 3.0)
    #: NN input scales: position (rad), velocity (rad/s), torque (N·m).
    nn_input_scale: tuple = (0.5, 0.5, 50.0)
    #: V̂(0) ~ U[-init, init] (seeded); Ŵ(0) = 0.
    nn_init_scale: float = 3.0
    nn_seed: int = 0
    #: The NN reads the torque (the paper's x̄ = [x1, x2, u]); False feeds 0 in its place.
    #: Loaded weights set it to what they were trained with.
    nn_torque_input: bool = True
    #: Learning phase: starts at learning_start (s, after the STO has converged) and lasts
    #: learning_duration (s); then the weights freeze (eq. 13-14).  0 = no learning.
    learning_start: float = 0.2
    learning_duration: float = 6.0
    #: Weights to load at start (.npz from save_weights); loaded weights are frozen.
    weights_file: str = ""
    #: Diagnosis (ftc_observers.diagnosis): start-up (s), calibration window (s), factor,
    #: floor (rad/s²), persistence (ticks).
    diag_startup_time: float = 0.5
    diag_calibration_time: float = 2.0
    diag_factor: float = 2.0
    diag_floor: float = 0.1
    diag_persistence: int = 5
    #: robust: the position sensor the observer designs against (puma560_model.sensors):
    #: a preset, or white-noise std (rad) and resolution per joint (rad per count).
    sensor_preset: str = "none"
    sensor_noise_std: float = 0.0
    sensor_resolution: tuple = (0.0, 0.0, 0.0)
    #: robust: ESO bandwidth = the largest ω0 <= eso_max_bandwidth (rad/s) whose
    #: measurement-noise std on d̂ is <= eso_noise_target (rad/s²).
    eso_noise_target: float = 0.1
    eso_max_bandwidth: float = 500.0
    #: robust: disturbance states of the ESO: 1 = constant model, 2 = ramp model.
    eso_order: int = 2
    #: robust: the fault estimate the controller applies over [t_k, t_k+1] is d̂ + eso_lead
    #: h d̂' (the ramp model's value eso_lead steps ahead; 0.5 = its mean over the step).
    eso_lead: float = 0.5
    #: robust: bound of the normal-operation residual |Δ − Δ̂| per joint (rad/s²) and of its
    #: torque-space image |M(Δ − Δ̂)| per actuator (N·m); threshold = bound + diag_z σ.
    diag_model_bound: tuple = (0.75, 0.5, 0.9)
    diag_torque_bound: tuple = (2.5, 2.5, 1.0)
    diag_z: float = 7.0
    #: robust: time constant (s) of the second, low-passed test on d̂ (0 = none).
    diag_slow_time_constant: float = 0.05
    #: robust: consecutive ticks above threshold that raise a flag.
    diag_confirm_ticks: int = 2
    #: robust: the NN stops learning while a residual is above threshold, and for good once
    #: a fault is flagged (a fault is not learnt as normal behaviour).
    learning_stop_on_fault: bool = True
    #: robust: with no weights_file, load PRETRAINED_WEIGHTS (frozen from the start, no
    #: learning phase); False = learn in the run from the initial weights.
    nn_pretrained: bool = True

    def validate(self) -> None:
        """Raise ValueError naming the first bad parameter."""
        if not (math.isfinite(self.tick) and self.tick > 0.0):
            raise ValueError(f"tick must be > 0, got {self.tick!r}")
        if self.method not in METHODS:
            raise ValueError(f"method must be one of {', '.join(METHODS)}, got {self.method!r}")
        if self.sensor_preset not in SENSOR_PRESET_NAMES:
            raise ValueError(f"sensor_preset must be one of {', '.join(SENSOR_PRESET_NAMES)}")
        if not (self.eso_noise_target > 0.0 and 0.0 < self.eso_max_bandwidth * self.tick < 2.0):
            raise ValueError("eso_noise_target must be > 0 and eso_max_bandwidth in (0, 2/tick)")
        if self.scheme not in SCHEMES:
            raise ValueError(f"scheme must be one of {', '.join(SCHEMES)}, got {self.scheme!r}")
        for name in ("learning_start", "learning_duration"):
            if not getattr(self, name) >= 0.0:
                raise ValueError(f"{name} must be >= 0")


#: Parameters of the ``observer`` node (``ros2 param describe /ftc_observers <name>``): the one
#: source of :class:`ObserverParams` (:func:`params_from_values`) and of the README's table.
NODE_PARAMETERS = (
    Param(
        "rate",
        1000.0,
        "Graph rate; the observer steps 1/rate s per measurement (ObserverParams.tick).",
        1.0,
        10000.0,
        units="Hz",
        field="tick",
        convert=period,
    ),
    Param(
        "timing",
        "lockstep",
        "lockstep: step on /joint_states t_k and the torque stamped "
        "t_{k-1}; realtime: step on /joint_states with the newest torque.",
        choices=("lockstep", "realtime"),
        field=NODE_ONLY,
    ),
    Param(
        "method",
        "robust",
        "Diagnosis method: robust (extended-state observer tuned to the sensor noise, "
        "noise-model thresholds armed from diag_startup_time, actuator-space isolation; "
        "src/ftc_observers/README.md) or paper (the paper's preset: super-twisting observer "
        "and EOI of eq. 15-23, calibrated thresholds).",
        choices=METHODS,
    ),
    Param(
        "scheme",
        "implicit",
        "Super-twisting discretization: implicit (set-valued, no "
        "chattering at the graph rate) or explicit (Euler with sign(), as the paper).",
        choices=SCHEMES,
    ),
    Param(
        "alpha", 12.0, "Super-twisting gain alpha of eq. 15; paper 12.", 1e-6, 1e6, units="rad/s²"
    ),
    Param(
        "lambda",
        8.0,
        "Super-twisting gain lambda of eq. 15 (the paper's beta); paper 8.",
        1e-6,
        1e6,
        units="rad^0.5/s",
        field="lam",
    ),
    Param(
        "filter_time_constant",
        0.002,
        "EOI low-pass time constant a of eq. 21; paper 0.002; 0 = unfiltered.",
        0.0,
        10.0,
        units="s",
    ),
    Param("hidden", 20, "NN sigmoid hidden units; paper 20.", 1, 1000, units="1"),
    Param(
        "rho",
        [5.0, 0.03, 5.0, 0.03],
        "NN rates rho1..rho4 of eq. 10-11 (back-propagation, "
        "e-modification); paper 5, 0.03, 5, 0.03.",
        0.0,
        1e4,
        length=4,
        units="1",
    ),
    Param(
        "nn_k",
        [3.0, 3.0, 3.0],
        "NN observer gains k, A = -diag(k) in eq. 8 (the paper gives none).",
        1e-3,
        1e4,
        length=3,
        units="1/s",
    ),
    Param(
        "nn_input_scale",
        [0.5, 0.5, 50.0],
        "NN input scales: position, velocity, torque.",
        1e-6,
        1e6,
        length=3,
        units="rad, rad/s, N·m",
    ),
    Param(
        "nn_init_scale",
        3.0,
        "Initial hidden weights uniform in [-s, s]; output weights 0.",
        0.0,
        100.0,
        units="1",
    ),
    Param("nn_seed", 0, "Seed of the initial hidden weights.", 0, 2**31 - 1, units="1"),
    Param(
        "nn_torque_input",
        True,
        "NN reads the torque (the paper's input [x1, x2, u]); false feeds 0 in its place "
        "(Delta depends on the state only). Loaded weights set it to what they were trained "
        "with.",
    ),
    Param(
        "learning_start",
        0.2,
        "NN learning starts at this time, after the STO has converged.",
        0.0,
        1e6,
        units="s",
    ),
    Param(
        "learning_duration",
        6.0,
        "NN learning phase length; then the weights freeze (eq. 13-14). 0 = no learning.",
        0.0,
        1e6,
        units="s",
    ),
    Param(
        "weights_file",
        "",
        "NN weights (.npz) to load at start; loaded weights are frozen. "
        "Empty = learn from the initial weights.",
    ),
    Param(
        "save_weights_file",
        "",
        "Where ~/save_weights (and save_weights_on_exit) write the "
        "weights (.npz); empty = weights_file.",
        field=NODE_ONLY,
    ),
    Param(
        "save_weights_on_exit",
        False,
        "Save the weights to save_weights_file at shutdown.",
        field=NODE_ONLY,
    ),
    Param(
        "diag_startup_time",
        0.5,
        "Diagnosis ignores residuals before this time.",
        0.0,
        1e6,
        units="s",
    ),
    Param(
        "diag_calibration_time",
        2.0,
        "Fault-free window after learning from which the thresholds are taken.",
        0.0,
        1e6,
        units="s",
    ),
    Param(
        "diag_factor",
        2.0,
        "Threshold = factor * max |fault estimate| in the window + floor.",
        0.0,
        1e6,
        units="1",
    ),
    Param("diag_floor", 0.1, "Threshold floor.", 0.0, 1e6, units="rad/s²"),
    Param(
        "diag_persistence",
        5,
        "Consecutive ticks above threshold for a detection.",
        1,
        100000,
        units="ticks",
    ),
    Param(
        "sensor_preset",
        "none",
        "robust: position sensor designed against: none (sensor_noise_std, "
        "sensor_resolution apply) or puma560_encoder (the plant's preset).",
        choices=SENSOR_PRESET_NAMES,
    ),
    Param(
        "sensor_noise_std",
        0.0,
        "robust: white-noise std of the measured positions.",
        0.0,
        1.0,
        units="rad",
    ),
    Param(
        "sensor_resolution",
        [0.0, 0.0, 0.0],
        "robust: encoder resolution per joint; 0 = none.",
        0.0,
        1.0,
        length=3,
        units="rad",
    ),
    Param(
        "eso_noise_target",
        0.1,
        "robust: largest measurement-noise std allowed on the disturbance estimate "
        "sets the ESO bandwidth.",
        1e-9,
        1e6,
        units="rad/s²",
    ),
    Param(
        "eso_max_bandwidth",
        500.0,
        "robust: ESO bandwidth for a noise-free sensor, upper limit.",
        1e-3,
        1e6,
        units="rad/s",
    ),
    Param(
        "eso_order",
        2,
        "robust: ESO disturbance states: 1 models the disturbance as constant, 2 as a ramp "
        "(no lag on a drifting fault, more noise at the same bandwidth).",
        1,
        2,
        units="1",
    ),
    Param(
        "eso_lead",
        0.5,
        "robust, eso_order 2: the fault estimate applied over the next step is d_hat + "
        "eso_lead * tick * d_hat' (0.5: the ramp model's mean over the step the controller "
        "holds it for; 0: the estimate at the measurement).",
        0.0,
        5.0,
        units="ticks",
    ),
    Param(
        "diag_model_bound",
        [0.75, 0.5, 0.9],
        "robust: bound of the normal-operation residual |Delta - Delta_hat| per joint; "
        "threshold = bound + diag_z * noise std.",
        0.0,
        1e6,
        length=3,
        units="rad/s²",
    ),
    Param(
        "diag_torque_bound",
        [2.5, 2.5, 1.0],
        "robust: bound of the normal-operation torque residual |M (Delta - Delta_hat)| "
        "per actuator, for actuator-space isolation.",
        0.0,
        1e6,
        length=3,
        units="N·m",
    ),
    Param(
        "diag_z",
        7.0,
        "robust: threshold margin over the model bound, in noise standard deviations.",
        1e-3,
        100.0,
        units="1",
    ),
    Param(
        "diag_slow_time_constant",
        0.05,
        "robust: time constant of the second test, on the residual low-passed (its "
        "threshold: bound + diag_z * the low-passed noise std); 0 = none.",
        0.0,
        100.0,
        units="s",
    ),
    Param(
        "diag_confirm_ticks",
        2,
        "robust: consecutive ticks above threshold that raise a flag.",
        1,
        100000,
        units="ticks",
    ),
    Param(
        "nn_pretrained",
        True,
        "robust: with weights_file empty, load the packaged weights trained on fault-free "
        "operation over varied trajectories (frozen from the start); false = learn in-run.",
    ),
    Param(
        "learning_stop_on_fault",
        True,
        "robust: pause NN learning while a residual is above threshold, stop it once a "
        "fault is flagged.",
    ),
    WAIT_REPORT_AFTER,
)


def params_from_values(values: dict | None = None) -> ObserverParams:
    """ObserverParams from node parameter values (see :data:`NODE_PARAMETERS`; defaults for
    what is missing, each value checked)."""
    return build(ObserverParams, NODE_PARAMETERS, values)


def weights_hidden(path) -> int:
    """The number of hidden units of a weights file (.npz of ``NNUncertaintyObserver.save``)."""
    with np.load(path) as d:
        return int(d["hidden"])


@dataclass
class Estimate:
    """The observer's outputs at t_k."""

    x1_hat: tuple  #: position estimate (rad)
    x2_hat: tuple  #: velocity estimate (rad/s)
    delta_hat: tuple  #: NN uncertainty estimate Δ̂ used over [t_{k-1}, t_k] (rad/s²)
    fault_hat: tuple  #: filtered EOI z̄_eq = φ̂ (eq. 22/23, rad/s²)
    z_eq: tuple  #: raw EOI α s (eq. 20, rad/s²)
    status: tuple  #: per joint: 0 normal, 1 fault detected and isolated
    detection_time: tuple  #: per joint: onset estimate (s), or nan
    learning: bool  #: NN still learning
    thresholds: tuple = field(default=(math.inf,) * 3)  #: detection thresholds (rad/s²)
    #: torque-space fault estimate (N·m): M(x̂1) d̂, the one the robust method's actuator
    #: test judges; M(x̂1) φ̂ for the paper method (no actuator test).
    torque_fault_hat: tuple = (0.0, 0.0, 0.0)
    #: robust: per-actuator flags and onset estimates (s).  Paper method: 0 and nan.
    actuator_status: tuple = (0, 0, 0)
    actuator_detection_time: tuple = (math.nan,) * 3


ZERO = (0.0, 0.0, 0.0)

# Configuration array of observer_step (floats; flags 0/1).
C_TICK, C_ROBUST, C_IMPLICIT, C_ALPHA, C_LAMBDA, C_FILTER = 0, 1, 2, 3, 4, 5
C_LEARN_START, C_LEARN_DURATION, C_STOP_ON_FAULT = 6, 7, 8
C_DIAG = 9  # FaultDiagnoser.config(): 5 values
C_RDIAG = 14  # NoiseModelDiagnoser: sigma (3), torque bound (3), z, persistence, startup
C_ESO_LEAD = 23  # robust: fault estimate d̂ + lead h d̂' (steps ahead)
C_RSLOW = 24  # NoiseModelDiagnoser's low-passed test: its sigma (3), coefficient c
CONFIG_SIZE = 28
# Pipeline state array: t0, t (s), learning, stopped (learning stopped on a flagged fault),
# trained (weights loaded), and the velocity fed to the NN (3, rad/s).
P_T0, P_T, P_LEARNING, P_STOPPED, P_TRAINED, P_VNN = 0, 1, 2, 3, 4, 5
PSTATE_SIZE = 8
# Output array: the Estimate's fields, 3 values from each offset (LEARNING: 1).
O_X1, O_X2, O_DELTA, O_FAULT, O_ZEQ, O_STATUS, O_ONSET = 0, 3, 6, 9, 12, 15, 18
O_LEARNING, O_THR, O_TORQUE, O_ASTATUS, O_AONSET = 21, 22, 25, 28, 31
OUT_SIZE = 34


@njit(cache=True)
def step_length(dt: float, tick: float) -> float:
    """The step the observer integrates over: the tick when dt is the tick within 1e-6."""
    return tick if abs(dt - tick) <= 1e-6 * tick else dt


@njit(cache=True)
def _learning(cfg, ps, t):
    """True while eq. 10-11 run over the step from t: learning_start <= t - t0 < end."""
    rel = t - ps[P_T0]
    start, dur = cfg[C_LEARN_START], cfg[C_LEARN_DURATION]
    return ps[P_TRAINED] == 0.0 and dur > 0.0 and start - 1e-9 <= rel < start + dur


@njit(cache=True)
def _frozen(cfg, ps, t):
    """The weights are final (W0, V0 of eq. 13-14): loaded, no learning, or learning over."""
    dur = cfg[C_LEARN_DURATION]
    return ps[P_TRAINED] != 0.0 or dur <= 0.0 or t - ps[P_T0] >= cfg[C_LEARN_START] + dur


@njit(cache=True)
def _put(out, off, v):
    out[off], out[off + 1], out[off + 2] = v[0], v[1], v[2]


@njit(cache=True)
def _times(s, off, t0):
    """Three times (s) from a diagnoser state, shifted by t0 (the diagnoser counts from 0)."""
    return s[off] + t0, s[off + 1] + t0, s[off + 2] + t0


@njit(cache=True)
def observer_step(
    cfg, ps, sto, eso, gains, V, W, inv_s, inv_k, rho, k, xbar, sig, omega, dgs, rds,
    y, u, t, use_nn_velocity, nn_velocity, out,
):  # fmt: skip
    """One tick t_{k-1} -> t_k of the module docstring on the parts' state arrays.

    ``y``: y_k (rad); ``u``: the torque over the step (N·m); ``t``: t_k (s, > the state's t);
    ``nn_velocity`` (used when ``use_nn_velocity``): the velocity to train the NN on instead
    of x̂2.  Writes the Estimate's fields to ``out`` (offsets O_*).
    """
    h = step_length(t - ps[P_T], cfg[C_TICK])
    robust = cfg[C_ROBUST] != 0.0
    src = eso if robust else sto  # both keep the last measurement at offset 0
    y_prev = (src[0], src[1], src[2])
    v_prev = (ps[P_VNN], ps[P_VNN + 1], ps[P_VNN + 2])
    learning = ps[P_LEARNING] != 0.0
    delta_hat = nn_output(V, W, inv_s, xbar, sig, y_prev, v_prev, u)
    if robust:
        x1, x2, d = es.eso_step(eso, gains, y, u, delta_hat, h)
        z_eq = d
        lead = cfg[C_ESO_LEAD] * h
        fault_hat = (d[0] + lead * eso[es.D1], d[1] + lead * eso[es.D1 + 1],
                     d[2] + lead * eso[es.D1 + 2])  # fmt: skip
    else:
        x1, x2, z_eq, fault_hat = st.sto_step(
            sto, y, u, delta_hat, h, cfg[C_ALPHA], cfg[C_LAMBDA], cfg[C_FILTER],
            cfg[C_IMPLICIT] != 0.0,
        )  # fmt: skip
    w = nn_state_step(omega, k, y_prev, v_prev, u, delta_hat, h)
    v = nn_velocity if use_nn_velocity else x2
    stop = cfg[C_STOP_ON_FAULT] != 0.0
    if learning and not (robust and stop and rds[dg.AUX] != 0.0):
        nn_learn(V, W, xbar, sig, inv_k, rho, (v[0] - w[0], v[1] - w[1], v[2] - w[2]), h)
    _put(ps, P_VNN, v)
    ps[P_T] = t
    t0 = ps[P_T0]
    _put(out, O_X1, x1)
    _put(out, O_X2, x2)
    _put(out, O_DELTA, delta_hat)
    _put(out, O_FAULT, fault_hat)
    _put(out, O_ZEQ, z_eq)
    if robust:
        r = C_RDIAG
        sigma = (cfg[r], cfg[r + 1], cfg[r + 2])
        bound = (cfg[r + 3], cfg[r + 4], cfg[r + 5])
        c = C_RSLOW
        dg.noise_model_update(
            rds, t - t0, d, inertia_terms(x1), True, sigma, bound, cfg[r + 6], cfg[r + 7],
            cfg[r + 8], (cfg[c], cfg[c + 1], cfg[c + 2]), cfg[c + 3],
        )  # fmt: skip
        for i in range(3):
            if stop and (rds[dg.STATUS + i] != 0.0 or rds[dg.A_STATUS + i] != 0.0):
                ps[P_STOPPED] = 1.0
        ps[P_LEARNING] = 1.0 if _learning(cfg, ps, t) and ps[P_STOPPED] == 0.0 else 0.0
        diag = rds
        _put(out, O_TORQUE, (rds[dg.TORQUE], rds[dg.TORQUE + 1], rds[dg.TORQUE + 2]))
        _put(out, O_ASTATUS, (rds[dg.A_STATUS], rds[dg.A_STATUS + 1], rds[dg.A_STATUS + 2]))
        _put(out, O_AONSET, _times(rds, dg.A_ONSET, t0))
    else:
        ps[P_LEARNING] = 1.0 if _learning(cfg, ps, t) else 0.0
        # The diagnosis waits for the final weights (not only for the end of the learning
        # steps: before learning_start the NN is not learning yet, but not trained either).
        c = C_DIAG
        dg.calibrated_update(
            dgs, t - t0, fault_hat, not _frozen(cfg, ps, t), cfg[c], cfg[c + 1], cfg[c + 2],
            cfg[c + 3], cfg[c + 4],
        )  # fmt: skip
        diag = dgs
        _put(out, O_TORQUE, mass_times(inertia_terms(x1), fault_hat))
        _put(out, O_ASTATUS, ZERO)
        _put(out, O_AONSET, (math.nan, math.nan, math.nan))
    _put(out, O_STATUS, (diag[dg.STATUS], diag[dg.STATUS + 1], diag[dg.STATUS + 2]))
    _put(out, O_ONSET, _times(diag, dg.ONSET, t0))
    out[O_LEARNING] = ps[P_LEARNING]
    _put(out, O_THR, (diag[dg.THR], diag[dg.THR + 1], diag[dg.THR + 2]))


def estimate_from(out) -> Estimate:
    """The :class:`Estimate` written by :func:`observer_step` to ``out``."""
    return Estimate(
        triple(out, O_X1),
        triple(out, O_X2),
        triple(out, O_DELTA),
        triple(out, O_FAULT),
        triple(out, O_ZEQ),
        triple(out, O_STATUS, int),
        triple(out, O_ONSET),
        bool(out[O_LEARNING]),
        triple(out, O_THR),
        triple(out, O_TORQUE),
        triple(out, O_ASTATUS, int),
        triple(out, O_AONSET),
    )


class ObserverPipeline:
    """NN observer + super-twisting observer + diagnosis, advanced once per graph tick."""

    def __init__(self, params: ObserverParams | None = None, tick: float | None = None):
        self.params = p = params or ObserverParams()
        if tick is not None:
            p.tick = float(tick)
        p.validate()
        self.tick = p.tick
        self.robust = p.method == "robust"
        self.sto = SuperTwistingObserver(p.alpha, p.lam, p.filter_time_constant, p.scheme)
        if self.robust:
            res, sd = resolve_sensor(p.sensor_preset, 0.0, 0.0, (1.0, 1.0, 1.0), 0.0)
            if p.sensor_preset == "none":
                res, sd = tuple(p.sensor_resolution), p.sensor_noise_std
            #: measurement error std per joint (rad), the ESO bandwidths (rad/s), and the
            #: noise std of d̂ and of its increment (rad/s²)
            self.sensor_error_std = measurement_error_std(res, sd)
            self.eso_bandwidths = tuple(
                design_bandwidth(p.tick, s, p.eso_noise_target, p.eso_max_bandwidth, p.eso_order)
                for s in self.sensor_error_std
            )
            noise = [
                disturbance_noise(w, p.tick, s, p.eso_order)
                for w, s in zip(self.eso_bandwidths, self.sensor_error_std, strict=True)
            ]
            slow_noise = [
                filtered_disturbance_noise(w, p.tick, s, p.eso_order, p.diag_slow_time_constant)
                if p.diag_slow_time_constant > 0.0
                else (0.0, 0.0)
                for w, s in zip(self.eso_bandwidths, self.sensor_error_std, strict=True)
            ]
            self.eso = ExtendedStateObserver(self.eso_bandwidths, p.tick, p.eso_order)
            self.rdiag = NoiseModelDiagnoser(
                [n[0] for n in noise],
                [n[1] for n in noise],
                p.tick,
                p.diag_model_bound,
                p.diag_torque_bound,
                p.diag_z,
                p.diag_confirm_ticks,
                p.diag_startup_time,
                [n[0] for n in slow_noise],
                [n[1] for n in slow_noise],
                p.diag_slow_time_constant,
            )
        packaged = not p.weights_file and self.robust and p.nn_pretrained
        # a loaded network's size is its file's (packaged or weights_file); ``hidden`` sizes
        # a network learnt from its initial weights
        source = p.weights_file or (PRETRAINED_WEIGHTS if packaged else "")
        hidden = weights_hidden(source) if source else p.hidden
        self.nn = NNUncertaintyObserver(
            hidden, p.nn_k, p.rho, p.nn_input_scale, p.nn_init_scale, p.nn_seed,
            p.nn_torque_input,
        )  # fmt: skip
        #: the paper method's diagnoser (observer_step takes its array for either method)
        self.cdiag = FaultDiagnoser(
            p.diag_startup_time,
            p.diag_calibration_time,
            p.diag_factor,
            p.diag_floor,
            p.diag_persistence,
        )
        if not self.robust:  # observer_step takes the robust parts' arrays for either method
            self.eso = ExtendedStateObserver((1.0, 1.0, 1.0), p.tick, 1)
            self.rdiag = NoiseModelDiagnoser(ZERO, ZERO, p.tick, ZERO, ZERO, 1.0, 1, 0.0)
        #: the active diagnoser (the node reads phase, thresholds, flag_time)
        self.diag = self.rdiag if self.robust else self.cdiag
        self.config = cfg = np.zeros(CONFIG_SIZE)
        cfg[C_TICK], cfg[C_ROBUST], cfg[C_IMPLICIT] = p.tick, self.robust, p.scheme == "implicit"
        cfg[C_ALPHA], cfg[C_LAMBDA], cfg[C_FILTER] = p.alpha, p.lam, p.filter_time_constant
        cfg[C_LEARN_START], cfg[C_LEARN_DURATION] = p.learning_start, p.learning_duration
        cfg[C_STOP_ON_FAULT] = p.learning_stop_on_fault
        cfg[C_ESO_LEAD] = p.eso_lead
        cfg[C_DIAG : C_DIAG + 5] = self.cdiag.config()
        sigma, bound, z, persistence, startup, slow_sigma, slow_c = self.rdiag.config()
        cfg[C_RDIAG : C_RDIAG + 9] = (*sigma, *bound, z, persistence, startup)
        cfg[C_RSLOW : C_RSLOW + 4] = (*slow_sigma, slow_c)
        self.pstate = np.zeros(PSTATE_SIZE)
        self.out = np.zeros(OUT_SIZE)
        if p.weights_file:
            self.load_weights(p.weights_file)
        elif self.robust and p.nn_pretrained:
            self.load_weights(PRETRAINED_WEIGHTS)
        self.reset(ZERO)

    # --- weights ----------------------------------------------------------------------
    def save_weights(self, path) -> None:
        """Save the NN weights (.npz, see NNUncertaintyObserver.save)."""
        self.nn.save(path)

    def load_weights(self, path) -> None:
        """Load trained weights; they are frozen (W0, V0 of eq. 13-14) from now on."""
        self.nn.load(path)
        self.pstate[P_TRAINED] = 1.0

    trained = property(lambda self: bool(self.pstate[P_TRAINED]), doc="weights loaded")
    t0 = property(lambda self: float(self.pstate[P_T0]), doc="start time (s)")
    t = property(lambda self: float(self.pstate[P_T]), doc="time of the last update (s)")
    learning = property(lambda self: bool(self.pstate[P_LEARNING]), doc="NN learning")

    # --- stepping ---------------------------------------------------------------------
    def kernel_args(self) -> tuple:
        """The arrays :func:`observer_step` works on (before its y, u, t arguments)."""
        nn = self.nn
        return (
            self.config, self.pstate, self.sto.state, self.eso.state, self.eso.gains, nn.V,
            nn.W, nn.inv_s, nn.inv_k, nn.rho_array, nn.k_array, nn.xbar, nn.sig,
            nn.omega_state, self.cdiag.state, self.rdiag.state,
        )  # fmt: skip

    def reset(self, y0, t0: float = 0.0, nn_velocity=None) -> Estimate:
        """k = 0: x̂1 = y0 (rad), x̂2 = 0, ω = 0, filters and diagnosis cleared.

        ``nn_velocity`` (core-only analysis): feed the NN this velocity instead of x̂2.
        """
        ps = self.pstate
        ps[P_T0] = ps[P_T] = float(t0)
        self.sto.reset(y0)
        self.nn.reset(ZERO)
        self.diag.reset()
        ps[P_STOPPED] = 0.0  # robust: learning stopped on a flagged fault
        self.eso.reset(y0)
        self.eso.set_step(self.tick)
        ps[P_VNN : P_VNN + 3] = tuple(nn_velocity) if nn_velocity is not None else ZERO
        ps[P_LEARNING] = _learning(self.config, ps, float(t0))
        out = self.out
        out[:] = 0.0
        out[O_X1 : O_X1 + 3] = self.sto.x1
        out[O_ONSET : O_ONSET + 3] = out[O_AONSET : O_AONSET + 3] = math.nan
        out[O_THR : O_THR + 3] = math.inf
        out[O_LEARNING] = ps[P_LEARNING]
        return estimate_from(out)

    def estimate(self) -> Estimate:
        """The estimate of the last :meth:`reset` or :meth:`update`."""
        return estimate_from(self.out)

    def update(self, y, u_prev, t: float, nn_velocity=None) -> Estimate:
        """Advance t_{k-1} -> t_k with y_k (rad) and the torque applied over the step (N·m).

        ``nn_velocity`` (core-only analysis): the true velocity at t_k to train the NN on,
        to measure what using x̂2 instead costs.  The node never passes it.
        """
        t = float(t)
        dt = t - self.t
        if not dt > 0.0:
            raise ValueError(f"time must increase: t = {t!r} after {self.t!r}")
        if self.robust:
            self.eso.set_step(step_length(dt, self.tick))
        v = ZERO if nn_velocity is None else floats3(nn_velocity)
        observer_step(
            *self.kernel_args(),
            floats3(y),
            floats3(u_prev),
            t,
            nn_velocity is not None,
            v,
            self.out,
        )
        return estimate_from(self.out)


def warm_up(params: ObserverParams) -> None:
    """Load the compiled tick (numba: from its cache, or compiled, 10 ms to seconds) on a
    throwaway pipeline of these parameters, so that a node's first tick does not pay it."""
    import copy

    pipe = ObserverPipeline(copy.deepcopy(params))
    pipe.reset(ZERO)
    pipe.update(ZERO, ZERO, pipe.tick)


# Cached compiled code of this module that calls into changed modules is compiled anew.
refresh(globals())
