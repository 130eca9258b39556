"""The anytime planner of the two-passages world: which observation point to read from.

A candidate plan is *drive to an observation point, read both passages, then
follow the belief*: through a passage the reading shows open, the fallback once
both are known closed, else a look from the doors. Its cost is the expected
time to the goal (s). The planner evaluates candidates best bound first, two in
the initial computation and one per iteration; evaluating one searches one node
per joint reading of the passages (:data:`NODES_PER_POINT`).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray
from pacs import Point, PreFss, Segment

from pacs_passages.scenario import PassagesScenario
from pacs_passages.world import (
    DOORS,
    ENTRANCE,
    FALLBACK,
    OBSERVATION_TIME,
    PASSAGES,
    POINTS,
    READINGS,
    ROUTES,
    Belief,
    decided_route,
    joint_likelihood,
    route_length,
    update,
)

#: Search nodes of one candidate's evaluation: one per joint reading.
NODES_PER_POINT = len(READINGS)
#: Candidates the initial computation evaluates.
INITIAL_POINTS = 2


class PassagesPlanner:
    """An :class:`~pacs.AnytimePlanner` over the observation points, for one belief.

    Args:
        scenario: the world's parameters (speed, sensor).
        x: where the robot is when planning starts (cm).
        belief: the probability that each passage is open.
    """

    def __init__(self, scenario: PassagesScenario, x: Point, belief: Belief) -> None:
        self.scenario, self.belief, self.root = scenario, belief, x
        #: Candidates not evaluated yet, best lower bound first.
        self.pending: list[Point] = sorted((p for _, p in POINTS), key=lambda y: self.bound(y, x))
        #: Evaluated candidate → expected time (s) from reaching it to the goal.
        self.after: dict[Point, float] = {}

    # -- costs (s) ------------------------------------------------------------------------

    def travel(self, a: Point, b: Point) -> float:
        """The time (s) to drive from ``a`` to ``b``."""
        return math.dist(a, b) / self.scenario.speed

    def route_time(self, at: Point, route: str) -> float:
        """The time (s) to drive ``route`` from ``at`` to the goal."""
        return route_length(at, route) / self.scenario.speed

    def bound(self, y: Point, x: Point) -> float:
        """A lower bound of the cost of observing at ``y`` from ``x``: no detour after it."""
        return self.travel(x, y) + OBSERVATION_TIME + min(self.route_time(y, r) for r in ROUTES)

    def settle(self, z: Point, belief: Belief) -> float:
        """The expected time (s) from ``z`` to the goal once far readings no longer pay.

        The best of the fallback and, for each passage not known closed, a look from
        its door (which decides it) then its route if open, else the same from there.
        """
        best = self.route_time(z, FALLBACK)
        for i, (name, _) in enumerate(PASSAGES):
            p = belief[i]
            if p > 0.0:
                closed = (*belief[:i], 0.0, *belief[i + 1 :])
                door = DOORS[i]
                look = self.travel(z, door) + OBSERVATION_TIME
                then = p * self.route_time(door, name) + (1.0 - p) * self.settle(door, closed)
                best = min(best, look + then)
        return best

    def _evaluate_next(self) -> int:
        """Evaluate the best pending candidate: read there, then act; the nodes searched.

        Its value is the expected time (s) from reaching it to the goal, one search
        node per joint reading.
        """
        y = self.pending.pop(0)
        qs = self.scenario.false_reading_at(y)
        total, nodes = OBSERVATION_TIME, 0
        for readings in READINGS:
            nodes += 1
            p = joint_likelihood(self.belief, readings, qs)
            if p > 0.0:
                after = update(self.belief, readings, qs)
                route = decided_route(after, y)
                total += p * (self.settle(y, after) if route is None else self.route_time(y, route))
        self.after[y] = total
        return nodes

    def cost(self, y: Point, x: Point) -> float:
        """The cost (s) of the evaluated candidate ``y`` with the robot at ``x``."""
        return self.travel(x, y) + self.after[y]

    # -- the AnytimePlanner protocol ------------------------------------------------------

    def initial_nodes(self) -> int:
        """Nodes :meth:`generate` searches."""
        return NODES_PER_POINT * min(INITIAL_POINTS, len(self.pending))

    def generate(self, near: Segment | None = None) -> int:
        """Evaluate the first candidates; the nodes searched."""
        return sum(self._evaluate_next() for _ in range(min(INITIAL_POINTS, len(self.pending))))

    def iterate(self) -> int:
        """Evaluate the next candidate; the nodes searched."""
        return self._evaluate_next() if self.pending else 0

    def prune(self, x: Point) -> int:
        """Drop the candidates whose bound cannot beat the best cost at ``x`` (no search)."""
        best = self.best_cost(x)
        self.pending = [y for y in self.pending if self.bound(y, x) < best]
        return 0

    def has_open(self) -> bool:
        """Whether a candidate is left to evaluate."""
        return bool(self.pending)

    def min_next_nodes(self) -> int:
        """Nodes of the next iteration (exact without search)."""
        return self.next_nodes()

    def next_nodes(self) -> int:
        """Nodes the next iteration searches."""
        return NODES_PER_POINT if self.pending else 0

    def open_nodes(self) -> int:
        """Nodes left to search (``pacs plan`` prints it)."""
        return NODES_PER_POINT * len(self.pending)

    def fss(self) -> NDArray[np.float64]:
        """The first subgoals of the evaluated candidates, and the fallback's entrance (cm)."""
        return np.array([*self.after, ENTRANCE], dtype=float)

    def pre_fss(self) -> PreFss:
        """Before :meth:`generate`: every candidate's first subgoal and a bound of its cost."""
        points = [p for _, p in POINTS]
        bounds = [self.bound(y, self.root) for y in points]
        bounds.append(self.route_time(self.root, FALLBACK))
        return PreFss(np.array([*points, ENTRANCE], dtype=float), np.array(bounds))

    def costs(self, x: Point) -> NDArray[np.float64]:
        """Each candidate's cost (s) with the robot at ``x``, in the order of :meth:`fss`.

        Optional in the protocol: the scheduler never asks, ``--strict`` and
        ``check_domain`` do (no NaN, :meth:`best_cost` the least, bounds below).
        """
        return np.array([*(self.cost(y, x) for y in self.after), self.route_time(x, FALLBACK)])

    def best_target(self, x: Point) -> Point:
        """The first subgoal of the best plan: an observation point, or the fallback's entrance."""
        fallback = self.route_time(x, FALLBACK)
        best = min(self.after, key=lambda y: self.cost(y, x), default=None)
        return ENTRANCE if best is None or fallback <= self.cost(best, x) else best

    def best_cost(self, x: Point) -> float:
        """The best plan's cost (s) with the robot at ``x``."""
        return min([self.route_time(x, FALLBACK), *(self.cost(y, x) for y in self.after)])

    def min_new_cost(self, x: Point) -> float:
        """A lower bound (s) of the cost of any candidate not evaluated yet (``inf``: none)."""
        return min((self.bound(y, x) for y in self.pending), default=math.inf)
