"""The two-passages world as a :class:`pacs.Domain`: what the scheduler plans and acts in."""

from __future__ import annotations

import math

import numpy as np
from pacs import (
    Action,
    ActionKind,
    Body,
    Observation,
    PlanningConfig,
    Point,
    Prediction,
)

from pacs_passages.planner import PassagesPlanner
from pacs_passages.scenario import PassagesScenario
from pacs_passages.world import (
    CLOSED,
    DOORS,
    ENTRANCE,
    FALLBACK,
    FALLBACK_LENGTH,
    GOAL,
    OBSERVATION_TIME,
    OPEN,
    PASSAGES,
    READINGS,
    START,
    Belief,
    Readings,
    Truth,
    decided_route,
    joint_likelihood,
    update,
)

#: The robot's minimum turning radius (cm), for the consistency criterion.
TURNING_RADIUS = 50.0


class PassagesDomain:
    """A ``Domain[Belief, Truth, PassagesPlanner]``.

    The state is the belief (P(open) of each passage), the truth whether each is
    open, a measurement the reading of each (``("open", "closed")``).

    Args:
        scenario: the world's parameters.
        planning: how it is planned (default: the scenario's ``node_time``).
    """

    def __init__(self, scenario: PassagesScenario, planning: PlanningConfig | None = None) -> None:
        self.scenario = scenario
        self.body = Body(
            speed=scenario.speed,
            min_turning_radius=TURNING_RADIUS,
            observation_time=OBSERVATION_TIME,
            dynamics=scenario.dynamics,
            heading=math.atan2(GOAL[1] - START[1], GOAL[0] - START[0]),  # facing the goal
        )
        self.planning = planning or PlanningConfig(node_time=scenario.node_time)

    # -- the agent ------------------------------------------------------------------------

    def start(self) -> Point:
        """Where the robot starts (cm)."""
        return START

    def initial_state(self) -> Belief:
        """The prior: each passage open with probability ``p_open``."""
        return (self.scenario.p_open,) * len(PASSAGES)

    def planner(self, position: Point, state: Belief) -> PassagesPlanner:
        """A fresh planner for the belief ``state`` with the robot at ``position``."""
        return PassagesPlanner(self.scenario, position, state)

    def action(self, planner: PassagesPlanner, x: Point) -> Action:
        """Observe at the best point, or commit to the fallback when it is best."""
        y = planner.best_target(x)
        if y == ENTRANCE:
            return Action(ActionKind.COMMIT, y, FALLBACK)
        return Action(ActionKind.OBSERVE, y)

    def predictions(self, planner: PassagesPlanner, x: Point) -> list[Prediction[Belief]]:
        """The readings at the best point that leave the route open, with their beliefs."""
        y = planner.best_target(x)
        if y == ENTRANCE:
            return []
        qs = self.scenario.false_reading_at(y)
        out = []
        for readings in READINGS:
            p = joint_likelihood(planner.belief, readings, qs)
            after = update(planner.belief, readings, qs)
            if p > 0.0 and decided_route(after, y) is None:
                out.append(Prediction(readings, p, after))
        return out

    def interpret(self, at: Point, state: Belief, measurement: Readings) -> Observation:
        """What readings taken at ``at`` mean: a route, or the belief after them.

        Raises:
            ValueError: a measurement that is not one reading per passage.
        """
        readings = tuple(measurement)
        if len(readings) != len(PASSAGES) or not set(readings) <= {OPEN, CLOSED}:
            raise ValueError(f"a measurement is open or closed per passage, got {measurement!r}")
        after = update(state, readings, self.scenario.false_reading_at(at))
        route = decided_route(after, at)
        if route == FALLBACK:
            return Observation(measurement, "both closed", route=FALLBACK)
        if route is not None:
            return Observation(measurement, f"{route} open", route=route)
        return Observation(measurement, "undecided", key=readings, state=after)

    def fallback_target(self) -> Point:
        """The always-feasible plan observes at the left door (which decides the left)."""
        return DOORS[0]

    def fallback_route(self) -> str:
        """The route of the always-feasible plan when its reading decides nothing."""
        return FALLBACK

    def route_legs(self, at: Point, route: str) -> list[tuple[Point, float]]:
        """The legs (end, length in cm) of ``route`` from ``at`` to the goal."""
        if route == FALLBACK:
            legs = [(ENTRANCE, math.dist(at, ENTRANCE)), (GOAL, FALLBACK_LENGTH)]
        else:
            centre = dict(PASSAGES)[route]
            legs = [(centre, math.dist(at, centre)), (GOAL, math.dist(centre, GOAL))]
        return [leg for leg in legs if leg[1] > 0.0]

    # -- the environment ------------------------------------------------------------------

    def draw_truth(self, rng: np.random.Generator, fixed: Truth | None) -> Truth:
        """Whether each passage is open, drawn from the prior (``fixed`` replaces it)."""
        drawn = tuple(bool(rng.uniform() < self.scenario.p_open) for _ in PASSAGES)
        return drawn if fixed is None else tuple(bool(v) for v in fixed)

    def truth_fields(self, truth: Truth | None) -> dict[str, object]:
        """The truth in a trial's summary: ``{"open": [1.0, 0.0]}`` (NaN before it is drawn)."""
        if truth is None:
            return {"open": [math.nan] * len(PASSAGES)}
        return {"open": [float(v) for v in truth]}

    def measure(self, at: Point, truth: Truth, rng: np.random.Generator) -> Readings:
        """A reading of each passage from ``at``: false with the sensor's probability."""
        qs = self.scenario.false_reading_at(at)
        out = []
        for is_open, q in zip(truth, qs, strict=True):
            false = bool(rng.uniform() < q)
            out.append(OPEN if is_open != false else CLOSED)
        return tuple(out)
