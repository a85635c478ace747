"""Fault detection, isolation and identification from the fault estimate φ̂ = z̄_eq.

The paper reads detection off its Fig. 4.  The rule here, per joint i:

1. **Start-up**: until ``startup_time`` (s) the observer is converging from x̂2(0) = 0 and
   its residual says nothing; it is ignored.
2. **Calibration**: the first ``calibration_time`` seconds after both the start-up and
   the NN's learning phase have ended (the NN frozen, eq. 13-14) are assumed fault-free.
   The threshold is ``τ_i = factor * max |φ̂_i| + floor`` over that window (rad/s²): the
   largest normal-operation residual ε_i = Δ_i - Δ̂_i seen, with a safety factor for
   trajectories not seen in the window, plus a floor against a window that happened
   to be quiet.
3. **Detection and isolation**: once armed, joint i is flagged when |φ̂_i| > τ_i on
   ``persistence`` consecutive ticks; the flag latches (a fault is a lasting change of
   the dynamics, and the FTC acts on it).  The flagged joints are the isolated ones.
4. **Identification**: the onset estimate is the time of the first tick of the
   persistent run; the size and shape are φ̂ itself (eq. 23).

No residual is judged before the thresholds exist: faults during start-up, learning or
calibration are not detected (they would be learnt as normal behaviour).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ftc_observers.state import PER_JOINT, Layout, at, floats, values
from puma560_model.jit import refresh

NAN = float("nan")

PHASE_STARTUP, PHASE_CALIBRATING, PHASE_ARMED = "startup", "calibrating", "armed"
PHASES = (PHASE_STARTUP, PHASE_CALIBRATING, PHASE_ARMED)

# Both diagnosers keep their state in one float array (compiled updates, numba): three
# scalars, the phase code (index in PHASES), ARMED_TIME (s) and AUX (see below), then
# quantities of one value per joint/actuator (offsets as state.Layout pairs).
_COMMON = (
    ("phase", 1), ("armed_time", 1), ("aux", 1),
    *((name, PER_JOINT) for name in ("thr", "status", "onset", "flag", "run", "mark")),
)  # fmt: skip
# FaultDiagnoser: AUX = calibration start (s), MARK = start of the current run (s), then
# PEAK = the calibration window's largest |φ̂| (rad/s²).
CALIBRATED_LAYOUT = Layout(*_COMMON, ("peak", PER_JOINT))
# NoiseModelDiagnoser: AUX = suspect (0/1), MARK = last quiet tick (s); the actuator-space
# test: A_THR .. A_MARK, and TORQUE = τ̂_f (N·m); the low-passed tests: SLOW = d̄ (rad/s²),
# their thresholds, runs and quiet marks (joint view S_*, actuator view SA_*).
_NOISE_NAMES = (
    "a_thr", "a_status", "a_onset", "a_flag", "a_run", "a_mark", "torque",
    "slow", "s_thr", "s_run", "s_mark", "sa_thr", "sa_run", "sa_mark",
)  # fmt: skip
NOISE_MODEL_LAYOUT = Layout(*_COMMON, *((name, PER_JOINT) for name in _NOISE_NAMES))

# The common part's offsets are the same in both layouts (declared first in each).
_L = NOISE_MODEL_LAYOUT
PHASE, ARMED_TIME, AUX = _L.scalars("phase", "armed_time", "aux")
THR, STATUS, ONSET, FLAG, RUN, MARK = _L.offsets("thr", "status", "onset", "flag", "run", "mark")
PEAK = CALIBRATED_LAYOUT.offset("peak")
A_THR, A_STATUS, A_ONSET, A_FLAG, A_RUN, A_MARK, TORQUE = _L.offsets(
    "a_thr", "a_status", "a_onset", "a_flag", "a_run", "a_mark", "torque"
)
SLOW, S_THR, S_RUN, S_MARK, SA_THR, SA_RUN, SA_MARK = _L.offsets(
    "slow", "s_thr", "s_run", "s_mark", "sa_thr", "sa_run", "sa_mark"
)


def calibrated_size(n: int) -> int:
    """Length of a :class:`FaultDiagnoser` state for n joints (3 + 7 n)."""
    return CALIBRATED_LAYOUT.size_for(n)


def noise_model_size(n: int) -> int:
    """Length of a :class:`NoiseModelDiagnoser` state for n joints (3 + 20 n)."""
    return NOISE_MODEL_LAYOUT.size_for(n)


def _fill(s, off, n, value) -> None:
    o = at(off, n)
    s[o : o + n] = value


def _new_state(size: int, n: int) -> np.ndarray:
    """A cleared state: phase startup, thresholds inf, times nan, counters and flags 0."""
    s = np.zeros(size)
    s[ARMED_TIME] = NAN
    _fill(s, THR, n, math.inf)
    s[at(ONSET, n) : at(MARK, n) + n] = NAN
    _fill(s, RUN, n, 0.0)
    if size == calibrated_size(n):
        s[AUX] = NAN  # calibration start
    else:
        _fill(s, A_THR, n, math.inf)
        s[at(A_ONSET, n) : at(A_MARK, n) + n] = NAN
        _fill(s, A_RUN, n, 0.0)
        for off in (S_THR, SA_THR):
            _fill(s, off, n, math.inf)
        for off in (S_MARK, SA_MARK):
            _fill(s, off, n, NAN)
    return s


@njit(cache=True, error_model="numpy")
def calibrated_update(s, t, phi_hat, learning, startup, calibration, factor, floor, persistence):
    """One tick of :class:`FaultDiagnoser` on its state array ``s`` (module docstring);
    ``phi_hat``: φ̂ (n, rad/s²)."""
    n = phi_hat.shape[0]
    thr, status, onset, flag = at(THR, n), at(STATUS, n), at(ONSET, n), at(FLAG, n)
    run, mark, peak = at(RUN, n), at(MARK, n), at(PEAK, n)
    if s[PHASE] == 0.0:
        if t >= startup and not learning:
            s[PHASE] = 1.0
            s[AUX] = t
        else:
            return
    if s[PHASE] == 1.0:
        for i in range(n):
            a = abs(phi_hat[i])
            if a > s[peak + i]:
                s[peak + i] = a
        if t - s[AUX] >= calibration - 1e-9:
            for i in range(n):
                s[thr + i] = factor * s[peak + i] + floor
            s[PHASE] = 2.0
            s[ARMED_TIME] = t
        return
    for i in range(n):
        if s[status + i] != 0.0:
            continue
        if abs(phi_hat[i]) > s[thr + i]:
            if s[run + i] == 0.0:
                s[mark + i] = t
            s[run + i] += 1.0
            if s[run + i] >= persistence:
                s[status + i], s[onset + i], s[flag + i] = 1.0, s[mark + i], t
        else:
            s[run + i] = 0.0


class FaultDiagnoser:
    """The rule of the module docstring for n joints.

    Parameters
    ----------
    startup_time : float
        Residuals before this time (s) are ignored.
    calibration_time : float
        Length (s) of the fault-free window the thresholds are taken from.
    factor : float
        Safety factor on the largest normal-operation residual.
    floor : float
        Added to every threshold (rad/s²).
    persistence : int
        Consecutive ticks above threshold that make a detection.
    joints : int or None
        The joint count n; None: the paper preset's (robot puma560_3dof).
    """

    def __init__(
        self,
        startup_time: float = 0.5,
        calibration_time: float = 2.0,
        factor: float = 2.0,
        floor: float = 0.1,
        persistence: int = 5,
        joints: int | None = None,
    ):
        if persistence < 1:
            raise ValueError("persistence must be >= 1")
        if min(startup_time, calibration_time, factor, floor) < 0.0:
            raise ValueError("startup_time, calibration_time, factor and floor must be >= 0")
        self.startup_time = float(startup_time)
        self.calibration_time = float(calibration_time)
        self.factor, self.floor = float(factor), float(floor)
        self.persistence = int(persistence)
        self.n = _joints(joints)
        self.reset()

    def reset(self) -> None:
        self.state = _new_state(calibrated_size(self.n), self.n)

    phase = property(lambda self: PHASES[int(self.state[PHASE])])
    calibration_start = property(lambda self: float(self.state[AUX]))
    armed_time = property(lambda self: float(self.state[ARMED_TIME]))
    #: Detection thresholds (rad/s²), inf until armed.
    thresholds = property(lambda self: values(self.state, THR, self.n))
    status = property(lambda self: values(self.state, STATUS, self.n, int))
    #: Identified onset (s), nan = none.
    onset = property(lambda self: values(self.state, ONSET, self.n))
    #: Time the detection was declared (s), nan = none.
    flag_time = property(lambda self: values(self.state, FLAG, self.n))

    def update(self, t: float, phi_hat, learning: bool):
        """Feed φ̂ (n values) at time t (s); return (status, onset) per joint (0/1, s or nan)."""
        calibrated_update(
            self.state,
            float(t),
            floats(phi_hat, self.n, "phi_hat"),
            bool(learning),
            *self.config(),
        )
        return self.status, self.onset

    def config(self) -> tuple:
        """The parameters as :func:`calibrated_update` takes them."""
        return (
            self.startup_time,
            self.calibration_time,
            self.factor,
            self.floor,
            float(self.persistence),
        )


def _joints(joints) -> int:
    if joints is None:
        from ftc_common.parameters import ROBOT, robot_joints

        return robot_joints(ROBOT.default)
    if int(joints) < 1:
        raise ValueError(f"joints must be >= 1, got {joints!r}")
    return int(joints)


@njit(cache=True, error_model="numpy")
def _threshold_test(s, t, r, thr, st, on, fl, run, quiet, persistence):
    """Latched test |r_i| > thr_i on ``persistence`` ticks at state offsets st..quiet (array
    offsets for this n); returns whether any unflagged residual is above its threshold."""
    above = False
    for i in range(r.shape[0]):
        if s[st + i] != 0.0:
            continue
        a = abs(r[i])
        if a > thr[i]:
            above = True
            s[run + i] += 1.0
            if s[run + i] >= persistence:
                s[st + i], s[on + i], s[fl + i] = 1.0, s[quiet + i], t
        else:
            s[run + i] = 0.0
            if a <= 0.5 * thr[i]:
                s[quiet + i] = t
    return above


@njit(cache=True, error_model="numpy")
def _torque_view(m, v, sigma, torque_bound, z, tq, thr):
    """(M v, B + z sqrt(Σ_j M_ij² σ_j²)) per actuator into ``tq``, ``thr``: the torque-space
    residual (N·m) of an acceleration residual v and its thresholds."""
    n = v.shape[0]
    for i in range(n):
        t = m[i, 0] * v[0]
        a = m[i, 0] * sigma[0]
        sq = a * a
        for j in range(1, n):
            t += m[i, j] * v[j]
            a = m[i, j] * sigma[j]
            sq += a * a
        tq[i] = t
        thr[i] = torque_bound[i] + z * math.sqrt(sq)


@njit(cache=True, error_model="numpy")
def noise_model_update(
    s, t, d_hat, m, use_mass, sigma, torque_bound, z, persistence, startup, slow_sigma, slow_c,
    work,
):  # fmt: skip
    """One tick of :class:`NoiseModelDiagnoser` on its state array ``s``; ``d_hat`` (n,
    rad/s²); ``m`` is M(q̂) (n x n, kg·m², used when ``use_mass``); ``slow_c`` the low-pass
    coefficient of the second test (0: none) and ``slow_sigma`` the noise std of its d̄
    (rad/s²); ``work`` (2 x n) scratch."""
    n = d_hat.shape[0]
    slow = slow_c > 0.0
    o_slow = at(SLOW, n)
    if s[PHASE] == 0.0:
        if t < startup:
            return
        s[PHASE] = 2.0
        s[ARMED_TIME] = t
        for i in range(n):
            s[o_slow + i] = d_hat[i]  # the low-pass starts at the residual it is armed with
    st, on, fl, mark = at(STATUS, n), at(ONSET, n), at(FLAG, n), at(MARK, n)
    ast, aon, afl = at(A_STATUS, n), at(A_ONSET, n), at(A_FLAG, n)
    o_thr, o_sthr = at(THR, n), at(S_THR, n)
    thr = s[o_thr : o_thr + n]
    above = _threshold_test(s, t, d_hat, thr, st, on, fl, at(RUN, n), mark, persistence)
    d_bar = s[o_slow : o_slow + n]
    if slow:
        for i in range(n):
            s[o_slow + i] += slow_c * (d_hat[i] - s[o_slow + i])
        s_thr = s[o_sthr : o_sthr + n]
        if _threshold_test(s, t, d_bar, s_thr, st, on, fl, at(S_RUN, n), at(S_MARK, n),
                           persistence):  # fmt: skip
            above = True
    if use_mass:
        o_tq, o_athr, o_sathr = at(TORQUE, n), at(A_THR, n), at(SA_THR, n)
        tq, athr = s[o_tq : o_tq + n], s[o_athr : o_athr + n]
        _torque_view(m, d_hat, sigma, torque_bound, z, tq, athr)
        if _threshold_test(
            s, t, tq, athr, ast, aon, afl, at(A_RUN, n), at(A_MARK, n), persistence
        ):
            above = True
        if slow:
            tb, sathr = work[0], s[o_sathr : o_sathr + n]
            _torque_view(m, d_bar, slow_sigma, torque_bound, z, tb, sathr)
            if _threshold_test(
                s, t, tb, sathr, ast, aon, afl, at(SA_RUN, n), at(SA_MARK, n), persistence
            ):
                above = True
    flagged = False
    for i in range(n):
        if s[st + i] != 0.0 or s[ast + i] != 0.0:
            flagged = True
    s[AUX] = 1.0 if (above or flagged) else 0.0


class NoiseModelDiagnoser:
    """Detection on thresholds from a stated model-error bound and the sensor's noise model.

    Per joint i, the residual is the ESO's lumped-disturbance estimate
    d̂_i = ε_i + φ_i + n_i: ε = Δ − Δ̂ the model/NN residual, bounded by ``model_bound`` b_i
    (rad/s²) in normal operation, and n_i the part the measurement error puts into d̂, a
    zero-mean Gaussian process of std σ_i with one-step increment std σ'_i (both from the
    ESO's Lyapunov equation, :func:`ftc_observers.eso.disturbance_noise`).  The rule::

        joint i flagged  ⇔  |d̂_i| > τ_i = b_i + z σ_i  on ``persistence`` consecutive ticks

    **False-alarm rate.**  While |ε_i| ≤ b_i, |d̂_i| > τ_i needs |n_i| > z σ_i.  By Rice's
    formula the rate of such excursions of a stationary Gaussian process is
    2 ν0 exp(−z²/2) with ν0 = (σ'_i / h) / (2π σ_i) the zero-crossing rate; requiring
    ``persistence`` ticks only lowers it, so ``false_alarm_rate`` (1/s per joint) is an
    upper bound for the noise part.  The bound b_i is the design's statement about the
    model; excursions of ε beyond it are measured, not assumed (README).

    **Actuator space.**  The same test runs on the torque-space estimate τ̂_f = M(q̂) d̂ (N·m)
    with bound B_i (``torque_bound``) and the noise std of row i of M times n,
    sqrt(Σ_j M_ij² σ_j²): a torque fault on actuator j is M⁻¹ e_j τ_f in acceleration
    (coupled into every joint) but e_j τ_f in torque space, so ``actuator_status`` isolates
    it to actuator j.

    **Low-passed test** (``slow_time_constant`` T > 0).  Most of n is at the ESO's bandwidth
    and above, the faults to find are slower: the same two tests also run on
    d̄ = d̂ low-passed with time constant T (d̄_k = d̄_{k-1} + c (d̂_k − d̄_{k-1}),
    c = 1 − e^{−h/T}), with the noise std σ̄_i of d̄ (:func:`ftc_observers.eso.
    filtered_disturbance_noise`, 0.06–0.16 σ_i at T = 0.05 s for the encoders and noise
    levels of the README) in place of σ_i.  A small fault is flagged when d̄ crosses
    b + z σ̄ (about T ln 2 after the onset for a step of twice that), a large one still when
    d̂ crosses b + z σ.  ``false_alarm_rate`` adds both tests' Rice bounds.

    **Onset estimate** (identification, not the flag time): the last tick before the flag at
    which the residual that raised it was at most half its threshold.  ``flag_time`` is
    when the flag was raised (after ``persistence`` ticks above threshold).

    Armed from ``startup_time`` (s) whatever the NN does: there is no calibration window.
    ``suspect`` is True while any residual is above its threshold (the pipeline pauses the
    NN's learning then) and stays True once a joint is flagged.
    """

    def __init__(
        self,
        noise_std,
        increment_std,
        tick: float,
        model_bound,
        torque_bound,
        z: float = 6.0,
        persistence: int = 5,
        startup_time: float = 0.5,
        slow_noise_std=None,
        slow_increment_std=None,
        slow_time_constant: float = 0.0,
    ):
        n = self.n = len(noise_std)
        if n < 1:
            raise ValueError("noise_std must have one value per joint")
        if slow_noise_std is None:
            slow_noise_std = (0.0,) * n
        if slow_increment_std is None:
            slow_increment_std = (0.0,) * n
        for name, v in (
            ("increment_std", increment_std),
            ("model_bound", model_bound),
            ("torque_bound", torque_bound),
            ("slow_noise_std", slow_noise_std),
            ("slow_increment_std", slow_increment_std),
        ):
            if len(v) != n:
                raise ValueError(
                    f"{name} must have {n} values (one per joint, as noise_std), got {len(v)}"
                )
        if persistence < 1:
            raise ValueError("persistence must be >= 1")
        if not z > 0.0:
            raise ValueError("z must be > 0")
        if not slow_time_constant >= 0.0:
            raise ValueError("slow_time_constant must be >= 0")
        self.sigma = tuple(float(s) for s in noise_std)
        self.slow_sigma = tuple(float(s) for s in slow_noise_std)
        self.z, self.persistence = float(z), int(persistence)
        self.startup_time = float(startup_time)
        self.model_bound = tuple(float(b) for b in model_bound)
        self.torque_bound = tuple(float(b) for b in torque_bound)
        self.slow_time_constant = float(slow_time_constant)
        #: the low-pass coefficient c per tick (0: no low-passed test)
        self.slow_c = 1.0 - math.exp(-tick / slow_time_constant) if slow_time_constant else 0.0
        self._thresholds = tuple(
            b + self.z * s for b, s in zip(self.model_bound, self.sigma, strict=True)
        )
        self._slow_thresholds = tuple(
            b + self.z * s for b, s in zip(self.model_bound, self.slow_sigma, strict=True)
        )
        tests = [(self.sigma, increment_std)]
        if self.slow_c:
            tests.append((self.slow_sigma, slow_increment_std))
        rates = [0.0] * n
        for sig, inc in tests:
            for i, (s, ds) in enumerate(zip(sig, inc, strict=True)):
                nu0 = (ds / tick) / (2.0 * math.pi * s) if s > 0.0 else 0.0
                rates[i] += 2.0 * nu0 * math.exp(-0.5 * self.z * self.z)
        #: Upper bound of the noise-caused false-alarm rate per joint (1/s), Rice's formula.
        self.false_alarm_rate = tuple(rates)
        #: the arrays :func:`noise_model_update` takes
        self._sigma, self._slow_sigma = np.array(self.sigma), np.array(self.slow_sigma)
        self._torque_bound = np.array(self.torque_bound)
        self.work = np.zeros((2, n))
        self._no_mass = np.zeros((n, n))
        self.reset()

    def reset(self) -> None:
        self.state = _new_state(noise_model_size(self.n), self.n)
        _fill(self.state, THR, self.n, self._thresholds)
        _fill(self.state, S_THR, self.n, self._slow_thresholds)

    phase = property(lambda self: PHASES[int(self.state[PHASE])])
    armed_time = property(lambda self: float(self.state[ARMED_TIME]))
    #: True while a residual is above its threshold, and once a joint is flagged.
    suspect = property(lambda self: bool(self.state[AUX]))
    #: Acceleration-view thresholds (rad/s²), flags, onset estimates and flag times (s).
    thresholds = property(lambda self: values(self.state, THR, self.n))
    status = property(lambda self: values(self.state, STATUS, self.n, int))
    onset = property(lambda self: values(self.state, ONSET, self.n))
    flag_time = property(lambda self: values(self.state, FLAG, self.n))
    #: Actuator view: thresholds (N·m, inf until the first update with M), flags, onset
    #: estimates, flag times (s), and the torque-space estimate τ̂_f = M(q̂) d̂ (N·m).
    torque_thresholds = property(lambda self: values(self.state, A_THR, self.n))
    #: the low-passed test's thresholds (rad/s², N·m) and its residual d̄ (rad/s²)
    slow_thresholds = property(lambda self: values(self.state, S_THR, self.n))
    slow_torque_thresholds = property(lambda self: values(self.state, SA_THR, self.n))
    slow_residual = property(lambda self: values(self.state, SLOW, self.n))
    actuator_status = property(lambda self: values(self.state, A_STATUS, self.n, int))
    actuator_onset = property(lambda self: values(self.state, A_ONSET, self.n))
    actuator_flag_time = property(lambda self: values(self.state, A_FLAG, self.n))
    torque_fault = property(lambda self: values(self.state, TORQUE, self.n))

    def config(self) -> tuple:
        """The parameters as :func:`noise_model_update` takes them (after ``m, use_mass``),
        without its scratch ``work``."""
        return (
            self._sigma, self._torque_bound, self.z, float(self.persistence), self.startup_time,
            self._slow_sigma, self.slow_c,
        )  # fmt: skip

    def update(self, t: float, d_hat, mass=None):
        """Feed d̂ (rad/s², n values) at t (s) and the inertia M(q̂) (kg·m²: n x n, or its
        upper triangle row by row, m11, m12, ..., m1n, m22, ...; None for no actuator-space
        test); return (status, onset) of the acceleration view."""
        n = self.n
        if mass is None:
            m = self._no_mass
        else:
            m = np.asarray(mass, dtype=float)
            if m.ndim == 1 and m.shape[0] == n * (n + 1) // 2:  # the upper triangle
                full = np.zeros((n, n))
                full[np.triu_indices(n)] = m
                m = full + np.triu(full, 1).T
            if m.shape != (n, n):
                raise ValueError(f"mass must be {n} x {n} (M(q̂)), got shape {m.shape}")
            m = np.ascontiguousarray(m)
        d = floats(d_hat, n, "d_hat")
        noise_model_update(self.state, float(t), d, m, mass is not None, *self.config(), self.work)
        return self.status, self.onset


# Cached compiled code of this module that calls into changed modules is compiled anew.
refresh(globals())
