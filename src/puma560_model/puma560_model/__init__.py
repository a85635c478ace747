"""PUMA 560 joints 1-3 rigid-body model (Armstrong-Khatib-Burdick), joint names and torque limits;
ROS-free.
"""
