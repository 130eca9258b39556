"""The one-step search of an OR node of the doors world (doors spec §4–5).

:class:`Searcher` evaluates every option of an open node ``(z, B)`` — *safe
route now*, *tour now*, *observe at z'* for each successor — with their costs
(s), commits to the cheapest (option order, switching only when cheaper by more
than 1e-9 s) and counts the nodes searched: 2 plus, per successor, 1 + its
merged outcomes.

The joint outcomes of a successor are the product of per-door outcomes, merged
by normalised belief. Both the per-door outcomes (per point, door and interval)
and the successor layouts (per point and undecided-door mask) are computed once
and kept. The merging and costing of the joint outcomes runs in a compiled
kernel (:mod:`pacs.doors.kernels`) or, with ``backend="numpy"``, in NumPy; both
give identical results (tested).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from pacs.core.geometry import Point, dist
from pacs.doors import kernels
from pacs.doors.model import (
    PASSABLE,
    RULED_OUT,
    TIME_TOL,
    JointBelief,
    Points,
    best_tour,
    door_outcomes,
    make_points,
    safe_route,
    undecided,
)
from pacs.doors.scenario import DoorsScenario
from pacs.sensing import Belief

log = logging.getLogger(__name__)

Backend = Literal["numba", "numpy"]
#: Option kinds, in option order.
SAFE, TOUR, OBSERVE = 0, 1, 2


@dataclass(frozen=True, slots=True)
class Outcome:
    """A merged joint outcome with its cost (spec §4).

    Attributes:
        key: code tuple of its first member (one code per door of ``U(B)``).
        probability: its probability.
        belief: normalised belief after it.
        decided: terminal (``U`` empty).
        cost: ``S(z, B')`` when decided, else the tentative ``T(z, B')`` (s).
        lower: ``LB(z, B')`` (s), equal to ``cost`` when decided.
    """

    key: tuple[int, ...]
    probability: float
    belief: JointBelief
    decided: bool
    cost: float
    lower: float


@dataclass(frozen=True, slots=True)
class ObserveOption:
    """*Observe at z'* from ``(x, B)``: its successor, its cost (s) and its outcomes.

    Attributes:
        point: the successor's index.
        cost: ``|xz'|/v + t_obs + Σ P·cost`` (s).
        merged: the kernel's merged, costed outcomes.
        belief: ``B`` (the outcomes' beliefs are built from it on demand).
    """

    point: int
    cost: float
    merged: kernels.Merged
    belief: JointBelief

    @property
    def count(self) -> int:
        """Number of merged outcomes."""
        return len(self.merged.prob)

    @property
    def outcomes(self) -> tuple[Outcome, ...]:
        """The merged outcomes with keys and beliefs (built on each call)."""
        m, b = self.merged, self.belief
        u = undecided(b)
        return tuple(
            Outcome(
                _key(self, g),
                float(m.prob[g]),
                _belief(b, u, m, g),
                bool(m.decided[g]),
                float(m.cost[g]),
                float(m.lower[g]),
            )
            for g in range(len(m.prob))
        )


def _belief(b: JointBelief, u: list[int], m: kernels.Merged, g: int) -> JointBelief:
    new = list(b)
    for i, k in enumerate(u):
        state = int(m.state[g, i])
        new[k] = (
            RULED_OUT
            if state == kernels.S_OUT
            else PASSABLE
            if state == kernels.S_PASS
            else Belief(float(m.a[g, i]), float(m.b[g, i]))
        )
    return tuple(new)


def _key(opt: ObserveOption, g: int) -> tuple[int, ...]:
    return tuple(int(c) for c in opt.merged.combo[g])


@dataclass(frozen=True, slots=True)
class SearchResult:
    """Every option of one OR node and the committed choice.

    Attributes:
        safe: ``S(z, B)`` (s) and its route (−1 fallback, else a door index).
        tour: ``T_tour(z, B)`` (s) and the best tour (door indices).
        observe: the *observe at* options, successors in lexicographic order.
        choice: option index: 0 safe, 1 tour, ``2 + i`` observe option ``i``.
        cost: the chosen option's cost (s).
        nodes: nodes searched, ``2 + Σ_z' (1 + merged outcomes)``.
    """

    safe: tuple[float, int]
    tour: tuple[float, tuple[int, ...]]
    observe: tuple[ObserveOption, ...]
    choice: int
    cost: float
    nodes: int

    def costs(self) -> NDArray[np.float64]:
        """Every option's cost (s), in option order."""
        return np.array([self.safe[0], self.tour[0], *(o.cost for o in self.observe)])


class Searcher:
    """One-step searches for one scenario (tables shared by every planner of it).

    Args:
        scenario: the doors scenario.
        backend: ``"numba"`` (default when available) or ``"numpy"``.
    """

    def __init__(self, scenario: DoorsScenario, backend: Backend | None = None) -> None:
        self.s = scenario
        self.points: Points = make_points(scenario)
        if backend is None:
            backend = "numba" if kernels.AVAILABLE else "numpy"
        self.backend: Backend = backend
        xy = self.points.xy
        n, k_doors = len(xy), scenario.k
        #: ``e_k(z)`` (cm) and ``door_k(z)`` (s) per point and door: the floats of the model.
        self.errors = np.zeros((n, k_doors))
        self.door_times = np.zeros((n, k_doors))
        for i in range(n):
            p = self.points.point(i)
            for k in range(k_doors):
                self.errors[i, k] = 0.0 if self.points.door[i] == k else scenario.error(k, p)
                self.door_times[i, k] = scenario.door_time(k, p)
        self.fallback_times = np.array(
            [scenario.fallback_time(self.points.point(i)) for i in range(len(xy))]
        )
        self._layouts: dict[tuple[Point, int], NDArray[np.intp]] = {}
        self._door_out: dict[tuple[int, int, float, float], tuple[NDArray, NDArray, NDArray]] = {}
        self._geo: dict[int, kernels.Geometry] = {}
        self._tours: dict[int, NDArray[np.int64]] = {}
        self._lb: dict[tuple[int, int], NDArray[np.int64]] = {}

    # -- geometry -------------------------------------------------------------------
    def error_sum(self, x: Point, mask: int) -> float:
        """``Σ_{k ∈ mask} e_k(x)`` (cm), doors summed in index order."""
        total = 0.0
        for k in range(self.s.k):
            if mask >> k & 1:
                total += self.s.error(k, x)
        return total

    def successors(self, x: Point, b: JointBelief) -> NDArray[np.intp]:
        """Successor indices of ``x`` under ``B`` (spec §4), cached per (x, U-mask)."""
        mask = sum(1 << k for k in undecided(b))
        key = (x, mask)
        got = self._layouts.get(key)
        if got is None:
            limit = self.s.reobserve_ratio * self.error_sum(x, mask) + 1e-12
            door = self.points.door
            sums = np.zeros(len(door))
            for k in range(self.s.k):
                if mask >> k & 1:
                    sums = sums + self.errors[:, k]
            in_u = np.array([d >= 0 and bool(mask >> int(d) & 1) for d in door])
            ok = np.where(door >= 0, in_u, sums <= limit)
            xy = self.points.xy
            ok &= ~((xy[:, 0] == x[0]) & (xy[:, 1] == x[1]))
            got = np.flatnonzero(ok).astype(np.intp)
            self._layouts[key] = got
        return got

    # -- per-door outcomes ------------------------------------------------------------
    def door_table(self, z: int, k: int, x: Belief) -> tuple[NDArray, NDArray, NDArray]:
        """Codes, probabilities and ``(a, b)`` (NaN for decided) of door ``k`` seen from ``z``."""
        key = (z, k, x.a, x.b)
        got = self._door_out.get(key)
        if got is None:
            outs = door_outcomes(self.s, x, float(self.errors[z, k]))
            codes = np.array([o.code for o in outs], dtype=np.int64)
            probs = np.array([o.probability for o in outs], dtype=np.float64)
            ab = np.array(
                [
                    (o.entry.a, o.entry.b) if isinstance(o.entry, Belief) else (math.nan, math.nan)
                    for o in outs
                ],
                dtype=np.float64,
            ).reshape(-1, 2)
            got = (codes, probs, ab)
            self._door_out[key] = got
        return got

    # -- observe at z' ---------------------------------------------------------------------
    def geometry(self, z: int) -> kernels.Geometry:
        """Route data of successor ``z`` for the kernels (cached)."""
        got = self._geo.get(z)
        if got is None:
            s = self.s
            zp = self.points.point(z)
            gs = [d.position for d in s.doors]
            got = kernels.Geometry(
                dt_z=self.door_times[z].copy(),
                fb_z=float(self.fallback_times[z]),
                dz=np.array([dist(zp, g) for g in gs]),
                dgg=np.array([[dist(g, h) for h in gs] for g in gs]),
                dt_g=np.array([[s.door_time(k, g) for k in range(s.k)] for g in gs]),
                fb_g=np.array([s.fallback_time(g) for g in gs]),
                length=np.array([d.route_length for d in s.doors]),
                v=s.max_speed,
                t_obs=s.observation_time,
                w_r=s.robot_width,
            )
            self._geo[z] = got
        return got

    def observe(self, x: Point, b: JointBelief, z: int) -> ObserveOption:
        """The option *observe at z* from ``(x, B)``: merged outcomes and cost (spec §4)."""
        return self._observe(x, b, z, self._context(b))

    def _context(
        self, b: JointBelief
    ) -> tuple[list[int], NDArray[np.int64], NDArray[np.int64], NDArray[np.int64], int]:
        """What every successor of a node shares: ``U``, its array, status, tours, mask."""
        u = undecided(b)
        mask = sum(1 << k for k in u)
        status = np.array(
            [0 if isinstance(e, Belief) else (1 if e is PASSABLE else 2) for e in b], dtype=np.int64
        )
        tours = self._tours.get(mask)
        if tours is None:
            tours = self._tours[mask] = kernels.tour_table(u)
        return u, np.array(u, dtype=np.int64), status, tours, mask

    def _observe(
        self,
        x: Point,
        b: JointBelief,
        z: int,
        ctx: tuple[list[int], NDArray[np.int64], NDArray[np.int64], NDArray[np.int64], int],
    ) -> ObserveOption:
        s = self.s
        u, u_arr, status, tours, mask = ctx
        geo = self.geometry(z)
        lb_order = self._lb.get((z, mask))
        if lb_order is None:
            lb_order = np.array(sorted(u, key=lambda k: (geo.dt_z[k], k)), dtype=np.int64)
            self._lb[(z, mask)] = lb_order
        tables = [self.door_table(z, k, b[k]) for k in u]  # type: ignore[arg-type]
        if len(tables) == 1:
            codes, probs, ab = tables[0]
        else:
            codes = np.concatenate([t[0] for t in tables])
            probs = np.concatenate([t[1] for t in tables])
            ab = np.concatenate([t[2] for t in tables])
        counts = np.array([len(t[0]) for t in tables], dtype=np.int64)
        search = kernels.search_numba if self.backend == "numba" else kernels.search_numpy
        m = search(u_arr, codes, probs, ab, counts, status, geo, tours, lb_order)
        # the key is the first member's code tuple: its rows in the tables
        base = np.cumsum(counts) - counts
        m = kernels.Merged(
            codes[m.combo + base[None, :]], m.prob, m.state, m.a, m.b, m.decided, m.cost, m.lower
        )
        expected = 0.0
        for p, c in zip(m.prob.tolist(), m.cost.tolist(), strict=True):
            expected += p * c
        cost = dist(x, self.points.point(z)) / s.max_speed + s.observation_time + expected
        return ObserveOption(z, cost, m, b)

    # -- the one-step search -------------------------------------------------------------
    def search(self, x: Point, b: JointBelief) -> SearchResult:
        """All options of the OR node ``(x, B)`` and the committed choice."""
        safe = safe_route(self.s, x, b)
        tour = best_tour(self.s, x, b)
        ctx = self._context(b)
        obs = tuple(self._observe(x, b, int(z), ctx) for z in self.successors(x, b).tolist())
        choice: int = 0
        cost: float = safe[0]
        if tour[0] < cost - TIME_TOL:
            choice, cost = 1, tour[0]
        for i, o in enumerate(obs):
            if o.cost < cost - TIME_TOL:
                choice, cost = 2 + i, o.cost
        nodes = 2 + sum(1 + o.count for o in obs)
        return SearchResult(safe, tour, obs, choice, cost, nodes)
