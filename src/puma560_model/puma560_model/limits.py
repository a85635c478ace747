"""Actuator limits of the PUMA 560's first three joints."""

#: Peak joint torques of the PUMA 560, joints 1-3 (N*m), as commonly quoted after
#: Armstrong, Khatib & Burdick (1986) in trajectory-planning studies.
PUMA560_TORQUE_LIMITS = (97.6, 186.4, 89.4)
