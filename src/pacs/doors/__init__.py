"""The doors world (``docs/domains/doors.md``): scenario, model and anytime planner.

A robot chooses between several doors of uncertain width and a long fallback
route; one observation measures every door at once. This package holds the
planning side and its adapter to the generic core (:mod:`pacs.doors.domain`),
registered as the ``doors`` domain in :mod:`pacs.domains`.
"""
