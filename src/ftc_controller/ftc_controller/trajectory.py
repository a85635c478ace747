"""Reference trajectory q_d(t) for the paper's scenario (the paper does not give one).

Per joint i::

    q_d,i(t)   = q0_i + A_i (1 - cos(w_i t)),     w_i = 2 pi f_i
    qd_d,i(t)  = A_i w_i sin(w_i t)
    qdd_d,i(t) = A_i w_i^2 cos(w_i t)

Why this one:

* it starts at rest at the plant's initial position q0 (q_d(0) = q0, qd_d(0) = 0),
  which is where the super-twisting observer starts (x1_hat = y0, x2_hat = 0), so the
  run begins without an initial tracking or observer error;
* it is smooth (C-infinity) and moves all three joints, over position and velocity
  ranges wide enough for the NN to see the uncertainty of eq. 27 vary;
* with the default frequencies 0.1, 0.2, 0.3 Hz the motion has period 10 s, so the
  arm repeats over [10, 20] s exactly what it did over [0, 10] s: the NN, trained in
  normal operation, meets the same states after the fault at 10 s, and errors
  before and after the fault compare like with like.

Units: rad, rad/s, rad/s^2, Hz.  :func:`reference` and :func:`blend` are compiled (numba):
the controller node and the headless loop of ``ftc_analysis`` call the same code.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from numba import njit

#: Defaults of the trajectory (also the node parameters' defaults).
DEFAULT_AMPLITUDE = (0.6, 0.4, 0.3)  # rad
DEFAULT_FREQUENCY = (0.1, 0.2, 0.3)  # Hz


@dataclass(frozen=True)
class TrajectoryParams:
    """q0 (rad): start; amplitude A (rad); frequency f (Hz), per joint."""

    q0: tuple = (0.0, 0.0, 0.0)
    amplitude: tuple = DEFAULT_AMPLITUDE
    frequency: tuple = DEFAULT_FREQUENCY


class Trajectory:
    """q_d(t), qd_d(t), qdd_d(t) of the module docstring."""

    def __init__(self, params: TrajectoryParams | None = None):
        p = params or TrajectoryParams()
        for name in ("q0", "amplitude", "frequency"):
            v = getattr(p, name)
            if len(v) != 3 or not all(math.isfinite(x) for x in v):
                raise ValueError(f"trajectory {name} must be 3 finite numbers, got {list(v)!r}")
        if any(f < 0.0 for f in p.frequency):
            raise ValueError("trajectory frequency must be >= 0 Hz")
        self.params = p
        self._q0 = tuple(float(x) for x in p.q0)
        self._a = tuple(float(x) for x in p.amplitude)
        self._w = tuple(2.0 * math.pi * float(f) for f in p.frequency)

    def sample(self, t: float):
        """(q_d, qd_d, qdd_d) at time t (s), each a 3-tuple (rad, rad/s, rad/s^2)."""
        return reference(self._q0, self._a, self._w, float(t))


@njit(cache=True)
def _joint(q0: float, a: float, w: float, t: float):
    s, c = math.sin(w * t), math.cos(w * t)
    return q0 + a * (1.0 - c), a * w * s, a * w * w * c


@njit(cache=True)
def reference(q0, amplitude, omega, t: float):
    """(q_d, qd_d, qdd_d) of the module docstring at t (s); ``omega`` = 2 pi f (rad/s)."""
    j0 = _joint(q0[0], amplitude[0], omega[0], t)
    j1 = _joint(q0[1], amplitude[1], omega[1], t)
    j2 = _joint(q0[2], amplitude[2], omega[2], t)
    return (j0[0], j1[0], j2[0]), (j0[1], j1[1], j2[1]), (j0[2], j1[2], j2[2])


@njit(cache=True)
def blend(t: float, t0: float, q_hold, duration: float, q, qd, qdd):
    """:meth:`ResumeBlend.apply`: the reference (q, qd, qdd) blended from ``q_hold`` (rad)."""
    T = duration
    u = min(max((t - t0) / T, 0.0), 1.0)
    u2 = u * u
    s = u * u2 * (10.0 - 15.0 * u + 6.0 * u2)
    ds = u2 * (30.0 - 60.0 * u + 30.0 * u2) / T
    dds = u * (60.0 - 180.0 * u + 120.0 * u2) / (T * T)
    d0, d1, d2 = q[0] - q_hold[0], q[1] - q_hold[1], q[2] - q_hold[2]
    return (
        (q_hold[0] + s * d0, q_hold[1] + s * d1, q_hold[2] + s * d2),
        (s * qd[0] + ds * d0, s * qd[1] + ds * d1, s * qd[2] + ds * d2),
        (
            s * qdd[0] + 2.0 * ds * qd[0] + dds * d0,
            s * qdd[1] + 2.0 * ds * qd[1] + dds * d1,
            s * qdd[2] + 2.0 * ds * qd[2] + dds * d2,
        ),
    )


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
        self.q_hold = tuple(float(x) for x in q_hold)

    def done(self, t: float) -> bool:
        return self.duration <= 0.0 or t >= self.t0 + self.duration

    def apply(self, t: float, ref):
        """The blended (q, qd, qdd) at t for the reference sample ``ref``."""
        q, qd, qdd = ref
        return blend(float(t), self.t0, self.q_hold, self.duration, q, qd, qdd)
