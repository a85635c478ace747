"""Reference trajectory q_d(t) for the paper's scenario (the paper does not give one).

Per joint i::

    q_d,i(t)   = q0_i + A_i (1 - cos(w_i t)),     w_i = 2 pi f_i
    qd_d,i(t)  = A_i w_i sin(w_i t)
    qdd_d,i(t) = A_i w_i^2 cos(w_i t)

Why this one:

* it starts at rest at the plant's initial position q0 (q_d(0) = q0, qd_d(0) = 0),
  which is where the super-twisting observer starts (x1_hat = y0, x2_hat = 0), so the
  run begins without an initial tracking or observer error;
* it is smooth (C-infinity) and moves every joint, over position and velocity
  ranges wide enough for the NN to see the uncertainty of eq. 27 vary;
* with the default frequencies 0.1, 0.2, 0.3 Hz the motion has period 10 s, so the
  arm repeats over [10, 20] s exactly what it did over [0, 10] s: the NN, trained in
  normal operation, meets the same states after the fault at 10 s, and errors
  before and after the fault compare like with like.

The defaults are the PUMA 560 preset's (three joints); any other arm gives one value per
joint.  Units: rad, rad/s, rad/s^2, Hz.  :func:`reference_into` and :func:`blend_into` are
compiled (numba) on arrays of length n: the controller node and the headless loop of
``ftc_analysis`` call the same code.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from puma560_model.jit import entry

#: Defaults of the trajectory (also the node parameters' defaults): the PUMA preset's.
DEFAULT_AMPLITUDE = (0.6, 0.4, 0.3)  # rad
DEFAULT_FREQUENCY = (0.1, 0.2, 0.3)  # Hz


@dataclass(frozen=True)
class TrajectoryParams:
    """q0 (rad): start; amplitude A (rad); frequency f (Hz), per joint."""

    q0: tuple = (0.0, 0.0, 0.0)
    amplitude: tuple = DEFAULT_AMPLITUDE
    frequency: tuple = DEFAULT_FREQUENCY


class Trajectory:
    """q_d(t), qd_d(t), qdd_d(t) of the module docstring, over n joints (``n``: the robot's
    joint count, checked against the parameters; None: their length)."""

    def __init__(self, params: TrajectoryParams | None = None, n: int | None = None):
        p = params or TrajectoryParams()
        n = len(p.q0) if n is None else int(n)
        for name in ("q0", "amplitude", "frequency"):
            v = getattr(p, name)
            if len(v) != n or not all(math.isfinite(x) for x in v):
                raise ValueError(
                    f"trajectory {name} must be {n} finite numbers (one per joint), "
                    f"got {list(v)!r}"
                )
        if any(f < 0.0 for f in p.frequency):
            raise ValueError("trajectory frequency must be >= 0 Hz")
        self.params = p
        self.n = n
        self._q0 = np.array([float(x) for x in p.q0])
        self._a = np.array([float(x) for x in p.amplitude])
        self._w = np.array([2.0 * math.pi * float(f) for f in p.frequency])
        self._out = np.empty((3, n))
        # reference_into's compiled entry for these arrays (puma560_model.jit.entry)
        self._reference = entry(reference_into, self._out, self._q0, self._a, self._w, 0.0)

    def sample(self, t: float):
        """(q_d, qd_d, qdd_d) at time t (s), each an n-tuple (rad, rad/s, rad/s^2)."""
        out = self._out
        self._reference(out, self._q0, self._a, self._w, float(t))
        return tuple(out[0].tolist()), tuple(out[1].tolist()), tuple(out[2].tolist())


@njit(cache=True, error_model="numpy")
def _joint(q0: float, a: float, w: float, t: float):
    s, c = math.sin(w * t), math.cos(w * t)
    return q0 + a * (1.0 - c), a * w * s, a * w * w * c


@njit(cache=True, error_model="numpy")
def reference_into(out, q0, amplitude, omega, t: float):
    """(q_d, qd_d, qdd_d) of the module docstring at t (s) into the rows of ``out`` (3 x n);
    ``omega`` = 2 pi f (rad/s), arrays of length n.  Returns ``out``."""
    for i in range(q0.shape[0]):
        out[0, i], out[1, i], out[2, i] = _joint(q0[i], amplitude[i], omega[i], t)
    return out


@njit(cache=True, error_model="numpy")
def blend_into(out, t: float, t0: float, q_hold, duration: float, ref):
    """:meth:`ResumeBlend.apply`: the reference ``ref`` (3 x n: q, qd, qdd) blended from
    ``q_hold`` (rad, n) into ``out`` (3 x n).  Returns ``out``."""
    T = duration
    u = min(max((t - t0) / T, 0.0), 1.0)
    u2 = u * u
    s = u * u2 * (10.0 - 15.0 * u + 6.0 * u2)
    ds = u2 * (30.0 - 60.0 * u + 30.0 * u2) / T
    dds = u * (60.0 - 180.0 * u + 120.0 * u2) / (T * T)
    for i in range(q_hold.shape[0]):
        q, qd, qdd = ref[0, i], ref[1, i], ref[2, i]
        d = q - q_hold[i]
        out[0, i] = q_hold[i] + s * d
        out[1, i] = s * qd + ds * d
        out[2, i] = s * qdd + 2.0 * ds * qd + dds * d
    return out


class ResumeBlend:
    """Smooth return from a held position to the moving reference after safe mode.

    Over ``duration`` s from ``t0`` the reference is ``q_hold + s(u) (q_d(t) - q_hold)``
    with the quintic ``s(u) = 10u^3 - 15u^4 + 6u^5``, u = (t - t0)/duration, whose first
    and second derivatives vanish at both ends: the reference's acceleration stays
    continuous when the blend ends, and the tracking error the
    computed-torque law sees on resuming starts at the (small) hold error instead of the
    distance the reference travelled while the controller held.
    """

    def __init__(self, t0: float, q_hold, duration: float):
        self.t0, self.duration = float(t0), float(duration)
        self._hold = np.array([float(x) for x in q_hold])
        self.q_hold = tuple(self._hold.tolist())
        n = self._hold.shape[0]
        self._ref, self._out = np.empty((3, n)), np.empty((3, n))

    def done(self, t: float) -> bool:
        return self.duration <= 0.0 or t >= self.t0 + self.duration

    def apply(self, t: float, ref):
        """The blended (q, qd, qdd) at t for the reference sample ``ref`` (n-tuples)."""
        for k in range(3):
            self._ref[k] = ref[k]
        out = blend_into(self._out, float(t), self.t0, self._hold, self.duration, self._ref)
        return tuple(out[0].tolist()), tuple(out[1].tolist()), tuple(out[2].tolist())
