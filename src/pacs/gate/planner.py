"""Anytime iterative refinement of an AND-OR observation plan (model §4–5).

The planner for one planning problem — a root position ``x0`` and an
undecided belief ``I`` — keeps one *candidate* per option at ``x0`` (*detour
now*, or *observe at y* for each successor ``y``). Each candidate is an AND-OR
tree whose unexpanded undecided nodes (*open nodes*) carry the tentative plan
"go to G, observe, then gate or detour". One iteration expands every open node
of the active candidates by a one-step search (:mod:`pacs.gate.search`);
pruning drops the candidates whose estimated cost after the next iteration
exceeds the best cost.

Costs are expected times to the destination (s); positions are in cm.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pacs.core.estimators import Estimator
from pacs.core.geometry import Point, Segment
from pacs.core.overlap import PreFss
from pacs.core.resources import ResourceLimitError, format_bytes, memory_limit
from pacs.gate.features import NodeFeatures, make_estimator
from pacs.gate.lattice import Layout
from pacs.gate.scenario import NODE_BYTES
from pacs.gate.search import DETOUR, OPEN, Options, SearchResult, SearchSpace
from pacs.sensing import Belief

log = logging.getLogger(__name__)


@dataclass(frozen=True, slots=True)
class Candidate:
    """A view of one candidate plan for reporting.

    Attributes:
        index: position in the planner's candidate order.
        subgoal: first subgoal ``y_p`` (cm); ``E`` for *detour now*.
        detour: whether this is the *detour now* candidate.
        cost: ``C_p`` from the robot position asked for (s).
        new_cost: ``C_p^new = C_p − ΔC_p`` (s).
        open_nodes: number of open nodes.
    """

    index: int
    subgoal: Point
    detour: bool
    cost: float
    new_cost: float
    open_nodes: int


@dataclass
class _Nodes:
    """Growable table of AND-OR tree nodes (OR nodes below a candidate's root)."""

    pt: NDArray[np.intp] = field(default_factory=lambda: np.zeros(0, dtype=np.intp))
    a: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    b: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    prob: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    tent: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    cand: NDArray[np.intp] = field(default_factory=lambda: np.zeros(0, dtype=np.intp))
    bin: NDArray[np.intp] = field(default_factory=lambda: np.zeros(0, dtype=np.intp))
    choice: NDArray[np.intp] = field(default_factory=lambda: np.zeros(0, dtype=np.intp))
    pimp: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    ppass: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    kid0: NDArray[np.intp] = field(default_factory=lambda: np.zeros(0, dtype=np.intp))
    nkid: NDArray[np.intp] = field(default_factory=lambda: np.zeros(0, dtype=np.intp))
    gain: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))

    def __len__(self) -> int:
        return len(self.pt)

    def append(self, **cols: NDArray[Any]) -> NDArray[np.intp]:
        n = len(next(iter(cols.values())))
        first = len(self)
        defaults: dict[str, Any] = {
            "choice": OPEN, "pimp": 0.0, "ppass": 0.0, "kid0": 0, "nkid": 0, "gain": 0.0,
        }  # fmt: skip
        for name in (
            "pt", "a", "b", "prob", "tent", "cand", "bin", "choice", "pimp", "ppass", "kid0",
            "nkid", "gain",
        ):  # fmt: skip
            old = getattr(self, name)
            new = cols.get(name)
            if new is None:
                new = np.full(n, defaults[name], dtype=old.dtype)
            setattr(self, name, np.concatenate([old, np.asarray(new, dtype=old.dtype)]))
        return np.arange(first, first + n, dtype=np.intp)


