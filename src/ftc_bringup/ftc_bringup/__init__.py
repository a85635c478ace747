"""Bringup of the FTC graph: process management, scenario runner, recorder, bag analysis."""
