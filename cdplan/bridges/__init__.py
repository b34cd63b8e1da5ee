"""Bridges from the planner to real vehicles. ``cdplan.bridges.mavlink``: PX4 / ArduPilot.

Nothing here is imported by ``import cdplan``; each bridge imports its protocol library lazily.
"""
