"""The doors world's anytime planner (doors spec §5, model §5).

:class:`DoorsPlanner` plans from one root ``(x0, B)``: the initial FSS
computation makes one candidate per option of the root (*safe route now*,
*tour now*, *observe at y* per successor), each iteration expands every open
node of the active candidates by a one-step search (:mod:`pacs.doors.search`),
and pruning drops candidates that cannot beat the best plan. It has the methods
of the scheduler's ``AnytimePlanner`` protocol.

A candidate's cost with the robot at ``x`` is ``C_p = |x y_p|/v + rest_p`` (s),
``rest_p`` kept additively: the fixed part of every expanded node plus
``Σ_open P(n)·T(n)``.
"""

from __future__ import annotations

import functools
import gc
import logging
import math
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import Literal, TypeVar

import numpy as np
from numpy.typing import NDArray

from pacs.core.budget import check_step
from pacs.core.config import MAX_WORKERS
from pacs.core.estimators import Estimator
from pacs.core.geometry import Point, Segment, dist
from pacs.core.overlap import PreFss, terminal_cap
from pacs.doors.bounds import incumbent, probe, root_bounds, root_needed
from pacs.doors.model import (
    FALLBACK,
    PASSABLE,
    RULED_OUT,
    JointBelief,
    best_tour,
    interpret,
    normalise,
    safe_route,
    tour_cost,
    undecided,
)
from pacs.doors.opens import OpenBlock, OpenNode, OpenNodes, count_all, expand
from pacs.doors.scenario import DoorsScenario
from pacs.doors.search import ObserveOption, Searcher, SearchResult
from pacs.sensing import Belief

log = logging.getLogger(__name__)

_R = TypeVar("_R")


def step_bytes_per_node(k: int) -> int:
    """Upper estimate of a planning step's memory per node searched (B), ``K`` doors (spec §12).

    A step keeps every one-step search's result until it ends: per merged
    outcome (a node) its key, state and interval columns (``4·8`` B per door of
    ``U``, ``|U| ≤ K``), probability, cost and lower bound (``3·8`` B) and its
    flag (1 B); per successor 24 B. A search split over threads concatenates
    its parts (twice that), and the open nodes the step creates add 64 B per
    node searched (5 B measured on a four-door scenario): ``2·(32K + 25) + 64``.
    """
    return 2 * (32 * k + 25) + 64


def _gc_paused(step: Callable[..., _R]) -> Callable[..., _R]:
    """Run a planning step with Python's cyclic garbage collector paused.

    A step builds some 10⁵ container objects (open nodes, outcomes, tuples), none
    of them in a reference cycle, so reference counting frees them all. The
    collector's full passes over them were 40 % of a step's time on
    ``building``, and how many it made depended on what the process had built
    before (a measured run after a large one collected less), so a step pauses
    it and restores it after (a paused collector is left paused).
    """

    @functools.wraps(step)
    def run(*args: object, **kwargs: object) -> _R:
        if not gc.isenabled():
            return step(*args, **kwargs)
        gc.disable()
        try:
            return step(*args, **kwargs)
        finally:
            gc.enable()

    return run


Kind = Literal["safe", "tour", "observe"]


@dataclass(slots=True)
class Candidate:
    """One candidate plan at the root (mutable bookkeeping of the planner).

    Attributes:
        kind: ``safe``, ``tour`` or ``observe``.
        subgoal: first subgoal ``y_p`` (cm).
        fixed: the fixed part of ``rest_p`` (s).
        open: its open nodes.
        route: for ``safe``, the route (−1 fallback, else a door); tour: the doors.
        option: for ``observe``, the root's option *observe at y_p* (its merged outcomes).
        nodes: nodes searched in this candidate's tree.
    """

    kind: Kind
    subgoal: Point
    fixed: float
    open: OpenNodes = field(default_factory=OpenNodes)
    route: int = FALLBACK
    tour: tuple[int, ...] = ()
    option: ObserveOption | None = None
    point: int = -1

    def rest(self) -> float:
        """``rest_p`` (s): fixed part plus ``Σ_open P·T``."""
        return self.open.weighted_cost(self.fixed)


