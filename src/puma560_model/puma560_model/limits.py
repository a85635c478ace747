"""Actuator limits: the PUMA 560's first three joints, and the torque clipping of any arm."""

import numpy as np
from numba import njit

#: Peak joint torques of the PUMA 560, joints 1-3 (N*m), as commonly quoted after
#: Armstrong, Khatib & Burdick (1986) in trajectory-planning studies.
PUMA560_TORQUE_LIMITS = (97.6, 186.4, 89.4)

#: Lower bound of the smallest eigenvalue of the inertia matrix M(q) of the AKB model
#: (kg*m^2), over every joint position (M depends on q2 and q3 only, periodically): the
#: minimum is 1.0833 kg*m^2 near q3 = 1.60 rad; 1.08 leaves a margin.  A torque b then
#: accelerates the arm by at most |M^-1 b| <= |b|_2 / MIN_INERTIA_EIGENVALUE in every joint,
#: which is how a torque-space fault is bounded to what the plant accepts (its max_fault).
MIN_INERTIA_EIGENVALUE = 1.08


@njit(cache=True, error_model="numpy")
def saturate_into(out, flags, tau, limits):
    """``tau`` clipped to the symmetric ``limits`` (N*m) into ``out``, per-joint clipped flags
    into ``flags`` (bool), n joints (arrays, or a tuple ``tau``): the one clipping of the
    controller, the plant and the loss-of-effectiveness fault.  Returns (out, flags)."""
    for i in range(len(tau)):
        c = min(max(tau[i], -limits[i]), limits[i])
        out[i] = c
        flags[i] = c != tau[i]
    return out, flags


@njit(cache=True, error_model="numpy")
def saturate(tau, limits):
    """(tau clipped to the symmetric ``limits``, per-joint clipped flags), N*m: new arrays of
    n (:func:`saturate_into`)."""
    n = len(tau)
    return saturate_into(np.empty(n), np.empty(n, dtype=np.bool_), tau, limits)


def torque_acceleration_bound(torque) -> float:
    """The largest joint acceleration (rad/s^2) that ``torque`` (N*m per joint) can cause
    through M(q)^-1 at any joint position: |torque|_2 / MIN_INERTIA_EIGENVALUE."""
    return sum(float(x) ** 2 for x in torque) ** 0.5 / MIN_INERTIA_EIGENVALUE
