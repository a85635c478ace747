"""ROS-free foundations of the FTC packages: parameter tables (one source per parameter set) and
the integer-nanosecond time base.
"""
