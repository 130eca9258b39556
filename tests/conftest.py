"""Tiny factory scenarios shared by the tests."""

from __future__ import annotations

import pytest

from pacs import Scenario, load_scenario


def tiny(**planner: float | str | bool) -> Scenario:
    """The built-in geometry on a coarse lattice: a planning problem of a few nodes."""
    values = {"grid_spacing": 75.0, "granularity": 5.0, **planner}
    return load_scenario("miura-shirai").replace(planner=values)


@pytest.fixture
def base() -> Scenario:
    return load_scenario("miura-shirai")


@pytest.fixture
def small() -> Scenario:
    return tiny(grid_spacing=50.0)
