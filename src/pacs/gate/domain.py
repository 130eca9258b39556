"""The gate world as a scheduling :class:`~pacs.core.protocols.Domain` (model §2–3, §9).

Glue between the scenario, the sensing model and the planner on one side and
the domain-agnostic scheduler and event loop on the other.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from pacs.core.config import PlanningConfig
from pacs.core.estimators import Estimator
from pacs.core.geometry import Point
from pacs.core.motion import heading_of
from pacs.core.scheduler import Action, ActionKind, Body, Observation, Prediction
from pacs.gate import kernels
from pacs.gate.features import make_estimator
from pacs.gate.planner import Planner
from pacs.gate.scenario import CODEC, Scenario
from pacs.gate.search import SearchSpace
from pacs.sensing import Belief, Status, classify, measurement_bin, outcomes


class GateDomain:
    """The gate world of a scenario.

    One :class:`SearchSpace` (with its layout cache) serves every planner, so
    trials sharing a domain share geometry work.

    Args:
        scenario: the world.
        planning: how it is planned (default: the scenario's
            :meth:`~pacs.gate.scenario.Scenario.planning_defaults`): its planners
            use ``share_searches`` and ``prune_by_bound``; ``workers`` does not apply.
        estimator: improvement estimator (default: the scenario's).
        model: learned-model file for ``learned`` (default: the shipped one).
    """

    def __init__(
        self,
        scenario: Scenario,
        planning: PlanningConfig | None = None,
        estimator: Estimator | None = None,
        model: str | None = None,
    ) -> None:
        self.scenario = scenario
        self._planning = planning if planning is not None else scenario.planning_defaults()
        r = scenario.robot
        self._body = Body(
            r.max_speed,
            r.min_turning_radius,
            scenario.sensor.observation_time,
            dynamics=r.dynamics,
            radius=r.width / 2.0,
            heading=heading_of(scenario.start, scenario.destination),
        )
        self.space = SearchSpace(scenario, prune_by_bound=self._planning.prune_by_bound)
        self.estimator = estimator or make_estimator(scenario.planner.improvement, model)

    @property
    def body(self) -> Body:
        return self._body

    @property
    def planning(self) -> PlanningConfig:
        return self._planning

    def start(self) -> Point:
        return self.scenario.start

    def initial_state(self) -> Belief:
        return Belief(*self.scenario.prior())

    def draw_truth(self, rng: np.random.Generator, fixed: float | None) -> float:
        """``W = rng.uniform(a0, b0)``, drawn even when the width is fixed (model §9)."""
        a0, b0 = self.scenario.prior()
        w = float(rng.uniform(a0, b0))
        return w if fixed is None else float(fixed)

    def truth_fields(self, truth: float | None) -> dict[str, Any]:
        """``{"width": W}`` (cm); NaN before the draw."""
        return {"width": math.nan if truth is None else truth}

    def planner(self, position: Point, state: Belief) -> Planner:
        return Planner(self.space, position, state, self.estimator, self._planning.share_searches)

    def action(self, planner: Planner, x: Point) -> Action:
        if planner.best_is_detour(x):
            return Action(ActionKind.COMMIT, self.scenario.detour_entrance, "detour")
        return Action(ActionKind.OBSERVE, planner.best_target(x))

    def predictions(self, planner: Planner, x: Point) -> list[Prediction]:
        return [Prediction(j, p, bel) for j, p, bel in planner.best_outcomes(x)]

    def measure(self, at: Point, truth: float, rng: np.random.Generator) -> float:
        """``M = W + e(y)(2u − 1)`` with one uniform ``u`` from ``rng`` (model §9)."""
        u = float(rng.uniform())
        return truth + self.space.error_at(at) * (2.0 * u - 1.0)

    def interpret(self, at: Point, state: Belief, m: float) -> Observation:
        """Classify a measurement; undecided continues from bin ``I_j`` (model §3)."""
        s = self.scenario
        e = self.space.error_at(at)
        status = classify(m, e, s.robot.width)
        if status is Status.PASSABLE:
            return Observation(m, "pass", route="gate")
        if status is Status.IMPASSABLE:
            return Observation(m, "impassable", route="detour")
        out = outcomes(state, e, s.robot.width, s.planner.granularity)
        kept = out.bins.tolist()
        j = measurement_bin(m, e, s.robot.width, s.planner.granularity)
        if j not in kept:
            nearest = nearest_bin(j, kept)
            assert nearest is not None, "an undecided belief always keeps a bin"
            j = nearest
        lo, hi = out.beliefs[kept.index(j)]
        return Observation(m, "undecided", key=j, state=Belief(float(lo), float(hi)))

    def fallback_target(self) -> Point:
        """The always-feasible tentative plan: observe at the gate point."""
        return self.scenario.gate

    def fallback_route(self) -> str:
        """An undecided fallback observation takes the detour (always feasible)."""
        return "detour"

    def route_legs(self, at: Point, route: str) -> list[tuple[Point, float]]:
        s = self.scenario
        if route == "gate":
            legs = [
                (s.gate, math.dist(at, s.gate)),
                (s.destination, math.dist(s.gate, s.destination)),
            ]
        else:
            legs = [
                (s.detour_entrance, math.dist(at, s.detour_entrance)),
                (s.destination, s.detour_length),
            ]
        return [leg for leg in legs if leg[1] > 0.0]


def nearest_bin(key: int, keys: Sequence[int]) -> int | None:
    """The kept bin nearest to ``key`` (the lower one on ties)."""
    if not keys:
        return None
    return min(keys, key=lambda k: (abs(k - key), k))


def warm_up() -> None:
    """Compile (or load from Numba's cache) every kernel a gate-world planning step uses.

    The one-step search on a tiny input, then a planner with bound pruning on the
    built-in scenario (its kernel of its own): without them a first measured run
    paid the compilation as planning time.
    """
    kernels.warm_up()
    s = CODEC.builtin("miura-shirai")
    d = GateDomain(s, PlanningConfig(prune_by_bound=True))
    p = d.planner(s.start, d.initial_state())
    p.generate()
    p.prune(s.start)
    if p.has_open():
        p.next_nodes()
        p.iterate()
