"""The doors world's anytime planner (doors spec §5, model §5).

:class:`DoorsPlanner` plans from one root ``(x0, B)``: the initial FSS
computation makes one candidate per option of the root (*safe route now*,
*tour now*, *observe at y* per successor), each iteration expands every open
node of the active candidates by a one-step search (:mod:`pacs.doors.search`),
and pruning drops candidates that cannot beat the best plan. It has the methods
of the scheduler's ``AnytimePlanner`` protocol.

A candidate's cost with the robot at ``x`` is ``C_p = |x y_p|/v + rest_p`` (s),
``rest_p`` kept additively: the fixed part of every expanded node plus
``Σ_open P(n)·T(n)``. The candidates and what the planner answers the domain
adapter are in :mod:`pacs.doors.plans`, the root's pre-FSS and pruned search in
:mod:`pacs.doors.root`, a real observation's interpretation in
:mod:`pacs.doors.interpretation`.
"""

from __future__ import annotations

import functools
import gc
import logging
import time
from collections.abc import Callable, Iterator, Sequence
from typing import TypeVar

import numpy as np
from numpy.typing import NDArray

from pacs.core.budget import check_step
from pacs.core.config import MAX_WORKERS
from pacs.core.estimators import Estimator
from pacs.core.geometry import Point, Segment, dist
from pacs.core.overlap import PreFss
from pacs.doors.interpretation import interpret_observation
from pacs.doors.model import JointBelief, normalise, undecided
from pacs.doors.opens import OpenBlock, OpenNode, OpenNodes, count_all, expand
from pacs.doors.plans import Action, Candidate, Predicted
from pacs.doors.root import pre_fss, root_pruned, safe_leg, tour_rest
from pacs.doors.scenario import DoorsScenario
from pacs.doors.search import ObserveOption, Searcher, SearchResult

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
            r = root_pruned(self.s, self.searcher, self.x0, self.belief, near, self.workers)
        self.searcher.rate.add(r.nodes, time.perf_counter() - t0)
        return r

    def pre_fss(self) -> PreFss:
        """Before :meth:`generate`: a superset of its candidates' first subgoals (spec §6.1).

        :func:`pacs.doors.root.pre_fss` of the root, pruned as this planner's
        estimator prunes.
        """
        return pre_fss(self.s, self.searcher, self.x0, self.belief, self.estimator.prunes)

    @_gc_paused
    def generate(self, near: Segment | None = None) -> int:
        """Initial FSS computation: one candidate per root option; returns nodes searched.

        Args:
            near: where the robot may be when the candidates are pruned next, a
                segment from the root (default: the root). With ``prune_by_bound``
                and a pruning estimator, the options that cannot survive that
                pruning anywhere in it are not costed and make no candidate (spec §12).

        Raises:
            ValueError: ``near`` does not start at the root (one line).
        """
        if near is not None and (float(near.start[0]), float(near.start[1])) != self.x0:
            raise ValueError(f"generate(near): the segment starts at {near.start}, not the root")
        r = self._root_search(near)
        n = r.nodes
        s, pts = self.s, self.searcher.points
        sub, length = safe_leg(s, r.safe[1])
        route = r.safe[1]
        self.candidates = [Candidate("safe", sub, s.leg(length), route=route)]
        _, seq = r.tour
        g1 = s.doors[seq[0]].position
        rest = tour_rest(s, self.belief, seq)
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

    @property
    def counts_exactly(self) -> bool:
        """Whether :meth:`next_nodes` is exact: not under bound pruning (spec §12: a bound)."""
        return not self.searcher.prune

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
        leg = self.s.leg
        return np.array(
            [
                leg(dist(x, self.candidates[i].subgoal)) + self.candidates[i].rest()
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


def pts_point(p: DoorsPlanner, i: int) -> Point:
    """Observation point ``i`` of planner ``p``."""
    return p.searcher.points.point(i)