@dataclass(frozen=True, slots=True)
class Action:
    """What executing the best plan means (for the scheduler's domain adapter).

    Attributes:
        kind: ``route`` (drive a decided route) or ``observe`` (go to ``target``
            and observe there).
        target: the first subgoal (cm).
        route: for ``route``, −1 fallback or the door index.
    """

    kind: Literal["route", "observe"]
    target: Point
    route: int = FALLBACK


@dataclass(frozen=True, slots=True)
class Predicted:
    """A predicted OR-node outcome of the best plan's observation (spec §7)."""

    key: tuple[int, ...]
    probability: float
    belief: JointBelief


class DoorsPlanner:
    """Anytime AND-OR planner of the doors world from one root ``(x0, B)``.

    Args:
        scenario: the doors scenario.
        x0: root position (cm).
        belief: root belief (normalised here; must stay undecided).
        estimator: improvement estimator (:mod:`pacs.core.estimators`).
        searcher: shared search tables of the scenario (made if ``None``).
        workers: threads that share the one-step searches of a planning step
            (1…:data:`~pacs.doors.scenario.MAX_WORKERS`); changes nothing but speed.
        share_searches: a one-step search of a (point, belief) key counts once per
            planning step (spec §8); bound pruning is the searcher's (``Searcher.prune``).

    Raises:
        ValueError: the normalised root belief is decided, or ``workers`` is out
            of range.
    """

    def __init__(
        self,
        scenario: DoorsScenario,
        x0: Point,
        belief: JointBelief,
        estimator: Estimator,
        searcher: Searcher | None = None,
        workers: int = 1,
        share_searches: bool = False,
    ) -> None:
        if not 1 <= workers <= MAX_WORKERS:
            raise ValueError(f"workers must be 1 to {MAX_WORKERS}, got {workers}")
        self.workers = workers
        self.share = share_searches
        self.s = scenario
        self.x0 = (float(x0[0]), float(x0[1]))
        self.belief = normalise(scenario, self.x0, belief)
        if not undecided(self.belief):
            raise ValueError("the root belief is decided: nothing to plan")
        self.estimator = estimator
        self.searcher = searcher if searcher is not None else Searcher(scenario)
        self.candidates: list[Candidate] = []
        self.active: list[int] = []
        self._pending: dict[int, SearchResult] = {}
        self._counts: dict[tuple[int, JointBelief], int] = {}
        self._shared: dict[tuple[int, JointBelief], SearchResult] = {}
        self._root: SearchResult | None = None
        self._root_near: Segment | None = None
        self.nodes_searched = 0
        self.iterations = 0

    # -- nodes ------------------------------------------------------------------------
    def _expand(
        self, opts: Sequence[ObserveOption], at: Sequence[Point], probability: Sequence[float]
    ) -> tuple[list[float], list[OpenBlock]]:
        """:func:`~pacs.doors.opens.expand` with this planner's scenario, tables and estimator."""
        return expand(self.s, self.searcher, self.estimator, opts, at, probability)

    # -- the protocol -------------------------------------------------------------------
    def _check_step(self, what: str, nodes: int) -> None:
        """Refuse a step of ``nodes`` beyond the memory or time limit (spec §12), before it runs."""
        per = step_bytes_per_node(self.s.k)
        check_step(what, nodes, per, self.searcher.rate.rate())

    @_gc_paused
    def initial_nodes(self) -> int:
        """Nodes :meth:`generate` will search, pruned next at the root.

        Without bound pruning the root's search costs every option, and its
        nodes are counted without searching (:meth:`Searcher.count`, exact), so
        that the search is the step's work, on the step's clock (model §9); with
        it, what survives depends on the search, which is computed and kept.

        Raises:
            ResourceLimitError: the computation would exceed the memory or time limit
                (counted first, before anything is searched).
        """
        if self._near(None) is None and self._root is None:
            n = self.searcher.count(self.x0, self.belief)
            self._check_step("initial FSS computation", n)
            return n
        return self._root_search(None).nodes

    def _root_search(self, near: Segment | None) -> SearchResult:
        """The root's search for ``near`` (kept; searched again only for another segment)."""
        want = self._near(near)
        if self._root is None or self._root_near != want:
            self._root, self._root_near = self._initial_search(want), want
        return self._root

    def _near(self, near: Segment | None) -> Segment | None:
        """Where the root search is pruned for (``None``: it costs every option)."""
        if not (self.searcher.prune and self.estimator.prunes):
            return None
        return near if near is not None else Segment(self.x0, self.x0)

    def _initial_search(self, near: Segment | None) -> SearchResult:
        """The root's search: every option, or those that may survive pruning in ``near``."""
        self._check_step("initial FSS computation", self.searcher.count(self.x0, self.belief))
        t0 = time.perf_counter()
        if near is None:
            r = self.searcher.search(self.x0, self.belief, self.workers, every=True)
        else:
            r = self._root_pruned(near)
        self.searcher.rate.add(r.nodes, time.perf_counter() - t0)
        return r

    def _root_pruned(self, near: Segment) -> SearchResult:
        """Cost only the root's options that may survive the first pruning (spec §12).

        With the robot anywhere on ``near`` (from the root ``x0`` to ``e``) when
        the candidates are pruned, each costed candidate bounds every other
        (:func:`~pacs.doors.bounds.incumbent`). *Safe route now* and *tour now*
        first, then the probe — of the options that may survive, the one of
        least bound with the robot at ``e`` — then every option
        :func:`~pacs.doors.bounds.root_needed` keeps against the least bounds.
        """
        s, sr, v, x0 = self.s, self.searcher, self.s.max_speed, self.x0
        e = near.end
        job = sr.prepare(x0, self.belief)
        tour = sr.tour(job)
        sub, length = self._safe_leg(job.safe[1])
        g1 = s.doors[tour[1][0]].position
        best = min(
            incumbent(x0, e, sub, length / v, v),
            incumbent(x0, e, g1, _tour_rest(s, self.belief, tour[1]), v),
        )
        succ = job.arrays[0]
        lower, at_e = root_bounds(x0, e, sr.points.xy[succ], job.dx, sr.betas(job), v)
        at = probe(at_e, root_needed(lower, best))
        if at >= 0:
            got = sr.cost_options(job, np.array([at], dtype=np.intp))
            rest = float(got.cost[0]) - float(job.dx[at]) / v
            best = min(best, incumbent(x0, e, sr.points.point(int(succ[at])), rest, v))
        needed = root_needed(lower, best)
        if at >= 0:
            needed[at] = True
        # the probe is costed again with the others: one batch, in successor order,
        # rather than a copy of a large batch to insert it (it counts once)
        idx = np.flatnonzero(needed)
        return sr.assemble(job, tour, [(idx, sr.cost_options(job, idx, self.workers))])

    def _safe_leg(self, route: int) -> tuple[Point, float]:
        """The safe candidate's first subgoal and route length (cm)."""
        s = self.s
        if route == FALLBACK:
            return s.fallback_entrance, s.fallback_length
        return s.doors[route].position, s.doors[route].route_length

    def pre_fss(self) -> PreFss:
        """Before :meth:`generate`: a superset of its candidates' first subgoals (spec §6.1).

        In order: *safe route now* (its subgoal and exact cost ``S(x, B)``), every
        undecided door point ``G_k`` (the tour's first subgoal is one of them),
        bounded by ``|x G_k|/v + R(G_k)``, and *observe at z* for every successor
        ``z`` of the root, bounded by ``|x z|/v + t_obs + R(z)``, where ``R(q)`` is
        the least route time from ``q``: ``min(fallback(q), min door_k(q))`` over
        the doors not ruled out. Under a pruning estimator the terminal candidate
        whose exact cost exceeds the other's (*safe route now* against *tour now*,
        ``T_tour(x, B)``) by more than :data:`~pacs.core.overlap.CAP_TOL` is left
        out (the doors' entries for the tour), with the motion capped so that it
        is surely pruned (:func:`~pacs.core.overlap.terminal_cap`).
        """
        s, x, b, sr = self.s, self.x0, self.belief, self.searcher
        v = s.max_speed
        open_doors = [k for k, e in enumerate(b) if e is not RULED_OUT]
        # R at the observation points, from the searcher's route times (door points are
        # observation points too).
        least = np.minimum(
            sr.fallback_times, sr.door_times[:, open_doors].min(axis=1, initial=np.inf)
        )

        safe_cost, route = safe_route(s, x, b)
        safe_at = s.fallback_entrance if route == FALLBACK else s.doors[route].position
        g_idx = np.array([sr.points.index(s.doors[k].position) for k in undecided(b)], np.intp)
        z_idx = sr.successors(x, b)
        gs, zs = sr.points.xy[g_idx], sr.points.xy[z_idx]
        door_lb = np.hypot(gs[:, 0] - x[0], gs[:, 1] - x[1]) / v + least[g_idx]
        obs_lb = np.hypot(zs[:, 0] - x[0], zs[:, 1] - x[1]) / v + s.observation_time
        obs_lb = obs_lb + least[z_idx]
        parts = [(np.array([safe_at], dtype=np.float64), np.array([safe_cost])), (gs, door_lb)]
        cap = math.inf
        if self.estimator.prunes:
            tour_cost_x = best_tour(s, x, b)[0]
            if (c := terminal_cap(safe_cost, tour_cost_x, v)) > 0.0:
                parts, cap = parts[1:], c
            elif (c := terminal_cap(tour_cost_x, safe_cost, v)) > 0.0:
                parts, cap = parts[:1], c
        parts.append((zs, obs_lb))
        return PreFss(np.vstack([p for p, _ in parts]), np.concatenate([c for _, c in parts]), cap)

    @_gc_paused
    def generate(self, near: Segment | None = None) -> int:
        """Initial FSS computation: one candidate per root option; returns nodes searched.

        Args:
            near: where the robot may be when the candidates are pruned next
                (default: the root). With ``prune_by_bound`` and a pruning
                estimator, the options that cannot survive that pruning anywhere
                in it are not costed and make no candidate (spec §12).
        """
        r = self._root_search(near)
        n = r.nodes
        s, pts = self.s, self.searcher.points
        v = s.max_speed
        sub, length = self._safe_leg(r.safe[1])
        route = r.safe[1]
        self.candidates = [Candidate("safe", sub, length / v, route=route)]
        _, seq = r.tour
        g1 = s.doors[seq[0]].position
        rest = _tour_rest(s, self.belief, seq)
        self.candidates.append(Candidate("tour", g1, rest, tour=seq))
        opts = r.observe
        subgoals = [pts.point(o.point) for o in opts]
        # |x y_p| is added by costs()
        fixed, blocks = self._expand(opts, subgoals, [1.0] * len(opts))
        for opt, sub, f, block in zip(opts, subgoals, fixed, blocks, strict=True):
            c = Candidate("observe", sub, f, option=opt, point=opt.point)
            c.open = OpenNodes([block])
            self.candidates.append(c)
        self.active = list(range(len(self.candidates)))
        self.nodes_searched += n
        return n

    @_gc_paused
    def _plan_next(self) -> int:
        """Search (once) every open node of the active candidates; nodes the iteration counts.

        The searches not yet done run first, split over :attr:`workers` threads
        (a node searched twice in the step is searched once); the count follows
        in candidate order, as if searched one by one.
        """
        share = self.share
        todo: dict[tuple[int, JointBelief], list[int]] = {}
        for ci in self.active:
            for node in self.candidates[ci].open:
                nid = id(node)
                if nid in self._pending:
                    continue
                key = (node.point, node.belief)
                got = self._shared.get(key) if share else None
                if got is None:
                    todo.setdefault(key, []).append(nid)
                else:
                    self._pending[nid] = got
        if todo:
            self._check_step(f"iteration {self.iterations + 1}", self.next_nodes())
            keys = list(todo)
            jobs = [(pts_point(self, z), b) for z, b in keys]
            t0 = time.perf_counter()
            found = self.searcher.search_many(jobs, self.workers)
            for key, got in zip(keys, found, strict=True):
                for nid in todo[key]:
                    self._pending[nid] = got
            self.searcher.rate.add(sum(r.nodes for r in found), time.perf_counter() - t0)
        return sum(self._pending[id(node)].nodes for node in self._counted())

    def _counted(self) -> Iterator[OpenNode]:
        """The open nodes the next iteration counts, in candidate order.

        With ``share_searches`` a key counts once, and not at all if it was
        searched before.
        """
        share = self.share
        seen: set[tuple[int, JointBelief]] = set()
        for ci in self.active:
            for node in self.candidates[ci].open:
                key = (node.point, node.belief)
                if share:
                    if key in self._shared or key in seen:
                        continue
                    seen.add(key)
                yield node

    @_gc_paused
    def next_nodes(self) -> int:
        """Nodes the next iteration will search (exact, spec §5), counted, not searched.

        Each open node's one-step search is counted by
        :meth:`~pacs.doors.search.Searcher.count`, which costs no outcome; the
        counts are kept until the iteration runs. Nodes are taken as
        :meth:`iterate` takes them (with ``share_searches`` a key counts once,
        and not at all if it was searched before).
        """
        if not self.has_open():
            return 0
        if not self.share:  # every node counts: its block's count, from the columns
            return count_all([self.candidates[ci].open for ci in self.active], self.searcher)
        total = 0
        for node in self._counted():
            key = (node.point, node.belief)
            n = self._counts.get(key)
            if n is None:
                z = pts_point(self, node.point)
                n = self._counts[key] = self.searcher.count(z, node.belief)
            total += n
        return total

    @classmethod
    def next_nodes_many(cls, planners: list[DoorsPlanner]) -> list[int]:
        """:meth:`next_nodes` of each planner, the open nodes of all counted in one call.

        Planners that share searches (``share_searches``) or another searcher
        than the first are counted one by one; counts are integers, the same
        however they are grouped.
        """
        first = planners[0].searcher if planners else None
        batch = [p for p in planners if not p.share and p.searcher is first and p.has_open()]
        if first is not None and batch:
            count_all([p.candidates[ci].open for p in batch for ci in p.active], first)
        return [p.next_nodes() for p in planners]  # the counts are kept: cheap now

    @_gc_paused
    def iterate(self) -> int:
        """Expand every open node of the active candidates; returns nodes searched."""
        total = self._plan_next()
        done: list[tuple[int, OpenNode, SearchResult]] = []
        opts: list[ObserveOption] = []
        for ci in self.active:
            for node in self.candidates[ci].open:
                r = self._pending.pop(id(node))
                if self.share:
                    self._shared.setdefault((node.point, node.belief), r)
                done.append((ci, node, r))
                if r.choice >= 2:
                    opts.append(r.option(r.choice - 2))
        chosen = [node for _, node, r in done if r.choice >= 2]
        at = [pts_point(self, node.point) for node in chosen]
        fixed, blocks = self._expand(opts, at, [node.probability for node in chosen])
        new: dict[int, list[OpenBlock]] = {ci: [] for ci in self.active}
        j = 0
        for ci, node, r in done:  # the fixed parts are added in node order
            c = self.candidates[ci]
            if r.choice < 2:
                c.fixed += node.probability * r.cost
            else:
                c.fixed += fixed[j]
                new[ci].append(blocks[j])
                j += 1
        for ci in self.active:
            self.candidates[ci].open = OpenNodes(new[ci])
        self._pending.clear()
        self._counts.clear()
        self.nodes_searched += total
        self.iterations += 1
        return total

    def costs(self, x: Point) -> NDArray[np.float64]:
        """``C_p`` (s) of the active candidates with the robot at ``x``."""
        v = self.s.max_speed
        return np.array(
            [
                dist(x, self.candidates[i].subgoal) / v + self.candidates[i].rest()
                for i in self.active
            ]
        )

    def improvements(self, optimistic: bool = False) -> NDArray[np.float64]:
        """``ΔC_p`` (s) of the active candidates (``ρ = 1`` with ``optimistic``)."""
        out = np.zeros(len(self.active))
        for j, i in enumerate(self.active):
            out[j] = self.candidates[i].open.improvement(optimistic)
        return out

    def _best(self, x: Point) -> int:
        return int(np.argmin(self.costs(x)))

    def prune(self, x: Point) -> int:
        """Drop candidates with ``C_p − ΔC_p > C_fp*``; returns how many were dropped."""
        if not self.estimator.prunes:
            return 0
        c = self.costs(x)
        best = int(np.argmin(c))
        new = c - self.improvements()
        keep = [i for j, i in enumerate(self.active) if j == best or not new[j] > c[best]]
        dropped = len(self.active) - len(keep)
        self.active = keep
        return dropped

    def open_nodes(self) -> int:
        """Number of open nodes of the active candidates."""
        return sum(len(self.candidates[i].open) for i in self.active)

    def min_next_nodes(self) -> int:
        """A lower bound of :meth:`next_nodes` that computes no outcome (spec §5).

        A one-step search of ``(z, B)`` counts ``2 + Σ_succ (1 + m)``, and a
        successor has at least ``m ≥ 2^|U(B)|`` merged outcomes (one per set of
        doors found passable, which never merge), so an open node not counted
        yet counts at least ``2 + (1 + 2^|U(B)|)·|succ(z, B)|``; a node already
        counted counts exactly. Nodes are taken as :meth:`next_nodes` takes them.
        Before any count (and without ``share_searches``) the bound is taken
        from the open nodes' columns, with no belief built.
        """
        if not self.share:
            return self._min_uncounted()
        total = 0
        for node in self._counted():
            n = self._counts.get((node.point, node.belief))
            if n is None:
                z = pts_point(self, node.point)
                per = 1 + (1 << len(undecided(node.belief)))
                n = 2 + per * self.searcher.successor_count(z, node.belief)
            total += n
        return total

    def _min_uncounted(self) -> int:
        """:meth:`min_next_nodes` without ``share_searches``, from the open nodes' columns."""
        total, parts = 0, []
        for ci in self.active:
            c = self.candidates[ci].open
            got = c.counted()
            if got is None:
                parts.append(c.points_and_masks())
            else:
                total += got
        if not parts:
            return total
        z = np.concatenate([zz for zz, _ in parts])
        mask = np.concatenate([m for _, m in parts])
        width = np.int64(1) << self.s.k  # a (point, mask) pair as one key
        keys, inverse = np.unique(z * width + mask, return_inverse=True)
        succ = self.searcher.successor_counts(keys // width, keys % width)
        per = np.array([1 + (1 << bin(m).count("1")) for m in (keys % width).tolist()], np.int64)
        n = 2 + per * succ
        return total + int(n[np.asarray(inverse).reshape(-1)].sum())

    def has_open(self) -> bool:
        """Whether any active candidate has open nodes."""
        return any(self.candidates[i].open for i in self.active)

    def fss(self) -> NDArray[np.float64]:
        """First subgoals of the active candidates, ``(n, 2)``, candidate order."""
        return np.array([self.candidates[i].subgoal for i in self.active], dtype=np.float64)

    def best_target(self, x: Point) -> Point:
        """First subgoal ``y*`` of ``fp*``."""
        return self.candidates[self.active[self._best(x)]].subgoal

    def best_cost(self, x: Point) -> float:
        """``C_fp*`` (s) with the robot at ``x``."""
        return float(np.min(self.costs(x)))

    def min_new_cost(self, x: Point) -> float:
        """``min_p C_p^new`` (s); ``exhaustive`` uses the optimistic ``ΔC``."""
        return float(np.min(self.costs(x) - self.improvements(not self.estimator.prunes)))

    # -- what the domain adapter needs --------------------------------------------------------
    def best_action(self, x: Point) -> Action:
        """The best plan's action: drive its route, or observe at its first subgoal."""
        c = self.candidates[self.active[self._best(x)]]
        if c.kind == "safe":
            return Action("route", c.subgoal, c.route)
        return Action("observe", c.subgoal)

    def best_outcomes(self, x: Point) -> list[Predicted]:
        """Predicted OR-node outcomes of the best plan's observation (empty for a route)."""
        c = self.candidates[self.active[self._best(x)]]
        if c.kind == "safe":
            return []
        if c.kind == "tour":
            z = self.searcher.points.index(c.subgoal)
            outs = self.searcher.observe(x, self.belief, z).outcomes
        else:
            assert c.option is not None
            outs = c.option.open_outcomes()
        return [Predicted(o.key, o.probability, o.belief) for o in outs if not o.decided]

    def interpret(
        self, at: Point, belief: JointBelief, measurements: list[float] | tuple[float, ...]
    ) -> tuple[tuple[int, ...], JointBelief, bool]:
        """A real observation at ``at`` (spec §9): its merged outcome's key, belief, decided.

        Args:
            at: where the robot observed (an observation point, cm).
            belief: the belief it observed under.
            measurements: one measurement ``M_k`` (cm) per door, ``k = 1…K``.

        Raises:
            ValueError: a measurement is not finite, or ``at`` is not an observation point.
        """
        return interpret_observation(self.s, self.searcher, at, belief, measurements)


def interpret_observation(
    s: DoorsScenario,
    searcher: Searcher,
    at: Point,
    belief: JointBelief,
    measurements: list[float] | tuple[float, ...],
) -> tuple[tuple[int, ...], JointBelief, bool]:
    """A real observation at ``at`` (spec §9): its merged outcome's key, belief, decided.

    :meth:`DoorsPlanner.interpret` without a planner (the domain adapter's use).

    Raises:
        ValueError: a measurement is not finite, or ``at`` is not an observation point.
    """
    if len(measurements) != s.k or not all(np.isfinite(measurements)):
        raise ValueError("need one finite measurement per door")
    z = searcher.points.index(at)
    if searcher.points.point(z) != (float(at[0]), float(at[1])):
        raise ValueError(f"{at} is not an observation point")
    codes, _ = interpret(s, at, belief, measurements)
    member = _member(s, searcher, z, belief, codes)
    for o in searcher.observe(at, belief, z).outcomes:
        if o.belief == member:
            return o.key, o.belief, o.decided
    raise AssertionError("every real observation lands in an outcome")  # pragma: no cover


def pts_point(p: DoorsPlanner, i: int) -> Point:
    """Observation point ``i`` of planner ``p``."""
    return p.searcher.points.point(i)


def _member(
    s: DoorsScenario, searcher: Searcher, z: int, b: JointBelief, codes: tuple[int, ...]
) -> JointBelief:
    """The normalised belief of the joint outcome with code tuple ``codes`` at ``z``."""
    new = list(b)
    for k, c in zip(undecided(b), codes, strict=True):
        if c == -2:
            new[k] = RULED_OUT
        elif c == -1:
            new[k] = PASSABLE
        else:
            tab = searcher.door_table(z, k, b[k])  # type: ignore[arg-type]
            row = int(np.flatnonzero(tab[0] == c)[0])
            new[k] = Belief(float(tab[2][row, 0]), float(tab[2][row, 1]))
    return normalise(s, searcher.points.point(z), tuple(new))


def _tour_rest(s: DoorsScenario, b: JointBelief, seq: tuple[int, ...]) -> float:
    """The tour candidate's ``rest_p`` (s): its cost from ``G_σ1`` onwards (spec §5)."""
    return tour_cost(s, s.doors[seq[0]].position, b, seq)
