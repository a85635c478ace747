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

from ftc_observers.state import triple

NAN = float("nan")

PHASE_STARTUP, PHASE_CALIBRATING, PHASE_ARMED = "startup", "calibrating", "armed"
PHASES = (PHASE_STARTUP, PHASE_CALIBRATING, PHASE_ARMED)

# Both diagnosers keep their state in one float array (compiled updates, numba), at these
# offsets (3 values per joint/actuator from each offset unless noted).
PHASE, ARMED_TIME, AUX = 0, 1, 2  # phase code (index in PHASES), s, one scalar (see below)
THR, STATUS, ONSET, FLAG, RUN, MARK = 3, 6, 9, 12, 15, 18
# FaultDiagnoser: AUX = calibration start (s), MARK = start of the current run (s), then
# PEAK = the calibration window's largest |φ̂| (rad/s²).
PEAK = 21
CALIBRATED_SIZE = 24
# NoiseModelDiagnoser: AUX = suspect (0/1), MARK = last quiet tick (s); the actuator-space
# test: A_THR .. A_MARK, and TORQUE = τ̂_f (N·m); the low-passed tests: SLOW = d̄ (rad/s²),
# their thresholds, runs and quiet marks (joint view S_*, actuator view SA_*).
A_THR, A_STATUS, A_ONSET, A_FLAG, A_RUN, A_MARK, TORQUE = 21, 24, 27, 30, 33, 36, 39
SLOW, S_THR, S_RUN, S_MARK, SA_THR, SA_RUN, SA_MARK = 42, 45, 48, 51, 54, 57, 60
NOISE_MODEL_SIZE = 63


def _new_state(size: int) -> np.ndarray:
    """A cleared state: phase startup, thresholds inf, times nan, counters and flags 0."""
    s = np.zeros(size)
    s[ARMED_TIME] = NAN
    s[THR : THR + 3] = math.inf
    s[ONSET : MARK + 3] = NAN
    s[RUN : RUN + 3] = 0.0
    if size == CALIBRATED_SIZE:
        s[AUX] = NAN  # calibration start
    else:
        s[A_THR : A_THR + 3] = math.inf
        s[A_ONSET : A_MARK + 3] = NAN
        s[A_RUN : A_RUN + 3] = 0.0
        for off in (S_THR, SA_THR):
            s[off : off + 3] = math.inf
        for off in (S_MARK, SA_MARK):
            s[off : off + 3] = NAN
    return s


@njit(cache=True)
def calibrated_update(s, t, phi_hat, learning, startup, calibration, factor, floor, persistence):
    """One tick of :class:`FaultDiagnoser` on its state array ``s`` (module docstring)."""
    if s[PHASE] == 0.0:
        if t >= startup and not learning:
            s[PHASE] = 1.0
            s[AUX] = t
        else:
            return
    if s[PHASE] == 1.0:
        for i in range(3):
            a = abs(phi_hat[i])
            if a > s[PEAK + i]:
                s[PEAK + i] = a
        if t - s[AUX] >= calibration - 1e-9:
            for i in range(3):
                s[THR + i] = factor * s[PEAK + i] + floor
            s[PHASE] = 2.0
            s[ARMED_TIME] = t
        return
    for i in range(3):
        if s[STATUS + i] != 0.0:
            continue
        if abs(phi_hat[i]) > s[THR + i]:
            if s[RUN + i] == 0.0:
                s[MARK + i] = t
            s[RUN + i] += 1.0
            if s[RUN + i] >= persistence:
                s[STATUS + i], s[ONSET + i], s[FLAG + i] = 1.0, s[MARK + i], t
        else:
            s[RUN + i] = 0.0


