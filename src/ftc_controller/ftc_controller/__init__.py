"""Computed-torque controller with NN uncertainty and fault compensation (Van & Kang, ICIC 2013,
eq. 24-26).
"""
