"""Shared test helpers (imported by tests, never from conftest)."""

from __future__ import annotations

import importlib.util
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType

from pacs import Scenario, load_scenario

ROOT = Path(__file__).resolve().parent.parent


def example(name: str) -> ModuleType:
    """Import ``examples/<name>.py`` as a module (the examples are not a package)."""
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, ROOT / "examples" / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def tiny(**planner: float | str | bool) -> Scenario:
    """The built-in geometry on a coarse lattice: a planning problem of a few nodes."""
    values = {"grid_spacing": 75.0, "granularity": 5.0, **planner}
    scenario: Scenario = load_scenario("miura-shirai").replace(planner=values)
    return scenario


@dataclass(frozen=True)
class FixedClock:
    """A planning clock that predicts (and charges) ``t`` seconds for any work."""

    t: float

    def predict(self, nodes: int) -> float:
        return self.t

    def run(self, work: Callable[[], int]) -> tuple[int, float]:
        return work(), self.t
