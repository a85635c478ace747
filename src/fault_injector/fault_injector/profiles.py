"""Time profile of a fault, Van & Kang (ICIC 2013) eq. 2.

Per joint i, with onset time T_f (s) and evolution rate phi_i (1/s)::

    beta_i(t - T_f) = 0                               t <  T_f
                      1 - exp(-phi_i (t - T_f))       t >= T_f     (eq. 2, "incipient")

A small phi_i is a slowly developing (incipient) fault; as phi_i -> inf the profile
becomes the unit step of an abrupt fault, offered here as its own profile ("abrupt")
rather than as a huge rate.  No rclpy, no numpy: evaluated once per graph tick.
"""

from __future__ import annotations

import math

ABRUPT = "abrupt"
INCIPIENT = "incipient"
PROFILES = (ABRUPT, INCIPIENT)

#: Onset comparisons allow half a nanosecond: stamps are integer nanoseconds converted to
#: seconds (``ftc_common.timebase.seconds``), and a scheduled T_f must fire on the tick whose
#: stamp is T_f even when the float product lands a rounding error below it.
ONSET_TOLERANCE = 0.5e-9


def has_started(t: float, onset: float) -> bool:
    """True once simulation time ``t`` (s) has reached the onset ``onset`` (s)."""
    return t - onset >= -ONSET_TOLERANCE


def beta(t: float, onset: float, profile: str, rate: float = 0.0) -> float:
    """beta_i(t - T_f) of eq. 2 for one joint: dimensionless, in [0, 1].

    ``t`` and ``onset`` in s of simulation time, ``rate`` = phi_i in 1/s (used by the
    incipient profile only, must be > 0 there).
    """
    if profile not in PROFILES:
        raise ValueError(f"fault.profile = {profile!r}: must be one of {', '.join(PROFILES)}")
    if not has_started(t, onset):
        return 0.0
    if profile == ABRUPT:
        return 1.0
    # -expm1(-x) = 1 - exp(-x) without cancellation just after onset.
    return -math.expm1(-rate * max(t - onset, 0.0))


def beta_vector(t: float, onset: float, profile: str, rates, joints) -> tuple:
    """beta(t - T_f) = diag{beta_1, beta_2, beta_3} as a 3-tuple; 0 on joints not in ``joints``.

    ``joints`` are 1-based joint indices; ``rates`` holds phi_i (1/s) per joint.
    """
    return tuple(beta(t, onset, profile, rates[i]) if (i + 1) in joints else 0.0 for i in range(3))
