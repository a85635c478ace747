"""Time profile of a fault, Van & Kang (ICIC 2013) eq. 2.

Per joint i, with onset time T_f (s) and evolution rate phi_i (1/s)::

    beta_i(t - T_f) = 0                               t <  T_f
                      1 - exp(-phi_i (t - T_f))       t >= T_f     (eq. 2, "incipient")

A small phi_i is a slowly developing (incipient) fault; as phi_i -> inf the profile
becomes the unit step of an abrupt fault, offered here as its own profile ("abrupt")
rather than as a huge rate.  :func:`profile_value` is compiled (numba) so that the
headless loop of ``ftc_analysis`` calls the same code as the injector node.
"""

from __future__ import annotations

import math

from numba import njit

ABRUPT = "abrupt"
INCIPIENT = "incipient"
PROFILES = (ABRUPT, INCIPIENT)

#: Onset comparisons allow half a nanosecond: stamps are integer nanoseconds converted to
#: seconds (``ftc_common.timebase.seconds``), and a scheduled T_f must fire on the tick whose
#: stamp is T_f even when the float product lands a rounding error below it.
ONSET_TOLERANCE = 0.5e-9


@njit(cache=True, error_model="numpy")
def has_started(t: float, onset: float) -> bool:
    """True once simulation time ``t`` (s) has reached the onset ``onset`` (s)."""
    return t - onset >= -ONSET_TOLERANCE


@njit(cache=True, error_model="numpy")
def profile_value(t: float, onset: float, incipient: bool, rate: float) -> float:
    """beta_i(t - T_f) of eq. 2: 0 before the onset, then 1 (abrupt) or 1 - exp(-rate (t - T_f))
    (incipient; -expm1(-x) = 1 - exp(-x) without cancellation just after onset)."""
    if not has_started(t, onset):
        return 0.0
    if not incipient:
        return 1.0
    return -math.expm1(-rate * max(t - onset, 0.0))


def beta(t: float, onset: float, profile: str, rate: float = 0.0) -> float:
    """beta_i(t - T_f) of eq. 2 for one joint: dimensionless, in [0, 1].

    ``t`` and ``onset`` in s of simulation time, ``rate`` = phi_i in 1/s (used by the
    incipient profile only, must be > 0 there).
    """
    if profile not in PROFILES:
        raise ValueError(f"fault.profile = {profile!r}: must be one of {', '.join(PROFILES)}")
    return profile_value(float(t), float(onset), profile == INCIPIENT, float(rate))
