"""Offline analysis of the FTC graph: the scenario files, the headless loop, bag series, metrics,
figures, reports.
"""
