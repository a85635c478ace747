"""PUMA 560 (joints 1-3) plant of Van & Kang (ICIC 2013): AKB dynamics, uncertainty, fault input,
RK4, plant node with sim clock.
"""
