"""Shared test helpers (imported by tests, never from conftest)."""

from __future__ import annotations

import importlib.util
import math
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


#: Relative tolerance for refitted least-squares coefficients. ``np.linalg.lstsq``
#: (LAPACK's ``gelsd`` on whichever BLAS is installed) orders its sums by the CPU's
#: SIMD width and blocking, so another machine's refit differs in the last bits:
#: ~1e-14 relative for the shipped doors models' 15 coefficients (design matrix of
#: condition number ~4e3 times the unit roundoff 1.1e-16). Measured on
#: ``building-small``'s cases: QR instead of ``lstsq`` moves a coefficient by 6e-14,
#: the same rows in reverse order by 7e-13, but dropping a single one of the 2517
#: training cases by at least 6e-5 (up to 5e-3). 1e-8 sits four orders of magnitude
#: above the rounding and more than three below the smallest change of the data, so
#: it passes on any machine and still fails for any different fit.
FIT_RTOL = 1e-8
#: Absolute floor for a coefficient that happens to be near zero (the gate world's test).
FIT_ATOL = 1e-10
#: The held-out errors are stored rounded to 6 decimals: a value that moved by 1e-14
#: can flip its last kept digit, so they may differ by one unit of that rounding.
ROUNDED_ATOL = 1.000001e-6


def model_differences(got: object, want: object, path: str = "$") -> list[str]:
    """Where two parsed model files differ: floats within the tolerances, all else exactly.

    Strings, integers, booleans, ``None``, the keys of objects and the lengths of
    arrays must be equal (and of the same JSON type); floats must agree to
    :data:`FIT_RTOL` (:data:`ROUNDED_ATOL` under ``held_out``, stored rounded).
    """
    if isinstance(want, dict) and isinstance(got, dict):
        if list(got) != list(want):
            return [f"{path}: keys {list(got)} != {list(want)}"]
        return [d for k in want for d in model_differences(got[k], want[k], f"{path}.{k}")]
    if isinstance(want, list) and isinstance(got, list):
        if len(got) != len(want):
            return [f"{path}: {len(got)} items != {len(want)}"]
        return [d for i, (g, w) in enumerate(zip(got, want, strict=True))
                for d in model_differences(g, w, f"{path}[{i}]")]  # fmt: skip
    if type(got) is float and type(want) is float:
        atol = ROUNDED_ATOL if ".held_out." in path else FIT_ATOL
        if math.isclose(got, want, rel_tol=FIT_RTOL, abs_tol=atol):
            return []
        return [f"{path}: {got!r} != {want!r}"]
    if type(got) is not type(want) or got != want:
        return [f"{path}: {got!r} != {want!r}"]
    return []