class Planner:
    """Anytime planner for one problem: root position ``x0``, belief ``I`` (model §5).

    Typical use (the scheduler drives the same calls)::

        planner = Planner(space, x0, belief, estimator)
        planner.generate()          # initial FSS computation
        planner.prune(x)            # x: robot position
        while planner.has_open():
            planner.iterate()
            planner.prune(x)

    Args:
        space: precomputed search space of the scenario.
        root: root position ``x0`` (cm).
        belief: undecided belief at the root.
        estimator: plan-improvement estimator; default from the scenario.
        share_searches: reuse one-step searches of equal (point, belief) nodes.
    """

    def __init__(
        self,
        space: SearchSpace,
        root: Point,
        belief: Belief,
        estimator: Estimator | None = None,
        share_searches: bool = False,
    ) -> None:
        s = space.scenario
        self.space = space
        self.root = (float(root[0]), float(root[1]))
        self.belief = belief
        self.estimator = estimator or make_estimator(s.planner.improvement)
        self.share = share_searches
        self.nodes = _Nodes()
        self.iterations = 0
        self.nodes_searched = 0
        self.generated = False
        self._table: dict[tuple[int, float, float], tuple[SearchResult, int]] = {}
        self._root: Options | None = None
        self._rest_cache: NDArray[np.float64] | None = None
        self._delta: NDArray[np.float64] | None = None
        self._costs_at: tuple[Point, NDArray[np.float64]] | None = None
        self._pending: tuple[NDArray[np.intp], SearchResult, NDArray[np.int64]] | None = None
        # Candidates (filled by generate()).
        self.c_sub = np.zeros(0, dtype=np.intp)  # subgoal point index (E for detour)
        self.c_xy = np.zeros((0, 2))
        self.c_detour = np.zeros(0, dtype=bool)
        self.c_fixed = np.zeros(0)  # rest of the tree that is not open-node T (s)
        self.c_active = np.zeros(0, dtype=bool)
        self.c_pimp = np.zeros(0)
        self.c_ppass = np.zeros(0)
        self.c_kid0 = np.zeros(0, dtype=np.intp)
        self.c_nkid = np.zeros(0, dtype=np.intp)

    # -- state --------------------------------------------------------------
    @property
    def n_candidates(self) -> int:
        return int(self.c_active.sum())

    def _open(self) -> NDArray[np.intp]:
        """Open node ids of the active candidates."""
        n = self.nodes
        if len(n) == 0:
            return np.zeros(0, dtype=np.intp)
        return np.flatnonzero((n.choice == OPEN) & self.c_active[n.cand])

    def open_nodes(self) -> int:
        """Number of open nodes of the active candidates."""
        return len(self._open())

    def min_next_nodes(self) -> int:
        """Open nodes (each search counts at least one); 0 when searches are shared."""
        return 0 if self.share else self.open_nodes()

    def has_open(self) -> bool:
        """Whether any active candidate still has open nodes."""
        return self.open_nodes() > 0

    def _rest(self) -> NDArray[np.float64]:
        """Per candidate: cost beyond the first leg, ``C_p − |x y_p|/v`` (s)."""
        if self._rest_cache is None:
            n = self.nodes
            rest = self.c_fixed.copy()
            if len(n):
                is_open = n.choice == OPEN
                rest += np.bincount(
                    n.cand[is_open], weights=(n.prob * n.tent)[is_open], minlength=len(rest)
                )
            self._rest_cache = rest
        return self._rest_cache

    def _changed(self) -> None:
        """Forget cached costs after the trees changed."""
        self._rest_cache = None
        self._delta = None
        self._costs_at = None

    def costs(self, x: Point) -> NDArray[np.float64]:
        """``C_p = |x y_p|/v + rest_p`` for every candidate (s), robot at ``x``."""
        key = (float(x[0]), float(x[1]))
        if self._costs_at is None or self._costs_at[0] != key:
            leg = self.space.leg.many(np.hypot(self.c_xy[:, 0] - x[0], self.c_xy[:, 1] - x[1]))
            self._costs_at = (key, leg + self._rest())
        return self._costs_at[1]

    def improvements(self) -> NDArray[np.float64]:
        """Estimated improvement ``ΔC_p`` of every candidate's next iteration (s).

        ``ΔC_p = Σ_open P(n)·ρ(n)·(T(n) − LB(n))``; each open node's term is
        fixed when the node is created.
        """
        if self._delta is None:
            n = self.nodes
            delta = np.zeros(len(self.c_active))
            if len(n):
                is_open = n.choice == OPEN
                delta += np.bincount(n.cand[is_open], weights=n.gain[is_open], minlength=len(delta))
            self._delta = delta
        return self._delta

    def _gains(
        self, pt: NDArray[np.intp], a: NDArray[np.float64], b: NDArray[np.float64],
        prob: NDArray[np.float64],
    ) -> NDArray[np.float64]:  # fmt: skip
        """``P(n)·ρ(n)·(T(n) − LB(n))`` of new open nodes."""
        sp = self.space
        if len(pt) == 0:
            return np.zeros(0)
        pp = (b - sp.w_r) / (b - a)
        gap = sp.t_obs + (1.0 - pp) * sp.gap_slope[pt]
        feats = NodeFeatures(
            width=(b - a) / sp.scenario.gate_width.prior_range,
            p_pass=pp,
            error_ratio=sp.error[pt] / (b - a),
            gate_distance=sp.d_gate[pt] / sp.start_to_gate,
        )
        return np.asarray(prob * self.estimator.ratio(feats) * gap)

    def best_index(self, x: Point) -> int:
        """Index of ``fp* = argmin C_p`` among active candidates (first on ties)."""
        c = np.where(self.c_active, self.costs(x), np.inf)
        return int(np.argmin(c))

    def best_cost(self, x: Point) -> float:
        """``C_fp*`` (s), robot at ``x``."""
        return float(self.costs(x)[self.best_index(x)])

    def best_subgoal(self, x: Point) -> Point | None:
        """First subgoal of ``fp*``; ``None`` for *detour now*."""
        i = self.best_index(x)
        return None if self.c_detour[i] else self.space.point(int(self.c_sub[i]))

    def best_target(self, x: Point) -> Point:
        """First subgoal ``y*`` of ``fp*`` (``E`` for *detour now*)."""
        i = self.best_index(x)
        return (float(self.c_xy[i, 0]), float(self.c_xy[i, 1]))

    def best_is_detour(self, x: Point) -> bool:
        """Whether ``fp*`` is *detour now*."""
        return bool(self.c_detour[self.best_index(x)])

    def best_outcomes(self, x: Point) -> list[tuple[int, float, Belief]]:
        """Predicted undecided outcomes of ``fp*``'s observation: (bin, ``P_j``, ``I_j``)."""
        i = self.best_index(x)
        n = self.nodes
        ids = range(int(self.c_kid0[i]), int(self.c_kid0[i] + self.c_nkid[i]))
        return [
            (int(n.bin[k]), float(n.prob[k]), Belief(float(n.a[k]), float(n.b[k]))) for k in ids
        ]

    def new_costs(self, x: Point) -> NDArray[np.float64]:
        """``C_p^new`` of the active candidates (s), in candidate order."""
        c = self.costs(x) - self.improvements()
        return np.asarray(c[self.c_active])

    def min_new_cost(self, x: Point) -> float:
        """``C_p*^new = min_p C_p^new`` over active candidates (s)."""
        return float(np.min(self.new_costs(x)))

    def fss(self) -> NDArray[np.float64]:
        """First subgoals of the active candidates, ``(n, 2)`` (cm)."""
        return np.asarray(self.c_xy[self.c_active])

    def candidates(self, x: Point) -> list[Candidate]:
        """Views of the active candidates, robot at ``x``."""
        c = self.costs(x)
        cn = c - self.improvements()
        n = self.nodes
        opened = np.zeros(len(c), dtype=np.int64)
        if len(n):
            is_open = n.choice == OPEN
            opened = np.bincount(n.cand[is_open], minlength=len(c))
        return [
            Candidate(
                index=i,
                subgoal=(float(self.c_xy[i, 0]), float(self.c_xy[i, 1])),
                detour=bool(self.c_detour[i]),
                cost=float(c[i]),
                new_cost=float(cn[i]),
                open_nodes=int(opened[i]),
            )
            for i in np.flatnonzero(self.c_active).tolist()
        ]

    # -- planning steps --------------------------------------------------------
    def generate(self, near: Segment | None = None) -> int:
        """Initial FSS computation: one candidate per option at the root.

        Returns:
            Nodes searched: 1 for *detour now* plus ``1 + outcomes`` per successor.
        """
        if self.generated:
            raise RuntimeError("candidates already generated")
        sp = self.space
        lay = sp.layout(self.root)
        o = self._root_options()
        k = len(o.pair_z)
        e_idx = sp.entrance_index
        self.c_sub = np.concatenate([[e_idx], o.pair_z]).astype(np.intp)
        self.c_xy = sp.points[self.c_sub]
        self.c_detour = np.zeros(k + 1, dtype=bool)
        self.c_detour[0] = True
        # C_p - |x y_p|/v: L/v for detour now; t_obs + terminal outcomes otherwise.
        legs = o.pair_fixed - (lay.pair_leg - sp.t_obs)
        self.c_fixed = np.concatenate([[sp.leg(sp.scenario.detour_length)], legs])
        self.c_active = np.ones(k + 1, dtype=bool)
        self.c_pimp = np.concatenate([[0.0], o.pair_pimp])
        self.c_ppass = np.concatenate([[0.0], o.pair_ppass])
        nk = np.diff(o.pair_kid_ptr)
        cand = np.repeat(np.arange(1, k + 1), nk)
        base = len(self.nodes)
        kid_pt = o.pair_z[cand - 1]
        self.nodes.append(
            pt=kid_pt,
            a=o.kid_a,
            b=o.kid_b,
            prob=o.kid_p,
            tent=o.kid_t,
            cand=cand,
            bin=o.kid_bin,
            gain=self._gains(kid_pt, o.kid_a, o.kid_b, o.kid_p),
        )
        self._changed()
        self.c_kid0 = np.concatenate([[0], base + o.pair_kid_ptr[:-1]]).astype(np.intp)
        self.c_nkid = np.concatenate([[0], nk]).astype(np.intp)
        self.generated = True
        count = 1 + int(o.pair_count.sum())
        self.nodes_searched += count
        log.debug("generated %d candidates, %d nodes", k + 1, count)
        return count

    def pre_fss(self) -> PreFss:
        """Before :meth:`generate`: every candidate's first subgoal and a lower bound (model §6.1).

        *Detour now* (``E``, its exact cost) and *observe at z* for every
        successor ``z`` of the root, bounded by ``|x z|/v + t_obs + min(gate(z),
        detour(z))``. There is one terminal candidate, so none is left out.
        """
        sp, s, x = self.space, self.space.scenario, self.root
        lay = sp.layout(x)
        e = sp.points[sp.entrance_index]
        zs = sp.points[lay.pair_z]
        leg = sp.leg
        # T(|x z|) + t_obs is the layout's leg; gate(z) and detour(z) are the space's tables
        observe = lay.pair_leg + np.minimum(sp.gate_cost[lay.pair_z], sp.detour_cost[lay.pair_z])
        detour_now = leg(math.dist(x, (float(e[0]), float(e[1])))) + leg(s.detour_length)
        return PreFss(np.vstack([e[None, :], zs]), np.concatenate([[detour_now], observe]))

    def _root_options(self) -> Options:
        if self._root is None:
            lay = self.space.layout(self.root)
            self._root = self.space.options(
                [lay], np.array([self.belief.a]), np.array([self.belief.b])
            )
        return self._root

    def initial_nodes(self) -> int:
        """Nodes the initial FSS computation searches (without generating)."""
        return 1 + int(self._root_options().pair_count.sum())

    def _plan_next(self) -> tuple[NDArray[np.intp], SearchResult, NDArray[np.int64]]:
        """Searches the next iteration will make: (open ids, results, counted nodes)."""
        ids = self._open()
        if self._pending is not None and np.array_equal(self._pending[0], ids):
            return self._pending
        sp = self.space
        n = self.nodes
        pts = n.pt[ids]
        if not self.share:
            lays = [sp.layout(sp.point(i)) for i in pts.tolist()]
            self._check_growth(lays)
            res = sp.search(lays, n.a[ids], n.b[ids])
            out = (ids, res, res.count)
        else:
            out = self._plan_shared(ids)
        self._pending = out
        return out

    def _plan_shared(
        self, ids: NDArray[np.intp]
    ) -> tuple[NDArray[np.intp], SearchResult, NDArray[np.int64]]:
        """Like :meth:`_plan_next` with the transposition table: reused rows count 0."""
        sp = self.space
        n = self.nodes
        keys = list(zip(n.pt[ids].tolist(), n.a[ids].tolist(), n.b[ids].tolist(), strict=True))
        fresh: dict[tuple[int, float, float], int] = {}
        for key in keys:
            if key not in self._table and key not in fresh:
                fresh[key] = len(fresh)
        fk = list(fresh)
        lays = [sp.layout(sp.point(k[0])) for k in fk]
        self._check_growth([sp.layout(sp.point(k[0])) for k in keys])
        res_new = sp.search(lays, np.array([k[1] for k in fk]), np.array([k[2] for k in fk]))
        for key, row in fresh.items():
            self._table[key] = (res_new, row)
        # Gather a result per node id from the table.
        rows = [self._table[k] for k in keys]
        counted = np.zeros(len(ids), dtype=np.int64)
        seen: set[tuple[int, float, float]] = set()
        for i, key in enumerate(keys):
            if key in fresh and key not in seen:
                counted[i] = res_new.count[fresh[key]]
                seen.add(key)
        res = _gather(rows)
        return ids, res, counted

    def _check_growth(self, layouts: list[Layout]) -> None:
        """Refuse an iteration whose tree could outgrow the memory limit, before searching.

        Each expanded node gains at most its layout's ``max_bins`` children.

        Raises:
            ResourceLimitError: naming the size and the limit.
        """
        kids = sum(lay.max_bins for lay in layouts)
        need = (len(self.nodes) + kids) * NODE_BYTES
        limit = memory_limit()
        if need > limit:
            raise ResourceLimitError(
                f"planning iteration {self.iterations + 1} may grow the plan tree to "
                f"{len(self.nodes) + kids} nodes (about {format_bytes(need)}), more than the "
                f"memory limit {format_bytes(limit)}; use a coarser [planner] granularity or "
                f"grid_spacing, or raise the limit with --memory-limit"
            )

    def next_nodes(self) -> int:
        """Nodes the next iteration will search (exact, before searching)."""
        if not self.has_open():
            return 0
        return int(self._plan_next()[2].sum())

    def iterate(self) -> int:
        """One iteration: expand every open node of the active candidates.

        Returns:
            Nodes searched by this iteration.
        """
        if not self.generated:
            raise RuntimeError("generate() first")
        ids, res, counted = self._plan_next()
        self._pending = None
        if len(ids) == 0:
            return 0
        n = self.nodes
        nk = np.diff(res.child_ptr)
        parent = np.repeat(ids, nk)
        first = len(n)
        kid_pt = np.repeat(np.where(res.choice >= 0, res.choice, 0), nk)
        kid_prob = n.prob[parent] * res.child_p
        n.append(
            pt=kid_pt,
            a=res.child_a,
            b=res.child_b,
            prob=kid_prob,
            tent=res.child_t,
            cand=n.cand[parent],
            bin=res.child_bin,
            gain=self._gains(kid_pt, res.child_a, res.child_b, kid_prob),
        )
        self._changed()
        n.choice[ids] = res.choice
        n.pimp[ids] = res.p_impassable
        n.ppass[ids] = res.p_pass
        n.nkid[ids] = nk
        n.kid0[ids] = first + res.child_ptr[:-1]
        self.c_fixed += np.bincount(
            n.cand[ids], weights=n.prob[ids] * res.fixed, minlength=len(self.c_fixed)
        )
        count = int(counted.sum())
        self.nodes_searched += count
        self.iterations += 1
        log.debug("iteration %d: %d nodes expanded, %d searched", self.iterations, len(ids), count)
        return count

    def prune(self, x: Point) -> int:
        """Remove candidates with ``C_p^new > C_fp*`` (robot at ``x``); never ``fp*``.

        Returns:
            Number of candidates removed.
        """
        if not self.estimator.prunes:
            return 0
        c = self.costs(x)
        best = self.best_index(x)
        c_best = c[best]
        cn = c - self.improvements()
        drop = self.c_active & (cn > c_best)
        drop[best] = False
        self.c_active &= ~drop
        return int(drop.sum())

    # -- reporting ----------------------------------------------------------
    def tree(self, x: Point, index: int | None = None) -> dict[str, Any]:
        """The plan of candidate ``index`` (default ``fp*``) as nested data."""
        i = self.best_index(x) if index is None else index
        sp = self.space
        cost = float(self.costs(x)[i])
        if self.c_detour[i]:
            return {"action": "detour", "cost": cost}
        kids = range(int(self.c_kid0[i]), int(self.c_kid0[i] + self.c_nkid[i]))
        return {
            "action": "observe",
            "at": list(sp.point(int(self.c_sub[i]))),
            "cost": cost,
            "p_pass": float(self.c_ppass[i]),
            "p_impassable": float(self.c_pimp[i]),
            "undecided": [self._subtree(k) for k in kids],
        }

    def _subtree(self, k: int) -> dict[str, Any]:
        n = self.nodes
        sp = self.space
        out: dict[str, Any] = {
            "bin": int(n.bin[k]),
            "p": float(n.prob[k]),
            "belief": [float(n.a[k]), float(n.b[k])],
        }
        ch = int(n.choice[k])
        if ch == OPEN:
            out["plan"] = {"action": "tentative", "cost": float(n.tent[k])}
        elif ch == DETOUR:
            out["plan"] = {"action": "detour"}
        else:
            kids = range(int(n.kid0[k]), int(n.kid0[k] + n.nkid[k]))
            out["plan"] = {
                "action": "observe",
                "at": list(sp.point(ch)),
                "p_pass": float(n.ppass[k]),
                "p_impassable": float(n.pimp[k]),
                "undecided": [self._subtree(j) for j in kids],
            }
        return out


