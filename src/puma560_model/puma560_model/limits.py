"""Actuator limits of the PUMA 560's first three joints."""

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


@njit(cache=True)
def saturate(tau, limits):
    """(tau clipped to the symmetric ``limits``, per-joint clipped flags), N*m, 3-tuples: the
    one clipping of the controller, the plant and the loss-of-effectiveness fault."""
    c0 = min(max(tau[0], -limits[0]), limits[0])
    c1 = min(max(tau[1], -limits[1]), limits[1])
    c2 = min(max(tau[2], -limits[2]), limits[2])
    return (c0, c1, c2), (c0 != tau[0], c1 != tau[1], c2 != tau[2])


def torque_acceleration_bound(torque) -> float:
    """The largest joint acceleration (rad/s^2) that ``torque`` (N*m per joint) can cause
    through M(q)^-1 at any joint position: |torque|_2 / MIN_INERTIA_EIGENVALUE."""
    return sum(float(x) ** 2 for x in torque) ** 0.5 / MIN_INERTIA_EIGENVALUE
