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

NAN = float("nan")

PHASE_STARTUP, PHASE_CALIBRATING, PHASE_ARMED = "startup", "calibrating", "armed"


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
        self.phase = PHASE_STARTUP
        self.calibration_start = NAN
        self.armed_time = NAN
        self._peak = [0.0, 0.0, 0.0]
        self.thresholds = (math.inf, math.inf, math.inf)
        self._run = [0, 0, 0]
        self._run_start = [NAN, NAN, NAN]
        self.status = (0, 0, 0)
        self.onset = (NAN, NAN, NAN)  # identified onset (s)
        self.flag_time = (NAN, NAN, NAN)  # time the detection was declared (s)

    def update(self, t: float, phi_hat, learning: bool):
        """Feed φ̂ at time t (s); return (status, onset) per joint (0/1, s or nan)."""
        if self.phase == PHASE_STARTUP:
            if t >= self.startup_time and not learning:
                self.phase = PHASE_CALIBRATING
                self.calibration_start = t
            else:
                return self.status, self.onset
        if self.phase == PHASE_CALIBRATING:
            pk = self._peak
            for i in range(3):
                a = abs(phi_hat[i])
                if a > pk[i]:
                    pk[i] = a
            if t - self.calibration_start >= self.calibration_time - 1e-9:
                self.thresholds = tuple(self.factor * p + self.floor for p in pk)
                self.phase = PHASE_ARMED
                self.armed_time = t
            return self.status, self.onset
        status, onset, flag = list(self.status), list(self.onset), list(self.flag_time)
        changed = False
        for i in range(3):
            if status[i]:
                continue
            if abs(phi_hat[i]) > self.thresholds[i]:
                if self._run[i] == 0:
                    self._run_start[i] = t
                self._run[i] += 1
                if self._run[i] >= self.persistence:
                    status[i], onset[i], flag[i] = 1, self._run_start[i], t
                    changed = True
            else:
                self._run[i] = 0
        if changed:
            self.status, self.onset, self.flag_time = tuple(status), tuple(onset), tuple(flag)
        return self.status, self.onset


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

    **Onset estimate** (identification, not the flag time): the last tick before the flag at
    which |residual| was at most half its threshold.  ``flag_time`` is when the flag was
    raised (after ``persistence`` ticks above threshold).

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
    ):
        if persistence < 1:
            raise ValueError("persistence must be >= 1")
        if not z > 0.0:
            raise ValueError("z must be > 0")
        self.sigma = tuple(float(s) for s in noise_std)
        self.z, self.persistence = float(z), int(persistence)
        self.startup_time = float(startup_time)
        self.model_bound = tuple(float(b) for b in model_bound)
        self.torque_bound = tuple(float(b) for b in torque_bound)
        self.thresholds = tuple(
            b + self.z * s for b, s in zip(self.model_bound, self.sigma, strict=True)
        )
        rates = []
        for s, ds in zip(self.sigma, increment_std, strict=True):
            nu0 = (ds / tick) / (2.0 * math.pi * s) if s > 0.0 else 0.0
            rates.append(2.0 * nu0 * math.exp(-0.5 * self.z * self.z))
        #: Upper bound of the noise-caused false-alarm rate per joint (1/s), Rice's formula.
        self.false_alarm_rate = tuple(rates)
        self.reset()

    def reset(self) -> None:
        self.phase = PHASE_STARTUP
        self.armed_time = NAN
        self.suspect = False
        self.status = (0, 0, 0)
        self.onset = (NAN, NAN, NAN)
        self.flag_time = (NAN, NAN, NAN)
        self.actuator_status = (0, 0, 0)
        self.actuator_onset = (NAN, NAN, NAN)
        self.actuator_flag_time = (NAN, NAN, NAN)
        self.torque_thresholds = (math.inf,) * 3
        self.torque_fault = (0.0, 0.0, 0.0)
        self._run = [0, 0, 0]
        self._quiet = [NAN, NAN, NAN]  # last tick with |residual| <= threshold / 2 (s)
        self._trun = [0, 0, 0]
        self._tquiet = [NAN, NAN, NAN]

    def _test(self, t, r, thr, status, onset, flag, run, quiet):
        changed, above = False, False
        for i in range(3):
            if status[i]:
                continue
            a = abs(r[i])
            if a > thr[i]:
                above = True
                run[i] += 1
                if run[i] >= self.persistence:
                    status[i], onset[i], flag[i] = 1, quiet[i], t
                    changed = True
            else:
                run[i] = 0
                if a <= 0.5 * thr[i]:
                    quiet[i] = t
        return changed, above

    def update(self, t: float, d_hat, mass=None):
        """Feed d̂ (rad/s²) at t (s) and the inertia M(q̂) (3x3 nested tuples, or None for no
        actuator-space test); return (status, onset) of the acceleration view."""
        if self.phase == PHASE_STARTUP:
            if t < self.startup_time:
                return self.status, self.onset
            self.phase, self.armed_time = PHASE_ARMED, t
        st, on, fl = list(self.status), list(self.onset), list(self.flag_time)
        ch, above = self._test(t, d_hat, self.thresholds, st, on, fl, self._run, self._quiet)
        if ch:
            self.status, self.onset, self.flag_time = tuple(st), tuple(on), tuple(fl)
        if mass is not None:
            s = self.sigma
            tq, thr = [0.0] * 3, [0.0] * 3
            for i in range(3):
                m = mass[i]
                tq[i] = m[0] * d_hat[0] + m[1] * d_hat[1] + m[2] * d_hat[2]
                sd = math.sqrt((m[0] * s[0]) ** 2 + (m[1] * s[1]) ** 2 + (m[2] * s[2]) ** 2)
                thr[i] = self.torque_bound[i] + self.z * sd
            self.torque_fault = tuple(tq)
            self.torque_thresholds = tuple(thr)
            st, on, fl = (
                list(self.actuator_status),
                list(self.actuator_onset),
                list(self.actuator_flag_time),
            )
            ch, tabove = self._test(t, tq, thr, st, on, fl, self._trun, self._tquiet)
            above = above or tabove
            if ch:
                self.actuator_status = tuple(st)
                self.actuator_onset, self.actuator_flag_time = tuple(on), tuple(fl)
        self.suspect = above or any(self.status) or any(self.actuator_status)
        return self.status, self.onset
