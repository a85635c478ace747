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
