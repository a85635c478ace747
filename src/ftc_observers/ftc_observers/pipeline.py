"""The observer pipeline of one graph tick: NN uncertainty estimate, state observer, diagnosis.

One :class:`ObserverPipeline` serves the ``observer`` node and the headless run
(docs/graph_contract.md, "The same loop without ROS")::

    est = pipe.reset(y0)                         # k = 0: x̂1 = y0, x̂2 = 0
    est = pipe.update(y_k, tau_{k-1}, t_k)       # every tick

It runs one of two methods (``ObserverParams.method``; docs/observers.md):

``robust`` (the default), within ``update`` (t_{k-1} -> t_k, step h):

1. Δ̂ = Ŵσ(V̂ x̄_{k-1}), x̄ without the torque: the uncertainty estimate of a network
   trained once on fault-free operation (loaded frozen by default).
2. extended-state observer step (:mod:`ftc_observers.eso`, bandwidth designed against the
   sensor's noise) with y_k: x̂1, x̂2, the disturbance d̂ (``z_eq``) and its rate; the fault
   estimate published for the controller is d̂ advanced by ``eso_lead`` steps.
3. NN observer state ω (eq. 8); eq. 10-11 only while learning and no residual is above
   its threshold.
4. diagnosis (:class:`~ftc_observers.diagnosis.NoiseModelDiagnoser`) of d̂ and of the
   torque-space M(x̂1)d̂, each also low-passed, with thresholds from the model bound and the
   noise model.

``paper`` (the paper's method, Van & Kang 2013, Sec. 3-5.1):

1. Δ̂ = Ŵσ(V̂ x̄_{k-1}), x̄_{k-1} = [y_{k-1}, x̂2_{k-1}, τ_{k-1}] (eq. 9/14): the uncertainty
   estimate used over the step, and the value published for t_k.
2. super-twisting step (eq. 15) with y_k; EOI z_eq (eq. 20) and z̄ (eq. 21) = φ̂ (eq. 23).
3. NN observer state ω (eq. 8) and, during the learning phase, eq. 10-11 with
   ω̃ = x̂2_k - ω_k: the STO's velocity estimate stands in for the unmeasured x2.
4. diagnosis of φ̂ (:class:`~ftc_observers.diagnosis.FaultDiagnoser`).

The tick is one compiled function, :func:`observer_step` (numba), on the state arrays of
the parts; :class:`ObserverPipeline` holds them and :meth:`ObserverPipeline.kernel_args`
hands them to a compiled loop (``ftc_analysis.closed_loop``), which so runs the node's code.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numba import njit

from arm_model import dynamics as dyn
from ftc_common.lockstep import WAIT_REPORT_AFTER
from ftc_common.parameters import JOINTS, NODE_ONLY, ROBOT, Param, build, joint_default, period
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
from ftc_observers.nn_observer import (
    NNUncertaintyObserver,
    nn_learn,
    nn_output,
    nn_state_step,
    robot_name,
)
from ftc_observers.state import PER_JOINT, Layout, at, floats, model_work
from ftc_observers.super_twisting import SCHEMES, SuperTwistingObserver
from puma560_model.jit import entry, refresh
from puma560_model.sensors import SENSOR_PRESET_NAMES, measurement_error_std, resolve_sensor

#: Diagnosis methods: ``robust`` (extended-state observer tuned to the sensor noise,
#: thresholds from a stated model bound and the noise model, armed from start-up, actuator
#: space isolation) and ``paper`` (super-twisting observer and EOI of eq. 15-23, thresholds
#: calibrated on a fault-free window after learning).
METHODS = ("robust", "paper")
#: NN weights trained once on fault-free operation of the simulated PUMA 560 (robot
#: puma560_3dof, 3 joints) over varied trajectories (bench/diagnosis_pretrain.py); the
#: robust method loads them by default.
PRETRAINED_WEIGHTS = Path(__file__).resolve().parent / "data" / "nn_weights_puma560_3dof.npz"
#: The packaged weights of every robot: data/nn_weights_<robot>.npz (the other shipped arms'
#: made by ``python -m ftc_analysis.fit_diagnosis --robot <robot>``).
WEIGHTS_DIR = PRETRAINED_WEIGHTS.parent


def pretrained_weights(robot: str) -> Path | None:
    """The packaged NN weights of ``robot`` (its name as ``arm_model`` gives it), or None
    when none ship for it."""
    path = WEIGHTS_DIR / f"nn_weights_{robot_name(robot)}.npz"
    return path if path.is_file() else None


@dataclass
class ObserverParams:
    """All parameters of the pipeline; defaults are the paper's values where it gives one.

    Per-joint tuples have one value per joint of ``robot``; a default whose values are all
    equal is repeated for an arm of another joint count (:meth:`joint_values`)."""

    #: The arm (arm_model robot name or path): sizes the per-joint values and gives f.
    robot: str = "puma560_3dof"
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

    def joint_values(self, name: str, n: int) -> tuple:
        """The per-joint field ``name`` for an arm of n joints: as given when it has n values;
        its table default repeated if that is uniform (else ValueError: the PUMA preset's
        values must be given for another arm); ValueError for any other length."""
        v = tuple(float(x) for x in getattr(self, name))
        if len(v) == n:
            return v
        param = next(q for q in NODE_PARAMETERS if (q.field or q.name) == name)
        if v == tuple(param.default):
            return tuple(float(x) for x in joint_default(param, n, "ftc_observers"))
        raise ValueError(
            f"ftc_observers.{param.name} must have {n} values (one per joint of robot "
            f"{self.robot}), got {len(v)}: {list(v)}"
        )


#: Parameters of the ``observer`` node (``ros2 param describe /ftc_observers <name>``): the one
#: source of :class:`ObserverParams` (:func:`params_from_values`) and of the README's table.
NODE_PARAMETERS = (
    ROBOT,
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
        length=JOINTS,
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
        length=JOINTS,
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
        length=JOINTS,
        units="rad/s²",
    ),
    Param(
        "diag_torque_bound",
        [2.5, 2.5, 1.0],
        "robust: bound of the normal-operation torque residual |M (Delta - Delta_hat)| "
        "per actuator, for actuator-space isolation.",
        0.0,
        1e6,
        length=JOINTS,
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
    """The observer's outputs at t_k (per-joint fields: tuples of the arm's n joints)."""

    x1_hat: tuple  #: position estimate (rad)
    x2_hat: tuple  #: velocity estimate (rad/s)
    delta_hat: tuple  #: NN uncertainty estimate Δ̂ used over [t_{k-1}, t_k] (rad/s²)
    fault_hat: tuple  #: filtered EOI z̄_eq = φ̂ (eq. 22/23, rad/s²)
    z_eq: tuple  #: raw EOI α s (eq. 20, rad/s²)
    status: tuple  #: per joint: 0 normal, 1 fault detected and isolated
    detection_time: tuple  #: per joint: onset estimate (s), or nan
    learning: bool  #: NN still learning
    thresholds: tuple = ()  #: detection thresholds (rad/s²)
    #: torque-space fault estimate (N·m): M(x̂1) d̂, the one the robust method's actuator
    #: test judges; M(x̂1) φ̂ for the paper method (no actuator test).
    torque_fault_hat: tuple = ()
    #: robust: per-actuator flags and onset estimates (s).  Paper method: 0 and nan.
    actuator_status: tuple = ()
    actuator_detection_time: tuple = ()


# Configuration array of observer_step (floats; flags 0/1): its scalars, then the robust
# diagnoser's per-joint noise stds and bounds.
CONFIG_LAYOUT = Layout(
    ("tick", 1), ("robust", 1), ("implicit", 1), ("alpha", 1), ("lambda", 1), ("filter", 1),
    ("learn_start", 1), ("learn_duration", 1), ("stop_on_fault", 1),
    ("diag", 5),  # FaultDiagnoser.config()
    ("r_z", 1), ("r_persistence", 1), ("r_startup", 1),  # NoiseModelDiagnoser's
    ("eso_lead", 1),  # robust: fault estimate d̂ + lead h d̂' (steps ahead)
    ("rslow_c", 1),  # NoiseModelDiagnoser's low-passed test: its coefficient c
    ("r_sigma", PER_JOINT), ("r_bound", PER_JOINT),  # NoiseModelDiagnoser: sigma, torque bound
    ("rslow_sigma", PER_JOINT),  # the low-passed test's sigma
)  # fmt: skip
C_TICK, C_ROBUST, C_IMPLICIT, C_ALPHA, C_LAMBDA, C_FILTER = CONFIG_LAYOUT.scalars(
    "tick", "robust", "implicit", "alpha", "lambda", "filter"
)
C_LEARN_START, C_LEARN_DURATION, C_STOP_ON_FAULT = CONFIG_LAYOUT.scalars(
    "learn_start", "learn_duration", "stop_on_fault"
)
C_DIAG, C_RZ, C_RPERSISTENCE, C_RSTARTUP = CONFIG_LAYOUT.scalars(
    "diag", "r_z", "r_persistence", "r_startup"
)
C_DIAG_WIDTH = CONFIG_LAYOUT.width("diag", 0)  # the values of FaultDiagnoser.config()
C_ESO_LEAD, C_RSLOW_C = CONFIG_LAYOUT.scalars("eso_lead", "rslow_c")
#: per joint (offset pairs, state.at)
C_RSIGMA, C_RBOUND, C_RSLOW_SIGMA = CONFIG_LAYOUT.offsets("r_sigma", "r_bound", "rslow_sigma")
# Pipeline state array: t0, t (s), learning, stopped (learning stopped on a flagged fault),
# trained (weights loaded), and the velocity fed to the NN (n, rad/s).
PSTATE_LAYOUT = Layout(
    ("t0", 1), ("t", 1), ("learning", 1), ("stopped", 1), ("trained", 1), ("vnn", PER_JOINT)
)
P_T0, P_T, P_LEARNING, P_STOPPED, P_TRAINED = PSTATE_LAYOUT.scalars(
    "t0", "t", "learning", "stopped", "trained"
)
P_VNN = PSTATE_LAYOUT.offset("vnn")
# Output array: the Estimate's fields, n values each (LEARNING: 1), offset pairs (state.at).
OUT_LAYOUT = Layout(
    *((k, PER_JOINT) for k in ("x1", "x2", "delta", "fault", "zeq", "status", "onset")),
    ("learning", 1),
    *((k, PER_JOINT) for k in ("thr", "torque", "astatus", "aonset")),
)
O_X1, O_X2, O_DELTA, O_FAULT, O_ZEQ, O_STATUS, O_ONSET = OUT_LAYOUT.offsets(
    "x1", "x2", "delta", "fault", "zeq", "status", "onset"
)
O_LEARNING, O_THR, O_TORQUE, O_ASTATUS, O_AONSET = OUT_LAYOUT.offsets(
    "learning", "thr", "torque", "astatus", "aonset"
)
# Scratch rows of observer_step (``work``: WORK_ROWS x n), widths in rows: Δ̂, the fault
# estimate, ω̃, the torque-space estimate, y_{k-1}, and two rows for the parts' own scratch.
WORK_LAYOUT = Layout(
    ("delta", 1), ("fault", 1), ("err", 1), ("torque", 1), ("yprev", 1), ("part", 2)
)
W_DELTA, W_FAULT, W_ERR, W_TORQUE, W_YPREV, W_PART = WORK_LAYOUT.scalars(*WORK_LAYOUT.names)
WORK_ROWS = WORK_LAYOUT.size_for(0)


def config_size(n: int) -> int:
    """Length of the configuration array for n joints."""
    return CONFIG_LAYOUT.size_for(n)


def pstate_size(n: int) -> int:
    """Length of the pipeline state array for n joints."""
    return PSTATE_LAYOUT.size_for(n)


def out_size(n: int) -> int:
    """Length of the output array for n joints."""
    return OUT_LAYOUT.size_for(n)


@njit(cache=True, error_model="numpy")
def step_length(dt: float, tick: float) -> float:
    """The step the observer integrates over: the tick when dt is the tick within 1e-6."""
    return tick if abs(dt - tick) <= 1e-6 * tick else dt


@njit(cache=True, error_model="numpy")
def _learning(cfg, ps, t):
    """True while eq. 10-11 run over the step from t: learning_start <= t - t0 < end."""
    rel = t - ps[P_T0]
    start, dur = cfg[C_LEARN_START], cfg[C_LEARN_DURATION]
    return ps[P_TRAINED] == 0.0 and dur > 0.0 and start - 1e-9 <= rel < start + dur


@njit(cache=True, error_model="numpy")
def _frozen(cfg, ps, t):
    """The weights are final (W0, V0 of eq. 13-14): loaded, no learning, or learning over."""
    dur = cfg[C_LEARN_DURATION]
    return ps[P_TRAINED] != 0.0 or dur <= 0.0 or t - ps[P_T0] >= cfg[C_LEARN_START] + dur


@njit(cache=True, error_model="numpy")
def _put(out, off, v):
    for i in range(v.shape[0]):
        out[off + i] = v[i]


@njit(cache=True, error_model="numpy")
def _put_times(out, off, s, src, t0, n):
    """n times (s) from a diagnoser state at ``src``, shifted by t0 (it counts from 0)."""
    for i in range(n):
        out[off + i] = s[src + i] + t0


@njit(cache=True, error_model="numpy")
def observer_step(
    cfg, ps, sto, eso, gains, V, W, inv_s, inv_k, rho, k, xbar, sig, omega, dgs, rds,
    model, mw, work, y, u, t, use_nn_velocity, nn_velocity, out,
):  # fmt: skip
    """One tick t_{k-1} -> t_k of the module docstring on the parts' state arrays.

    ``model``: the arm (``arm_model.dynamics.Dynamics``); ``mw`` (``state.model_work``)
    and ``work`` (WORK_ROWS x n) scratch.  ``y``: y_k (rad); ``u``: the torque over the
    step (N·m), arrays of n; ``t``: t_k (s, > the state's t); ``nn_velocity`` (used when
    ``use_nn_velocity``): the velocity to train the NN on instead of x̂2.  Writes the
    Estimate's fields to ``out`` (offsets O_*).
    """
    n = y.shape[0]
    h = step_length(t - ps[P_T], cfg[C_TICK])
    robust = cfg[C_ROBUST] != 0.0
    src = eso if robust else sto  # both keep the last measurement at offset 0
    y_prev = work[W_YPREV]
    for i in range(n):
        y_prev[i] = src[i]
    o_v = at(P_VNN, n)
    v_prev = ps[o_v : o_v + n]  # rewritten only after its last use
    learning = ps[P_LEARNING] != 0.0
    part = work[W_PART : W_PART + 2]  # WORK_LAYOUT's two "part" rows
    delta_hat = nn_output(V, W, inv_s, xbar, sig, y_prev, v_prev, u, work[W_DELTA])
    if robust:
        x1, x2, d = es.eso_step(eso, gains, model, mw, part, y, u, delta_hat, h)
        z_eq = d
        lead = cfg[C_ESO_LEAD] * h
        fault_hat = work[W_FAULT]
        o_d1 = at(es.D1, n)
        for i in range(n):
            fault_hat[i] = d[i] + lead * eso[o_d1 + i]
    else:
        x1, x2, z_eq, fault_hat = st.sto_step(
            sto, model, mw, part, y, u, delta_hat, h, cfg[C_ALPHA], cfg[C_LAMBDA],
            cfg[C_FILTER], cfg[C_IMPLICIT] != 0.0,
        )  # fmt: skip
    w = nn_state_step(omega, k, y_prev, v_prev, u, delta_hat, h, model, mw, part)
    v = nn_velocity if use_nn_velocity else x2
    stop = cfg[C_STOP_ON_FAULT] != 0.0
    if learning and not (robust and stop and rds[dg.AUX] != 0.0):
        err = work[W_ERR]
        for i in range(n):
            err[i] = v[i] - w[i]
        nn_learn(V, W, xbar, sig, inv_k, rho, err, h, part[0])
    _put(ps, o_v, v)
    ps[P_T] = t
    t0 = ps[P_T0]
    _put(out, at(O_X1, n), x1)
    _put(out, at(O_X2, n), x2)
    _put(out, at(O_DELTA, n), delta_hat)
    _put(out, at(O_FAULT, n), fault_hat)
    _put(out, at(O_ZEQ, n), z_eq)
    m = dyn.mass_matrix_into(mw[0], model, x1)
    o_torque, o_astatus, o_aonset = at(O_TORQUE, n), at(O_ASTATUS, n), at(O_AONSET, n)
    if robust:
        o_s, o_b, o_ss = at(C_RSIGMA, n), at(C_RBOUND, n), at(C_RSLOW_SIGMA, n)
        dg.noise_model_update(
            rds, t - t0, d, m, True, cfg[o_s : o_s + n], cfg[o_b : o_b + n], cfg[C_RZ],
            cfg[C_RPERSISTENCE], cfg[C_RSTARTUP], cfg[o_ss : o_ss + n], cfg[C_RSLOW_C], part,
        )  # fmt: skip
        r_st, r_ast = at(dg.STATUS, n), at(dg.A_STATUS, n)
        for i in range(n):
            if stop and (rds[r_st + i] != 0.0 or rds[r_ast + i] != 0.0):
                ps[P_STOPPED] = 1.0
        ps[P_LEARNING] = 1.0 if _learning(cfg, ps, t) and ps[P_STOPPED] == 0.0 else 0.0
        diag = rds
        o_tq = at(dg.TORQUE, n)
        _put(out, o_torque, rds[o_tq : o_tq + n])
        _put(out, o_astatus, rds[r_ast : r_ast + n])
        _put_times(out, o_aonset, rds, at(dg.A_ONSET, n), t0, n)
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
        _put(out, o_torque, dyn.mass_times_into(work[W_TORQUE], m, fault_hat))
        for i in range(n):
            out[o_astatus + i] = 0.0
            out[o_aonset + i] = math.nan
    o_st = at(dg.STATUS, n)
    _put(out, at(O_STATUS, n), diag[o_st : o_st + n])
    _put_times(out, at(O_ONSET, n), diag, at(dg.ONSET, n), t0, n)
    out[at(O_LEARNING, n)] = ps[P_LEARNING]
    o_thr = at(dg.THR, n)
    _put(out, at(O_THR, n), diag[o_thr : o_thr + n])


def estimate_from(out, n: int) -> Estimate:
    """The :class:`Estimate` written by :func:`observer_step` to ``out`` (n joints)."""
    v = out.tolist()  # Python floats

    def get(off, cast=None):
        o = off[0] * n + off[1]
        return tuple(v[o : o + n]) if cast is None else tuple(map(cast, v[o : o + n]))

    return Estimate(
        get(O_X1),
        get(O_X2),
        get(O_DELTA),
        get(O_FAULT),
        get(O_ZEQ),
        get(O_STATUS, int),
        get(O_ONSET),
        bool(v[at(O_LEARNING, n)]),
        get(O_THR),
        get(O_TORQUE),
        get(O_ASTATUS, int),
        get(O_AONSET),
    )


def _sensor(p: ObserverParams, n: int) -> tuple:
    """(resolution per joint (rad), noise std (rad)) of the sensor the robust method designs
    against."""
    if p.sensor_preset == "none":
        return p.joint_values("sensor_resolution", n), p.sensor_noise_std
    res, sd = resolve_sensor(p.sensor_preset)
    if len(res) != n:
        raise ValueError(
            f"ftc_observers.sensor_preset {p.sensor_preset} has {len(res)} joints, robot "
            f"{p.robot} {n}: use sensor_preset none with sensor_resolution and "
            "sensor_noise_std"
        )
    return tuple(res), sd


class ObserverPipeline:
    """NN observer + super-twisting observer + diagnosis, advanced once per graph tick."""

    def __init__(self, params: ObserverParams | None = None, tick: float | None = None):
        self.params = p = params or ObserverParams()
        if tick is not None:
            p.tick = float(tick)
        p.validate()
        self.tick = p.tick
        self.robust = p.method == "robust"
        #: the arm (arm_model.dynamics.Dynamics) and its joint count
        self.model = model = dyn.load(p.robot)
        self.n = n = int(model.chain.mass.shape[0])
        zero = (0.0,) * n
        packaged = not p.weights_file and self.robust and p.nn_pretrained
        pretrained = pretrained_weights(p.robot) if packaged else None
        if packaged and pretrained is None:
            raise ValueError(
                f"robot {robot_name(p.robot)}: no pretrained NN weights ship for it "
                f"({WEIGHTS_DIR.name}/nn_weights_{robot_name(p.robot)}.npz), and the robust "
                "method with nn_pretrained true loads them. Make them from fault-free "
                f"operation: python -m ftc_analysis.fit_diagnosis --robot {p.robot} (it also "
                "prints the diag_model_bound and diag_torque_bound to use), or pass a file as "
                "weights_file, or set nn_pretrained false to learn in the run"
            )
        nn_k = p.joint_values("nn_k", n)
        self.sto = SuperTwistingObserver(p.alpha, p.lam, p.filter_time_constant, p.scheme, model)
        if self.robust:
            res, sd = _sensor(p, n)
            model_bound = p.joint_values("diag_model_bound", n)
            torque_bound = p.joint_values("diag_torque_bound", n)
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
            self.eso = ExtendedStateObserver(self.eso_bandwidths, p.tick, p.eso_order, model)
            self.rdiag = NoiseModelDiagnoser(
                [x[0] for x in noise],
                [x[1] for x in noise],
                p.tick,
                model_bound,
                torque_bound,
                p.diag_z,
                p.diag_confirm_ticks,
                p.diag_startup_time,
                [x[0] for x in slow_noise],
                [x[1] for x in slow_noise],
                p.diag_slow_time_constant,
            )
        # a loaded network's size is its file's (packaged or weights_file); ``hidden`` sizes
        # a network learnt from its initial weights
        source = p.weights_file or pretrained or ""
        hidden = weights_hidden(source) if source else p.hidden
        self.nn = NNUncertaintyObserver(
            hidden, nn_k, p.rho, p.nn_input_scale, p.nn_init_scale, p.nn_seed,
            p.nn_torque_input, p.robot,
        )  # fmt: skip
        #: the paper method's diagnoser (observer_step takes its array for either method)
        self.cdiag = FaultDiagnoser(
            p.diag_startup_time,
            p.diag_calibration_time,
            p.diag_factor,
            p.diag_floor,
            p.diag_persistence,
            n,
        )
        if not self.robust:  # observer_step takes the robust parts' arrays for either method
            self.eso = ExtendedStateObserver((1.0,) * n, p.tick, 1, model)
            self.rdiag = NoiseModelDiagnoser(zero, zero, p.tick, zero, zero, 1.0, 1, 0.0)
        #: the active diagnoser (the node reads phase, thresholds, flag_time)
        self.diag = self.rdiag if self.robust else self.cdiag
        self.config = cfg = np.zeros(config_size(n))
        cfg[C_TICK], cfg[C_ROBUST], cfg[C_IMPLICIT] = p.tick, self.robust, p.scheme == "implicit"
        cfg[C_ALPHA], cfg[C_LAMBDA], cfg[C_FILTER] = p.alpha, p.lam, p.filter_time_constant
        cfg[C_LEARN_START], cfg[C_LEARN_DURATION] = p.learning_start, p.learning_duration
        cfg[C_STOP_ON_FAULT] = p.learning_stop_on_fault
        cfg[C_ESO_LEAD] = p.eso_lead
        cfg[C_DIAG : C_DIAG + C_DIAG_WIDTH] = self.cdiag.config()
        sigma, bound, z, persistence, startup, slow_sigma, slow_c = self.rdiag.config()
        cfg[C_RZ], cfg[C_RPERSISTENCE], cfg[C_RSTARTUP] = z, persistence, startup
        cfg[C_RSLOW_C] = slow_c
        for off, v in ((C_RSIGMA, sigma), (C_RBOUND, bound), (C_RSLOW_SIGMA, slow_sigma)):
            cfg[at(off, n) : at(off, n) + n] = v
        self.pstate = np.zeros(pstate_size(n))
        self.out = np.zeros(out_size(n))
        self.model_work = model_work(n)
        self.work = np.zeros((WORK_ROWS, n))
        if p.weights_file:
            self.load_weights(p.weights_file)
        elif pretrained is not None:
            self.load_weights(pretrained)
        # observer_step's compiled entry for its arguments' types (the arrays above keep
        # their types): a per-tick call without numba's typing of the model's and the
        # state's arrays (puma560_model.jit.entry).
        z = np.zeros(n)
        self._step = entry(observer_step, *self.kernel_args(), z, z, 0.0, False, z, self.out)
        self.reset(zero)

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
        """The arrays :func:`observer_step` works on (before its y, u, t arguments), the
        arm's model among them."""
        nn = self.nn
        return (
            self.config, self.pstate, self.sto.state, self.eso.state, self.eso.gains, nn.V,
            nn.W, nn.inv_s, nn.inv_k, nn.rho_array, nn.k_array, nn.xbar, nn.sig,
            nn.omega_state, self.cdiag.state, self.rdiag.state, self.model, self.model_work,
            self.work,
        )  # fmt: skip

    def reset(self, y0, t0: float = 0.0, nn_velocity=None) -> Estimate:
        """k = 0: x̂1 = y0 (rad), x̂2 = 0, ω = 0, filters and diagnosis cleared.

        ``nn_velocity`` (core-only analysis): feed the NN this velocity instead of x̂2.
        """
        n = self.n
        y0 = floats(y0, n, "y0")
        ps = self.pstate
        ps[P_T0] = ps[P_T] = float(t0)
        self.sto.reset(y0)
        self.nn.reset(np.zeros(n))
        self.diag.reset()
        ps[P_STOPPED] = 0.0  # robust: learning stopped on a flagged fault
        self.eso.reset(y0)
        self.eso.set_step(self.tick)
        o = at(P_VNN, n)
        ps[o : o + n] = floats(nn_velocity, n, "nn_velocity") if nn_velocity is not None else 0.0
        ps[P_LEARNING] = _learning(self.config, ps, float(t0))
        out = self.out
        out[:] = 0.0
        out[at(O_X1, n) : at(O_X1, n) + n] = self.sto.x1
        for off in (O_ONSET, O_AONSET):
            out[at(off, n) : at(off, n) + n] = math.nan
        out[at(O_THR, n) : at(O_THR, n) + n] = math.inf
        out[at(O_LEARNING, n)] = ps[P_LEARNING]
        return estimate_from(out, n)

    def estimate(self) -> Estimate:
        """The estimate of the last :meth:`reset` or :meth:`update`."""
        return estimate_from(self.out, self.n)

    def update(self, y, u_prev, t: float, nn_velocity=None) -> Estimate:
        """Advance t_{k-1} -> t_k with y_k (rad) and the torque applied over the step (N·m),
        n values each (ValueError for another length).

        ``nn_velocity`` (core-only analysis): the true velocity at t_k to train the NN on,
        to measure what using x̂2 instead costs.  The node never passes it.
        """
        n = self.n
        y = floats(y, n, "y")
        u = floats(u_prev, n, "u_prev")
        t = float(t)
        dt = t - self.t
        if not dt > 0.0:
            raise ValueError(f"time must increase: t = {t!r} after {self.t!r}")
        if self.robust:
            self.eso.set_step(step_length(dt, self.tick))
        v = np.zeros(n) if nn_velocity is None else floats(nn_velocity, n, "nn_velocity")
        self._step(*self.kernel_args(), y, u, t, nn_velocity is not None, v, self.out)
        return estimate_from(self.out, n)


def warm_up(params: ObserverParams) -> None:
    """Load the compiled tick (numba: from its cache, or compiled, 10 ms to seconds) on a
    throwaway pipeline of these parameters, so that a node's first tick does not pay it."""
    import copy

    pipe = ObserverPipeline(copy.deepcopy(params))
    zero = np.zeros(pipe.n)
    pipe.reset(zero)
    pipe.update(zero, zero, pipe.tick)


# Cached compiled code of this module that calls into changed modules is compiled anew.
refresh(globals())
