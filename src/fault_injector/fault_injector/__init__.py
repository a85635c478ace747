"""Fault profiles of Van & Kang eq. 2 and actuator faults, injected into the PUMA plant by service
call.
"""
