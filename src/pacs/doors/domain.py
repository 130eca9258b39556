"""The doors world as a scheduling :class:`~pacs.core.protocols.Domain` (doors spec §9).

Glue between the doors scenario, model and planner on one side and the
domain-agnostic scheduler and event loop on the other. The planning state is a
:data:`~pacs.doors.model.JointBelief`, the hidden truth a tuple of door widths
(cm), a measurement one width per door (cm), and an outcome's key the joint
code tuple of the merged outcome (:mod:`pacs.doors.search`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from pacs.core.config import PlanningConfig
from pacs.core.estimators import Estimator, LearnedModel
from pacs.core.geometry import Point, Segment
from pacs.core.motion import heading_of
from pacs.core.scheduler import Action, ActionKind, Body, Observation, Prediction
from pacs.doors.codec import CODEC
from pacs.doors.features import DOORS_FEATURES
from pacs.doors.learning import make_estimator
from pacs.doors.model import FALLBACK, JointBelief, normalise, prior_belief, safe_route
from pacs.doors.planner import DoorsPlanner, interpret_observation
from pacs.doors.scenario import DoorsScenario
from pacs.doors.search import Searcher

#: The fallback route's name; door ``k`` (0-based) is ``f"door {k + 1}"``.
FALLBACK_ROUTE = "fallback"

Widths = tuple[float, ...]


def route_name(route: int) -> str:
    """``fallback`` or ``door k`` (``k = 1…K``) for a model route index."""
    return FALLBACK_ROUTE if route == FALLBACK else f"door {route + 1}"


def route_index(name: str, k: int) -> int:
    """The model route index of a route name (:func:`route_name`'s inverse).

    Raises:
        ValueError: not a route of a scenario with ``k`` doors.
    """
    if name == FALLBACK_ROUTE:
        return FALLBACK
    head, _, num = name.partition(" ")
    if head == "door" and num.isdigit() and 1 <= int(num) <= k:
        return int(num) - 1
    raise ValueError(f"unknown route {name!r}")


class DoorsDomain:
    """The doors world of a scenario.

    One :class:`Searcher` (with its tables) serves every planner, so planners of
    a trial, and trials sharing a domain, share the geometry work.

    Args:
        scenario: the world.
        planning: how it is planned (default: the scenario's
            :meth:`~pacs.doors.scenario.DoorsScenario.planning_defaults`): its
            planners search with ``workers`` threads, ``share_searches`` and
            ``prune_by_bound``.
        estimator: improvement estimator (default: the scenario's ``improvement``).
        model: a learned model for ``learned`` (default: the one shipped for the
            scenario's name, else ``building-small``'s); a
            :class:`~pacs.doors.learning.LearnedModel` or the path of its JSON file.
    """

    def __init__(
        self,
        scenario: DoorsScenario,
        planning: PlanningConfig | None = None,
        estimator: Estimator | None = None,
        model: LearnedModel | str | Path | None = None,
    ) -> None:
        self.scenario = scenario
        self._planning = planning if planning is not None else scenario.planning_defaults()
        s = scenario
        self._body = Body(
            s.max_speed,
            s.min_turning_radius,
            s.observation_time,
            dynamics=s.dynamics,
            radius=s.robot_width / 2.0,
            heading=heading_of(s.start, s.destination),
        )
        self.searcher = Searcher(scenario, prune_by_bound=self._planning.prune_by_bound)
        if estimator is None:
            estimator = make_estimator(scenario.improvement, _model(model), scenario.name)
        self.estimator = estimator

    @property
    def body(self) -> Body:
        return self._body

    @property
    def planning(self) -> PlanningConfig:
        return self._planning

    def start(self) -> Point:
        return self.scenario.start

    def initial_state(self) -> JointBelief:
        """The prior, normalised at ``S`` (spec §3)."""
        s = self.scenario
        return normalise(s, s.start, prior_belief(s))

    def draw_truth(self, rng: np.random.Generator, fixed: float | Sequence[float] | None) -> Widths:
        """``W_k = rng.uniform(a0_k, b0_k)``, door by door, drawn even when fixed (spec §9).

        ``fixed`` is one width per door, or one width (cm) for every door.

        Raises:
            ValueError: ``fixed`` is not one finite width per door.
        """
        s = self.scenario
        drawn = tuple(float(rng.uniform(*s.prior(k))) for k in range(s.k))
        if fixed is None:
            return drawn
        if isinstance(fixed, int | float):
            fixed = [fixed] * s.k
        widths = tuple(float(w) for w in fixed)
        if len(widths) != s.k or not all(math.isfinite(w) for w in widths):
            raise ValueError(f"need one finite width per door ({s.k})")
        return widths

    def truth_fields(self, truth: Widths | None) -> dict[str, Any]:
        """``{"widths": [W_1, …, W_K]}`` (cm); NaN before the draw."""
        if truth is None:
            return {"widths": [math.nan] * self.scenario.k}
        return {"widths": list(truth)}

    def planner(self, position: Point, state: JointBelief) -> DoorsPlanner:
        p = self._planning
        return DoorsPlanner(
            self.scenario, position, state, self.estimator, self.searcher, p.workers,
            p.share_searches,
        )  # fmt: skip

    def action(self, planner: DoorsPlanner, x: Point) -> Action:
        a = planner.best_action(x)
        if a.kind == "route":
            return Action(ActionKind.COMMIT, a.target, route_name(a.route))
        return Action(ActionKind.OBSERVE, a.target)

    def predictions(self, planner: DoorsPlanner, x: Point) -> list[Prediction]:
        return [Prediction(p.key, p.probability, p.belief) for p in planner.best_outcomes(x)]

    def measure(self, at: Point, truth: Widths, rng: np.random.Generator) -> Widths:
        """``M_k = W_k + e_k(y)(2u − 1)``, one uniform per door, door by door (spec §9)."""
        s = self.scenario
        out = []
        for k in range(s.k):
            u = float(rng.uniform())
            out.append(truth[k] + s.error(k, at) * (2.0 * u - 1.0))
        return tuple(out)

    def interpret(self, at: Point, state: JointBelief, measurement: Sequence[float]) -> Observation:
        """The merged outcome a real observation at ``at`` is in (spec §9).

        Decided: the safe route from ``at`` under the outcome's belief; otherwise
        the outcome's joint code tuple and belief.

        Raises:
            ValueError: not one finite measurement per door, or ``at`` is not an
                observation point.
        """
        m = tuple(float(v) for v in measurement)
        key, belief, decided = interpret_observation(self.scenario, self.searcher, at, state, m)
        if decided:
            _, route = safe_route(self.scenario, at, belief)
            return Observation(list(m), "decided", route=route_name(route))
        return Observation(list(m), "undecided", key=key, state=belief)

    def fallback_target(self) -> Point:
        """The always-feasible tentative plan: observe at the first door's point."""
        return self.scenario.doors[0].position

    def fallback_route(self) -> str:
        """An undecided fallback observation takes the fallback route (always passable)."""
        return FALLBACK_ROUTE

    def route_legs(self, at: Point, route: str) -> list[tuple[Point, float]]:
        """``fallback``: ``at → F → D`` (``L_F``); ``door k``: ``at → G_k → D`` (``ℓ_k``)."""
        s = self.scenario
        r = route_index(route, s.k)
        if r == FALLBACK:
            legs = [
                (s.fallback_entrance, math.dist(at, s.fallback_entrance)),
                (s.destination, s.fallback_length),
            ]
        else:
            d = s.doors[r]
            legs = [(d.position, math.dist(at, d.position)), (s.destination, d.route_length)]
        return [leg for leg in legs if leg[1] > 0.0]


def _model(model: LearnedModel | str | Path | None) -> LearnedModel | None:
    """A learned model from a path (loaded) or as given (``None``: the shipped one)."""
    if model is None or isinstance(model, LearnedModel):
        return model
    return LearnedModel.load(model, DOORS_FEATURES)


def warm_up() -> None:
    """Compile (or load from Numba's cache) the doors kernels on ``building-small``.

    A process's first search otherwise pays for it, and under the measured clock
    that is the first run's planning time.
    """
    s = CODEC.builtin("building-small")
    Searcher(s).search(s.start, prior_belief(s))
    # Every compiled path a planning step takes, not only the one-step search: an
    # iteration's batched searches, the count of the next one, the learned estimator's
    # features, and with bound pruning the bounds (of the root on a segment, as in
    # mode overlap). Without them a first measured run paid seconds of compilation.
    for prune in (False, True):
        d = DoorsDomain(s, PlanningConfig(prune_by_bound=prune))
        p = d.planner(s.start, d.initial_state())
        p.generate(Segment(s.start, (s.start[0], s.start[1] + 100.0)) if prune else None)
        p.prune(s.start)
        for _ in range(2):
            if not p.has_open():
                break
            p.min_next_nodes()
            p.next_nodes()
            p.iterate()
            p.prune(s.start)
