"""The doors world (``docs/domains/doors.md``): scenario, model and anytime planner.

A robot chooses between several doors of uncertain width and a long fallback
route; one observation measures every door at once. This package holds the
pure planning side; it is not yet wired into the scheduler or the CLI.
"""