def _gather(rows: list[tuple[SearchResult, int]]) -> SearchResult:
    """Assemble a :class:`SearchResult` from rows of several results."""
    m = len(rows)
    count = np.empty(m, dtype=np.int64)
    choice = np.empty(m, dtype=np.intp)
    cost = np.empty(m)
    fixed = np.empty(m)
    pimp = np.empty(m)
    ppass = np.empty(m)
    ptr = np.zeros(m + 1, dtype=np.intp)
    parts: list[slice] = []
    srcs: list[SearchResult] = []
    for i, (r, j) in enumerate(rows):
        count[i] = r.count[j]
        choice[i] = r.choice[j]
        cost[i] = r.cost[j]
        fixed[i] = r.fixed[j]
        pimp[i] = r.p_impassable[j]
        ppass[i] = r.p_pass[j]
        sl = slice(int(r.child_ptr[j]), int(r.child_ptr[j + 1]))
        ptr[i + 1] = ptr[i] + (sl.stop - sl.start)
        parts.append(sl)
        srcs.append(r)

    def col(name: str) -> NDArray[Any]:
        arrs = [getattr(r, name)[sl] for r, sl in zip(srcs, parts, strict=True)]
        return np.concatenate(arrs) if arrs else np.zeros(0)

    return SearchResult(
        count, choice, cost, fixed, pimp, ppass, ptr,
        col("child_p"), col("child_a"), col("child_b"), col("child_t"),
        col("child_bin").astype(np.intp),
    )  # fmt: skip