class FaultDiagnoser:
    """The rule of the module docstring for 3 joints.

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
    """

    def __init__(
        self,
        startup_time: float = 0.5,
        calibration_time: float = 2.0,
        factor: float = 2.0,
        floor: float = 0.1,
        persistence: int = 5,
    ):
        if persistence < 1:
            raise ValueError("persistence must be >= 1")
        if min(startup_time, calibration_time, factor, floor) < 0.0:
            raise ValueError("startup_time, calibration_time, factor and floor must be >= 0")
        self.startup_time = float(startup_time)
        self.calibration_time = float(calibration_time)
        self.factor, self.floor = float(factor), float(floor)
        self.persistence = int(persistence)
        self.reset()

    def reset(self) -> None:
        self.state = _new_state(CALIBRATED_SIZE)

    phase = property(lambda self: PHASES[int(self.state[PHASE])])
    calibration_start = property(lambda self: float(self.state[AUX]))
    armed_time = property(lambda self: float(self.state[ARMED_TIME]))
    #: Detection thresholds (rad/s²), inf until armed.
    thresholds = property(lambda self: triple(self.state, THR))
    status = property(lambda self: triple(self.state, STATUS, int))
    #: Identified onset (s), nan = none.
    onset = property(lambda self: triple(self.state, ONSET))
    #: Time the detection was declared (s), nan = none.
    flag_time = property(lambda self: triple(self.state, FLAG))

    def update(self, t: float, phi_hat, learning: bool):
        """Feed φ̂ at time t (s); return (status, onset) per joint (0/1, s or nan)."""
        calibrated_update(
            self.state,
            float(t),
            (float(phi_hat[0]), float(phi_hat[1]), float(phi_hat[2])),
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


@njit(cache=True)
def _threshold_test(s, t, r, thr, st, on, fl, run, quiet, persistence):
    """Latched test |r_i| > thr_i on ``persistence`` ticks at state offsets st..quiet; returns
    whether any unflagged residual is above its threshold."""
    above = False
    for i in range(3):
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


@njit(cache=True)
def _torque_view(rows, v, sigma, torque_bound, z):
    """(M v, B + z sqrt(Σ_j M_ij² σ_j²)) per actuator: the torque-space residual (N·m) of
    an acceleration residual v and its thresholds."""
    tq = [0.0, 0.0, 0.0]
    thr = [0.0, 0.0, 0.0]
    for i in range(3):
        r = rows[i]
        tq[i] = r[0] * v[0] + r[1] * v[1] + r[2] * v[2]
        a0, a1, a2 = r[0] * sigma[0], r[1] * sigma[1], r[2] * sigma[2]
        thr[i] = torque_bound[i] + z * math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
    return (tq[0], tq[1], tq[2]), (thr[0], thr[1], thr[2])


@njit(cache=True)
def noise_model_update(
    s, t, d_hat, m, use_mass, sigma, torque_bound, z, persistence, startup, slow_sigma, slow_c
):
    """One tick of :class:`NoiseModelDiagnoser` on its state array ``s``; ``m`` is the upper
    triangle of M(q̂) (kg·m², used when ``use_mass``); ``slow_c`` the low-pass coefficient
    of the second test (0: none) and ``slow_sigma`` the noise std of its d̄ (rad/s²)."""
    slow = slow_c > 0.0
    if s[PHASE] == 0.0:
        if t < startup:
            return
        s[PHASE] = 2.0
        s[ARMED_TIME] = t
        for i in range(3):
            s[SLOW + i] = d_hat[i]  # the low-pass starts at the residual it is armed with
    thr = (s[THR], s[THR + 1], s[THR + 2])
    above = _threshold_test(s, t, d_hat, thr, STATUS, ONSET, FLAG, RUN, MARK, persistence)
    d_bar = (0.0, 0.0, 0.0)
    if slow:
        for i in range(3):
            s[SLOW + i] += slow_c * (d_hat[i] - s[SLOW + i])
        d_bar = (s[SLOW], s[SLOW + 1], s[SLOW + 2])
        s_thr = (s[S_THR], s[S_THR + 1], s[S_THR + 2])
        if _threshold_test(s, t, d_bar, s_thr, STATUS, ONSET, FLAG, S_RUN, S_MARK, persistence):
            above = True
    if use_mass:
        m11, m12, m13, m22, m23, m33 = m
        rows = ((m11, m12, m13), (m12, m22, m23), (m13, m23, m33))
        tq, athr = _torque_view(rows, d_hat, sigma, torque_bound, z)
        for i in range(3):
            s[TORQUE + i], s[A_THR + i] = tq[i], athr[i]
        if _threshold_test(s, t, tq, athr, A_STATUS, A_ONSET, A_FLAG, A_RUN, A_MARK, persistence):
            above = True
        if slow:
            tb, sathr = _torque_view(rows, d_bar, slow_sigma, torque_bound, z)
            for i in range(3):
                s[SA_THR + i] = sathr[i]
            if _threshold_test(
                s, t, tb, sathr, A_STATUS, A_ONSET, A_FLAG, SA_RUN, SA_MARK, persistence
            ):
                above = True
    flagged = False
    for i in range(3):
        if s[STATUS + i] != 0.0 or s[A_STATUS + i] != 0.0:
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
        slow_noise_std=(0.0, 0.0, 0.0),
        slow_increment_std=(0.0, 0.0, 0.0),
        slow_time_constant: float = 0.0,
    ):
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
        rates = [0.0, 0.0, 0.0]
        for sig, inc in tests:
            for i, (s, ds) in enumerate(zip(sig, inc, strict=True)):
                nu0 = (ds / tick) / (2.0 * math.pi * s) if s > 0.0 else 0.0
                rates[i] += 2.0 * nu0 * math.exp(-0.5 * self.z * self.z)
        #: Upper bound of the noise-caused false-alarm rate per joint (1/s), Rice's formula.
        self.false_alarm_rate = tuple(rates)
        self.reset()

    def reset(self) -> None:
        self.state = _new_state(NOISE_MODEL_SIZE)
        self.state[THR : THR + 3] = self._thresholds
        self.state[S_THR : S_THR + 3] = self._slow_thresholds

    phase = property(lambda self: PHASES[int(self.state[PHASE])])
    armed_time = property(lambda self: float(self.state[ARMED_TIME]))
    #: True while a residual is above its threshold, and once a joint is flagged.
    suspect = property(lambda self: bool(self.state[AUX]))
    #: Acceleration-view thresholds (rad/s²), flags, onset estimates and flag times (s).
    thresholds = property(lambda self: triple(self.state, THR))
    status = property(lambda self: triple(self.state, STATUS, int))
    onset = property(lambda self: triple(self.state, ONSET))
    flag_time = property(lambda self: triple(self.state, FLAG))
    #: Actuator view: thresholds (N·m, inf until the first update with M), flags, onset
    #: estimates, flag times (s), and the torque-space estimate τ̂_f = M(q̂) d̂ (N·m).
    torque_thresholds = property(lambda self: triple(self.state, A_THR))
    #: the low-passed test's thresholds (rad/s², N·m) and its residual d̄ (rad/s²)
    slow_thresholds = property(lambda self: triple(self.state, S_THR))
    slow_torque_thresholds = property(lambda self: triple(self.state, SA_THR))
    slow_residual = property(lambda self: triple(self.state, SLOW))
    actuator_status = property(lambda self: triple(self.state, A_STATUS, int))
    actuator_onset = property(lambda self: triple(self.state, A_ONSET))
    actuator_flag_time = property(lambda self: triple(self.state, A_FLAG))
    torque_fault = property(lambda self: triple(self.state, TORQUE))

    def config(self) -> tuple:
        """The parameters as :func:`noise_model_update` takes them (after ``m, use_mass``)."""
        return (
            self.sigma, self.torque_bound, self.z, float(self.persistence), self.startup_time,
            self.slow_sigma, self.slow_c,
        )  # fmt: skip

    def update(self, t: float, d_hat, mass=None):
        """Feed d̂ (rad/s²) at t (s) and the inertia M(q̂) (kg·m²: its 3 rows, or its upper
        triangle m11, m12, m13, m22, m23, m33; None for no actuator-space test); return
        (status, onset) of the acceleration view."""
        if mass is None:
            m = (0.0,) * 6
        elif len(mass) == 3:  # rows of M
            m = (mass[0][0], mass[0][1], mass[0][2], mass[1][1], mass[1][2], mass[2][2])
        else:
            m = mass
        m = tuple(float(x) for x in m)
        d = (float(d_hat[0]), float(d_hat[1]), float(d_hat[2]))
        noise_model_update(self.state, float(t), d, m, mass is not None, *self.config())
        return self.status, self.onset
