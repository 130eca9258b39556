"""Fixtures: the built-in scenario and a small one (helpers live in tests/helpers.py)."""

from __future__ import annotations

import pytest

from helpers import tiny
from pacs import Scenario, load_scenario


@pytest.fixture
def base() -> Scenario:
    scenario: Scenario = load_scenario("miura-shirai")
    return scenario


@pytest.fixture
def small() -> Scenario:
    return tiny(grid_spacing=50.0)
