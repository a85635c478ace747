"""Shared ROS 2 plumbing of the FTC graph: topic names and QoS, CDR codec, validation, diagnostics
instrumentation, parameter declaration, process runtime, service client.
"""
