"""Joint position sensors of an arm (a PUMA 560-class preset): encoder resolution and noise
(ROS-free), per joint of any arm.

A PUMA 560 measures each joint with an incremental encoder on the motor shaft, read in
quadrature, behind the joint's gear train.  One count is a joint angle of::

    r_i = 2 pi / (counts_per_rev * N_i)   (rad)

with ``counts_per_rev`` the counts per motor revolution (lines x 4 for quadrature) and N_i
the gear ratio of joint i.  The preset below uses 1000-line encoders read in quadrature
(4000 counts per motor revolution) and the gear ratios of Corke & Armstrong-Helouvry,
"A search for consensus among model parameters reported for the PUMA 560 robot" (ICRA
1994): 62.61, 107.82, 53.71, i.e. r = 2.51e-5 / 1.46e-5 / 2.93e-5 rad per count.

A quantized reading of a moving joint has an error spread uniformly over one count, of
standard deviation r/sqrt(12); with white Gaussian noise sigma on top, the measurement
error standard deviation is sqrt(sigma^2 + r^2/12) (what the observers design against).
"""

from __future__ import annotations

import math

#: Named sensor presets: counts per motor revolution, gear ratios (joints 1-3), noise (rad).
SENSOR_PRESETS = {
    "none": {"counts_per_rev": 0.0, "gear_ratio": (1.0, 1.0, 1.0), "noise_std": 0.0},
    "puma560_encoder": {
        "counts_per_rev": 4000.0,
        "gear_ratio": (62.61, 107.82, 53.71),
        "noise_std": 0.0,
    },
}
SENSOR_PRESET_NAMES = tuple(SENSOR_PRESETS)


def encoder_resolution(counts_per_rev: float, gear_ratio) -> tuple:
    """Joint angle of one count per joint (rad): 2 pi / (counts_per_rev * N_i); 0 = none."""
    if counts_per_rev <= 0.0:
        return (0.0,) * len(gear_ratio)
    return tuple(2.0 * math.pi / (counts_per_rev * float(n)) for n in gear_ratio)


def resolve_sensor(
    preset: str = "none",
    quantization: float = 0.0,
    counts_per_rev: float = 0.0,
    gear_ratio=(1.0, 1.0, 1.0),
    noise_std: float = 0.0,
    joints: int | None = None,
):
    """(resolution per joint (rad), noise std (rad)) of a sensor setting, for ``joints``
    joints (default: one per ``gear_ratio`` entry).

    A preset other than ``none`` fixes both (a preset is made for its arm's joint count:
    another is refused); otherwise ``counts_per_rev`` > 0 with ``gear_ratio`` gives the
    resolution, else ``quantization`` (rad, all joints).
    """
    if preset not in SENSOR_PRESETS:
        raise ValueError(f"sensor preset must be one of {SENSOR_PRESET_NAMES}, got {preset!r}")
    n = len(gear_ratio) if joints is None else int(joints)
    if preset != "none":
        p = SENSOR_PRESETS[preset]
        if len(p["gear_ratio"]) != n:
            raise ValueError(
                f"sensor_preset {preset} has {len(p['gear_ratio'])} joints (the PUMA 560's "
                f"joints 1-3), the robot has {n}"
            )
        return encoder_resolution(p["counts_per_rev"], p["gear_ratio"]), float(p["noise_std"])
    if counts_per_rev > 0.0:
        if len(gear_ratio) != n:
            raise ValueError(
                f"encoder_gear_ratio must have {n} values (one per joint), got {len(gear_ratio)}"
            )
        return encoder_resolution(counts_per_rev, gear_ratio), float(noise_std)
    q = float(quantization)
    return (q,) * n, float(noise_std)


def measurement_error_std(resolution, noise_std: float) -> tuple:
    """Per joint sqrt(sigma^2 + r^2/12) (rad): the std of noise plus quantization error."""
    return tuple(math.sqrt(noise_std * noise_std + r * r / 12.0) for r in resolution)
