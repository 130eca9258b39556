"""The one-step search of an OR node of the doors world (doors spec §4–5).

:class:`Searcher` evaluates every option of an open node ``(z, B)`` — *safe
route now*, *tour now*, *observe at z'* for each successor — with their costs
(s), commits to the cheapest (option order, switching only when cheaper by more
than 1e-9 s) and counts the nodes searched: 2 plus, per successor, 1 + its
merged outcomes.

The joint outcomes of a successor are the product of per-door outcomes, merged
by normalised belief. Both the per-door outcomes (per point, door and interval,
in one store of arrays) and the successor layouts (per point and undecided-door
mask, with the distances to the successors) are computed once and kept. Every
successor of a node is merged and costed in one compiled call
(:mod:`pacs.doors.batch`), or, with ``backend="numpy"``, one NumPy pass per
successor (the reference); both give identical results (tested). Python
objects (:class:`ObserveOption`, :class:`Outcome`) are built only on demand,
for the options a caller keeps.
"""

from __future__ import annotations

import logging
import math
import threading
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from pacs.core.budget import SearchRate
from pacs.core.cancel import checkpoint
from pacs.core.config import MAX_WORKERS
from pacs.core.geometry import Point, dist
from pacs.doors import kernels
from pacs.doors.batch import (
    Batch,
    Tables,
    best_tour_numba,
    count_batch,
    search_batch_numba,
    search_batch_numpy,
)
from pacs.doors.bounds import commit_needed, lower_bounds, option_betas, probe
from pacs.doors.model import (
    PASSABLE,
    RULED_OUT,
    Entry,
    JointBelief,
    Points,
    best_tour,
    make_points,
    p_pass,
    safe_route,
    undecided,
)
from pacs.doors.scenario import TIME_TOL, DoorsScenario
from pacs.doors.tables import count_nodes, door_rows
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
        return self._build(False)

    def open_outcomes(self) -> tuple[Outcome, ...]:
        """The undecided merged outcomes only, in order (built on each call)."""
        return self._build(True)

    def open_rows(self) -> NDArray[np.intp]:
        """Indices of the undecided merged outcomes, in order."""
        return np.flatnonzero(~self.merged.decided)

    def beliefs(self, rows: NDArray[np.intp]) -> list[JointBelief]:
        """The normalised beliefs ``B'`` of the merged outcomes ``rows``, in order.

        Built door by door: one entry object per distinct entry of a door (its
        state and, for an interval, its bin code, which fixes ``(a, b)``), shared
        by the outcomes that have it; the tuples are zipped from the columns.
        """
        m, b = self.merged, self.belief
        n = len(rows)
        cols: list[list[Entry]] = [[e] * n for e in b]
        for i, k in enumerate(undecided(b)):
            # A door's entry is fixed by its state and, for an interval, its bin code.
            state = m.state[rows, i]
            sig = np.where(state == kernels.S_BIN, m.combo[rows, i], state - 2)
            uniq, first, inverse = np.unique(sig, return_index=True, return_inverse=True)
            lo, hi = m.a[rows, i][first].tolist(), m.b[rows, i][first].tolist()
            objs: list[Entry] = [
                RULED_OUT if c == -2 else PASSABLE if c == -1 else Belief(lo[j], hi[j])
                for j, c in enumerate(uniq.tolist())
            ]
            cols[k] = [objs[j] for j in inverse.tolist()]
        return list(zip(*cols, strict=True))

    def _build(self, only_open: bool) -> tuple[Outcome, ...]:
        m = self.merged
        rows = self.open_rows() if only_open else np.arange(len(m.prob))
        if not len(rows):
            return ()
        return tuple(
            map(
                Outcome,
                map(tuple, m.combo[rows].tolist()),
                m.prob[rows].tolist(),
                self.beliefs(rows),
                m.decided[rows].tolist(),
                m.cost[rows].tolist(),
                m.lower[rows].tolist(),
            )
        )


@dataclass(frozen=True, slots=True)
class SearchResult:
    """Every option of one OR node and the committed choice.

    Attributes:
        safe: ``S(z, B)`` (s) and its route (−1 fallback, else a door index).
        tour: ``T_tour(z, B)`` (s) and the best tour (door indices).
        batch: the *observe at* options as arrays, successors in lexicographic order.
        belief: ``B``.
        choice: option index: 0 safe, 1 tour, ``2 + i`` observe option ``i``.
        cost: the chosen option's cost (s).
        nodes: nodes searched, ``2 + Σ_z' (1 + merged outcomes)``.
    """

    safe: tuple[float, int]
    tour: tuple[float, tuple[int, ...]]
    batch: Batch
    belief: JointBelief
    choice: int
    cost: float
    nodes: int

    def option(self, i: int) -> ObserveOption:
        """The *observe at* option ``i`` (built on each call)."""
        bt = self.batch
        return ObserveOption(int(bt.points[i]), float(bt.cost[i]), bt.merged(i), self.belief)

    @property
    def observe(self) -> tuple[ObserveOption, ...]:
        """Every *observe at* option (built on each call)."""
        return tuple(self.option(i) for i in range(len(self.batch.points)))

    def costs(self) -> NDArray[np.float64]:
        """Every option's cost (s), in option order."""
        return np.concatenate([[self.safe[0], self.tour[0]], self.batch.cost])


@dataclass(frozen=True, slots=True)
class _Job:
    """One search prepared for the kernels (see :meth:`Searcher.search_many`)."""

    x: Point
    b: JointBelief
    safe: tuple[float, int]
    arrays: tuple[NDArray[np.int64], ...]
    dx: NDArray[np.float64]
    tab: Tables
    tour_args: tuple[NDArray[np.float64], NDArray[np.float64]] | None


#: Rows of the outcome store, and tables, allocated at first (both grow by doubling).
_ROWS0, _TABLES0 = 4096, 16


class Searcher:
    """One-step searches for one scenario (tables shared by every planner of it).

    The per-door outcome tables of every (door, belief) are kept per point in one
    store of arrays, filled on first use; a search prepares its successors'
    tables under a lock and runs the kernel outside it, so threads may search
    concurrently (the compiled kernel releases the GIL).

    Args:
        scenario: the doors scenario.
        backend: ``"numba"`` (default when available) or ``"numpy"``.
    """

    def __init__(
        self, scenario: DoorsScenario, backend: Backend | None = None, prune_by_bound: bool = False
    ) -> None:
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
        gs = [d.position for d in scenario.doors]
        dzg = np.zeros((n, k_doors))
        for i in range(n):
            p = self.points.point(i)
            for k in range(k_doors):
                self.errors[i, k] = 0.0 if self.points.door[i] == k else scenario.error(k, p)
                self.door_times[i, k] = scenario.door_time(k, p)
                dzg[i, k] = dist(p, gs[k])
        self.fallback_times = np.array(
            [scenario.fallback_time(self.points.point(i)) for i in range(len(xy))]
        )
        s = scenario
        self._dzg = dzg
        self._dgg = np.array([[dist(g, h) for h in gs] for g in gs]).reshape(k_doors, k_doors)
        self._dt_g = np.array([[s.door_time(k, g) for k in range(s.k)] for g in gs]).reshape(
            k_doors, k_doors
        )
        self._fb_g = np.array([s.fallback_time(g) for g in gs])
        self._length = np.array([d.route_length for d in s.doors])
        self._layouts: dict[tuple[Point, int], tuple[NDArray[np.int64], NDArray[np.float64]]] = {}
        self._tours: dict[int, NDArray[np.int64]] = {}
        self._feature_errors: NDArray[np.float64] | None = None
        # the outcome store: table ids per (door, a, b); per table and point, first row and rows
        self._table_ids: dict[tuple[int, float, float], int] = {}
        self._off = np.full((_TABLES0, n), -1, dtype=np.int64)
        self._cnt = np.zeros((_TABLES0, n), dtype=np.int64)
        self._codes = np.zeros(_ROWS0, dtype=np.int64)
        self._probs = np.zeros(_ROWS0)
        self._ab = np.zeros((_ROWS0, 2))
        self._rows = 0
        self._lock = threading.Lock()
        #: Whether one-step searches cost only what can change their choice (spec §12).
        self.prune = prune_by_bound
        #: The search rate measured by the planners that share these tables.
        self.rate = SearchRate()

        self._pool: ThreadPoolExecutor | None = None
        self._pool_size = 0

    def __getstate__(self) -> dict[str, object]:
        state = dict(self.__dict__)
        del state["_lock"], state["_pool"]
        return state

    def __setstate__(self, state: dict[str, object]) -> None:
        self.__dict__.update(state)
        self._lock = threading.Lock()
        self._pool, self._pool_size = None, 0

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
        return self._layout(x, sum(1 << k for k in undecided(b)))[0]

    def _layout(self, x: Point, mask: int) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
        """Successors of ``x`` for the U-mask and their distances ``|x z'|`` (cm), cached."""
        key = (x, mask)
        got = self._layouts.get(key)
        if got is None:
            limit = self.s.reobserve_ratio * self.error_sum(x, mask) + 1e-12
            door = self.points.door
            sums = np.zeros(len(door))
            for k in range(self.s.k):
                if mask >> k & 1:
                    sums = sums + self.errors[:, k]
            in_u = (door >= 0) & ((mask >> np.maximum(door, 0)) & 1 == 1)
            ok = np.where(door >= 0, in_u, sums <= limit)
            xy = self.points.xy
            ok &= ~((xy[:, 0] == x[0]) & (xy[:, 1] == x[1]))
            succ = np.flatnonzero(ok).astype(np.int64)
            x0, y0 = x
            # dist(x, z'), one at a time (math.hypot, as everywhere else)
            far = [math.hypot(a - x0, b - y0) for a, b in xy[succ].tolist()]
            dx = np.array(far, dtype=np.float64)
            got = (succ, dx)
            self._layouts[key] = got
        return got

    def count(self, x: Point, b: JointBelief) -> int:
        """Nodes :meth:`search` of ``(x, B)`` counts, computed without costing an outcome.

        Fills the successors' per-door outcome tables (kept, as a search would)
        and counts the merged outcomes (:func:`pacs.doors.batch.count_batch`).
        """
        with self._lock:
            (succ, u, status, _, off, cnt), _, tab = self._prepare(x, b)
        return count_batch(succ, u, status, off, cnt, tab)

    def successor_count(self, x: Point, b: JointBelief) -> int:
        """Number of successors of the OR node ``(x, B)`` (no outcome is computed)."""
        mask = sum(1 << k for k in undecided(b))
        with self._lock:
            return len(self._layout(x, mask)[0])

    def count_nodes(
        self,
        z: int,
        status: NDArray[np.int64],
        a: NDArray[np.float64],
        b: NDArray[np.float64],
    ) -> NDArray[np.int64]:
        """:meth:`count` of many nodes at point ``z``, given by their beliefs' columns.

        Node ``g``'s belief has, for door ``k``, ``status[g, k]`` (0 undecided,
        1 passable, 2 ruled out) and, undecided, the interval ``[a[g, k], b[g, k]]``.
        The tables are filled as the counts need them; equal intervals share a table.
        """
        n, nk = status.shape
        open_ = status == 0
        tid = np.full((n, nk), -1, dtype=np.int64)
        masks = open_.astype(np.int64) @ (np.int64(1) << np.arange(nk, dtype=np.int64))
        groups, group = np.unique(masks, return_inverse=True)
        group = np.asarray(group, dtype=np.int64).reshape(-1)
        x = self.points.point(z)
        with self._lock:
            entries: dict[int, tuple[int, Belief]] = {}
            for k in range(nk):
                rows = np.flatnonzero(open_[:, k])
                if not len(rows):
                    continue
                ua, ia = np.unique(a[rows, k], return_inverse=True)
                ub, ib = np.unique(b[rows, k], return_inverse=True)
                pair = np.asarray(ia).reshape(-1) * len(ub) + np.asarray(ib).reshape(-1)
                uniq, inv = np.unique(pair, return_inverse=True)
                ids = []
                for q in uniq.tolist():
                    e = Belief(float(ua[q // len(ub)]), float(ub[q % len(ub)]))
                    ids.append(self._table_id(k, e))
                    entries[ids[-1]] = (k, e)
                tid[rows, k] = np.asarray(ids, dtype=np.int64)[np.asarray(inv).reshape(-1)]
            succs = [self._layout(x, m)[0] for m in groups.tolist()]
            for j, succ in enumerate(succs):
                for t in np.unique(tid[group == j]).tolist():
                    missing = succ[self._off[t, succ] < 0] if t >= 0 else succ[:0]
                    if len(missing):
                        self._fill(t, *entries[t], missing.tolist())
            # the tables these nodes use, renumbered 0, 1, … (the kernel keeps one
            # count per table and point)
            used, local = np.unique(tid, return_inverse=True)
            local = np.asarray(local, dtype=np.int64).reshape(tid.shape)
            local -= int(len(used) > 0 and used[0] < 0)
            used = used[used >= 0]
            store = (self._off[used], self._cnt[used], self._codes, self._ab)
        tid = local
        start = np.zeros(len(succs) + 1, dtype=np.int64)
        np.cumsum([len(s) for s in succs], out=start[1:])
        flat = np.concatenate(succs) if succs else np.zeros(0, dtype=np.int64)
        dt, fb, t_obs = self.door_times, self.fallback_times, self.s.observation_time
        return count_nodes(group, flat, start, tid, status, store, dt, fb, t_obs)

    def successor_counts(
        self, points: NDArray[np.int64], masks: NDArray[np.int64]
    ) -> NDArray[np.int64]:
        """Number of successors of each point ``points[i]`` for the U-mask ``masks[i]``."""
        out = np.zeros(len(points), dtype=np.int64)
        with self._lock:
            for i, (z, m) in enumerate(zip(points.tolist(), masks.tolist(), strict=True)):
                out[i] = len(self._layout(self.points.point(z), m)[0])
        return out

    def feature_tables(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``|z G_k|`` and ``e_k(z)`` (cm) per point and door, as the features compute them."""
        if self._feature_errors is None:
            s, pts = self.s, self.points
            self._feature_errors = np.array(
                [[s.error(k, pts.point(i)) for k in range(s.k)] for i in range(len(pts.xy))]
            ).reshape(len(pts.xy), s.k)
        return self._dzg, self._feature_errors

    def geometry(self, z: int) -> kernels.Geometry:
        """Route data of successor ``z`` for the kernels."""
        return self.tables().geometry(z)

    def tables(self) -> Tables:
        """The arrays the kernels read (the outcome store as it is now)."""
        s = self.s
        return Tables(
            self._codes,
            self._probs,
            self._ab,
            self.door_times,
            self.fallback_times,
            self._dzg,
            self._dgg,
            self._dt_g,
            self._fb_g,
            self._length,
            s.max_speed,
            s.observation_time,
            s.robot_width,
        )

    # -- per-door outcomes ------------------------------------------------------------
    def _table_id(self, k: int, x: Belief) -> int:
        key = (k, x.a, x.b)
        tid = self._table_ids.get(key)
        if tid is None:
            tid = self._table_ids[key] = len(self._table_ids)
            if tid == len(self._off):
                grow = np.full_like(self._off, -1)
                self._off = np.concatenate([self._off, grow])
                self._cnt = np.concatenate([self._cnt, np.zeros_like(self._cnt)])
        return tid

    def _fill(self, tid: int, k: int, x: Belief, points: list[int]) -> None:
        """Compute door ``k``'s outcome table under ``x`` at each of ``points`` into the store."""
        cnt, codes, probs, ab = door_rows(
            x.a, x.b, self.errors[points, k], self.s.robot_width, self.s.granularity
        )
        n, r = len(codes), self._rows
        if r + n > len(self._codes):
            cap = 2 * len(self._codes)
            while r + n > cap:
                cap *= 2
            self._codes = np.concatenate([self._codes, np.zeros(cap - len(self._codes), np.int64)])
            self._probs = np.concatenate([self._probs, np.zeros(cap - len(self._probs))])
            self._ab = np.concatenate([self._ab, np.zeros((cap - len(self._ab), 2))])
        self._codes[r : r + n], self._probs[r : r + n], self._ab[r : r + n] = codes, probs, ab
        self._off[tid, points] = r + np.cumsum(cnt) - cnt
        self._cnt[tid, points] = cnt
        self._rows = r + n

    def door_table(self, z: int, k: int, x: Belief) -> tuple[NDArray, NDArray, NDArray]:
        """Codes, probabilities and ``(a, b)`` (NaN for decided) of door ``k`` seen from ``z``."""
        with self._lock:
            tid = self._table_id(k, x)
            if self._off[tid, z] < 0:
                self._fill(tid, k, x, [z])
            o, n = int(self._off[tid, z]), int(self._cnt[tid, z])
            return (
                self._codes[o : o + n].copy(),
                self._probs[o : o + n].copy(),
                self._ab[o : o + n].copy(),
            )

    # -- observe at z' ---------------------------------------------------------------------
    def _prepare(
        self, x: Point, b: JointBelief, succ: NDArray[np.int64] | None = None
    ) -> tuple[tuple[NDArray[np.int64], ...], NDArray[np.float64], Tables]:
        """The kernel's arguments for the successors of ``(x, B)`` (or ``succ``), tables filled.

        Call with the lock held.
        """
        u = undecided(b)
        mask = sum(1 << k for k in u)
        status = np.array(
            [0 if isinstance(e, Belief) else (1 if e is PASSABLE else 2) for e in b], dtype=np.int64
        )
        tours = self._tours.get(mask)
        if tours is None:
            tours = self._tours[mask] = kernels.tour_table(u)
        all_succ, all_dx = self._layout(x, mask)
        if succ is None:
            succ, dx = all_succ, all_dx
        else:
            dx = np.array([dist(x, self.points.point(z)) for z in succ.tolist()], dtype=np.float64)
        ids = [self._table_id(k, b[k]) for k in u]  # type: ignore[arg-type]
        off = self._off[ids][:, succ]
        if (off < 0).any():
            for i, k in enumerate(u):
                missing = succ[off[i] < 0].tolist()
                if missing:
                    self._fill(ids[i], k, b[k], missing)  # type: ignore[arg-type]
            off = self._off[ids][:, succ]
        cnt = self._cnt[ids][:, succ]
        arrays = (
            succ,
            np.array(u, dtype=np.int64),
            status,
            tours,
            np.ascontiguousarray(off.T),
            np.ascontiguousarray(cnt.T),
        )
        return arrays, dx, self.tables()

    def _run(
        self,
        arrays: tuple[NDArray[np.int64], ...],
        dx: NDArray[np.float64],
        tab: Tables,
    ) -> Batch:
        succ, u, status, tours, off, cnt = arrays
        run = search_batch_numba if self.backend == "numba" else search_batch_numpy
        return run(succ, dx, u, status, tours, off, cnt, tab)

    def observe(self, x: Point, b: JointBelief, z: int) -> ObserveOption:
        """The option *observe at z* from ``(x, B)``: merged outcomes and cost (spec §4)."""
        with self._lock:
            arrays, dx, tab = self._prepare(x, b, np.array([z], dtype=np.int64))
        bt = self._run(arrays, dx, tab)
        return ObserveOption(z, float(bt.cost[0]), bt.merged(0), b)

    # -- the one-step search -------------------------------------------------------------
    def search(
        self, x: Point, b: JointBelief, workers: int = 1, every: bool = False
    ) -> SearchResult:
        """All options of the OR node ``(x, B)`` and the committed choice.

        With ``workers > 1`` the successors are split in contiguous chunks whose
        kernels run on that many threads (for a large node, such as the root of
        the initial FSS computation); the result is the same. With the scenario's
        ``prune_by_bound`` (and not ``every``) only the options that can change
        the committed choice are costed (:meth:`search_committed`).
        """
        job = self._job(x, b)
        if self.prune and not every:
            return self._finish(self._compute_committed(job, workers))
        return self._finish((job, self._tour(job), self.cost_options(job, None, workers)))

    def cost_options(self, job: _Job, idx: NDArray[np.intp] | None, workers: int = 1) -> Batch:
        """The *observe at* options of ``job``'s successors ``idx`` (all if ``None``), costed.

        ``idx`` are positions in the successor order, ascending; the batch keeps
        that order.
        """
        succ, u, status, tours, off, cnt = job.arrays
        dx = job.dx
        if idx is not None:
            succ, off, cnt, dx = succ[idx], off[idx], cnt[idx], dx[idx]
        n = min(workers, len(succ))
        if n <= 1:
            return self._run((succ, u, status, tours, off, cnt), dx, job.tab)
        size = -(-len(succ) // n)
        parts = [
            ((succ[i : i + size], u, status, tours, off[i : i + size], cnt[i : i + size]),
             dx[i : i + size])
            for i in range(0, len(succ), size)
        ]  # fmt: skip
        pool = self._threads(n)
        return _concat(list(pool.map(lambda a: self._run(a[0], a[1], job.tab), parts)))

    def betas(self, job: _Job) -> NDArray[np.float64]:
        """``β(z')`` (s) of ``job``'s successors (:func:`pacs.doors.bounds.option_betas`)."""
        succ, u, status, _, off, cnt = job.arrays
        return option_betas(succ, u, status, off, cnt, job.tab)

    def prepare(self, x: Point, b: JointBelief) -> _Job:
        """The search of ``(x, B)`` prepared: safe route, tables filled, kernel arguments."""
        return self._job(x, b)

    def tour(self, job: _Job) -> tuple[float, tuple[int, ...]]:
        """``T_tour`` (s) and the best tour of ``job``'s node."""
        return self._tour(job)

    def assemble(
        self,
        job: _Job,
        tour: tuple[float, tuple[int, ...]],
        parts: Sequence[tuple[NDArray[np.intp], Batch]],
    ) -> SearchResult:
        """The result of a search that costed the successors of ``parts``, in successor order.

        ``parts`` pairs positions in the successor order with their costed batch;
        the positions of all parts are distinct.
        """
        return _result(job.safe, tour, _ordered(parts, len(job.arrays[0])), job.b)

    def _compute_committed(
        self, job: _Job, workers: int = 1
    ) -> tuple[_Job, tuple[float, tuple[int, ...]], Batch]:
        """Cost only the options that can change the committed choice (spec §12).

        The safe route and the tour first; then the option of least bound (the
        probe) if it may be cheaper; then every option
        :func:`~pacs.doors.bounds.commit_needed` keeps. The others are proved
        not to change the choice.
        """
        tour = self._tour(job)
        first = job.safe[0]
        if tour[0] < first - TIME_TOL:
            first = tour[0]
        lower = lower_bounds(job.dx / self.s.max_speed, self.betas(job))
        at = probe(lower, lower < first - TIME_TOL)
        parts: list[tuple[NDArray[np.intp], Batch]] = []
        cost = math.inf
        if at >= 0:
            one = np.array([at], dtype=np.intp)
            got = self.cost_options(job, one)
            parts.append((one, got))
            cost = float(got.cost[0])
        rest = np.flatnonzero(commit_needed(first, lower, at, cost))
        if len(rest) or not parts:
            parts.append((rest, self.cost_options(job, rest, workers)))
        return job, tour, _ordered(parts, len(job.arrays[0]))

    def _threads(self, n: int) -> ThreadPoolExecutor:
        """The search threads, at least ``n`` of them."""
        if self._pool is None or self._pool_size < n:
            self.close()
            self._pool = ThreadPoolExecutor(n, thread_name_prefix="pacs-doors-search")
            self._pool_size = n
        return self._pool

    def _job(self, x: Point, b: JointBelief) -> _Job:
        """The Python part before the kernels: safe route, tables, kernel arguments."""
        s = self.s
        safe = safe_route(s, x, b)
        with self._lock:
            arrays, dx, tab = self._prepare(x, b)
        tour_args = None
        if self.backend == "numba":
            pi = np.zeros(s.k)
            for k, e in enumerate(b):
                if isinstance(e, Belief):
                    pi[k] = p_pass(s, e)
            dxg = np.array([dist(x, d.position) for d in s.doors], dtype=np.float64)
            tour_args = (dxg, pi)
        return _Job(x, b, safe, arrays, dx, tab, tour_args)

    def _compute(self, job: _Job) -> tuple[_Job, tuple[float, tuple[int, ...]], Batch]:
        """The kernels of a job (the compiled ones release the GIL)."""
        if self.prune:
            return self._compute_committed(job)
        return job, self._tour(job), self._run(job.arrays, job.dx, job.tab)

    def _tour(self, job: _Job) -> tuple[float, tuple[int, ...]]:
        if job.tour_args is None:
            return best_tour(self.s, job.x, job.b)
        dxg, pi = job.tour_args
        return best_tour_numba(dxg, pi, job.arrays[2], job.arrays[3], job.tab)

    @staticmethod
    def _finish(done: tuple[_Job, tuple[float, tuple[int, ...]], Batch]) -> SearchResult:
        job, tour, bt = done
        return _result(job.safe, tour, bt, job.b)

    def search_many(
        self, jobs: Sequence[tuple[Point, JointBelief]], workers: int = 1
    ) -> list[SearchResult]:
        """:meth:`search` of every ``(x, B)`` of ``jobs``, in order, on ``workers`` threads.

        With several workers the Python part of every search runs first, in this
        thread; the kernels then run on the threads in contiguous chunks (without
        the GIL, so the threads do not wait for each other), and the results are
        assembled here in job order. Each search depends on its node only, so the
        results are the same for any ``workers``.

        Raises:
            ValueError: ``workers`` is not in ``1…MAX_WORKERS``.
        """
        if not 1 <= workers <= MAX_WORKERS:
            raise ValueError(f"workers must be 1 to {MAX_WORKERS}, got {workers}")
        n = min(workers, len(jobs))
        if n <= 1:
            out1: list[SearchResult] = []
            for x, b in jobs:
                checkpoint()  # a step cancelled from outside stops here (pacs.core.cancel)
                out1.append(self.search(x, b))
            return out1
        pool = self._threads(n)
        prepared = [self._job(x, b) for x, b in jobs]
        size = -(-len(prepared) // n)
        chunks = [prepared[i : i + size] for i in range(0, len(prepared), size)]
        out: list[SearchResult] = []
        for part in pool.map(self._compute_chunk, chunks):
            checkpoint()
            out.extend(self._finish(d) for d in part)
        return out

    def _compute_chunk(
        self, jobs: list[_Job]
    ) -> list[tuple[_Job, tuple[float, tuple[int, ...]], Batch]]:
        return [self._compute(j) for j in jobs]

    def close(self) -> None:
        """Stop the search threads, if any (they are started again when needed)."""
        if self._pool is not None:
            self._pool.shutdown()
            self._pool, self._pool_size = None, 0


def _concat(parts: list[Batch]) -> Batch:
    """The batches of consecutive chunks of successors as one batch."""
    if len(parts) == 1:
        return parts[0]
    start = [np.zeros(1, dtype=np.int64)]
    base = 0
    for p in parts:
        start.append(p.start[1:] + base)
        base += int(p.start[-1])

    def cat(field: str) -> NDArray[Any]:
        return np.concatenate([getattr(p, field) for p in parts])

    return Batch(
        cat("points"),
        cat("cost"),
        np.concatenate(start),
        cat("key"),
        cat("prob"),
        cat("state"),
        cat("a"),
        cat("b"),
        cat("decided"),
        cat("mcost"),
        cat("lower"),
    )


def _ordered(parts: Sequence[tuple[NDArray[np.intp], Batch]], n: int) -> Batch:
    """The batches of ``parts`` (positions among ``n`` successors, batch) as one, in order.

    Each part's positions ascend. Parts are interleaved by splitting them into
    runs of consecutive successors (contiguous slices, copied once), not by
    gathering row by row.
    """
    if len(parts) == 1:
        return parts[0][1]
    pos = np.concatenate([p for p, _ in parts])
    owner = np.concatenate([np.full(len(p), i) for i, (p, _) in enumerate(parts)])
    first = np.concatenate([np.arange(len(p)) for p, _ in parts])
    order = np.argsort(pos, kind="stable")
    owner, first = owner[order], first[order]
    # runs of consecutive positions taken from the same part
    cut = np.flatnonzero((owner[1:] != owner[:-1]) | (first[1:] != first[:-1] + 1)) + 1
    starts = np.concatenate([[0], cut])
    ends = np.concatenate([cut, [len(order)]])
    pieces = [
        _slice(parts[int(owner[s])][1], int(first[s]), int(first[s]) + int(e - s))
        for s, e in zip(starts.tolist(), ends.tolist(), strict=True)
    ]
    return _concat(pieces)


def _slice(bt: Batch, a: int, b: int) -> Batch:
    """Successors ``a … b − 1`` of ``bt`` (views, offsets from 0)."""
    r0, r1 = int(bt.start[a]), int(bt.start[b])
    return Batch(
        bt.points[a:b],
        bt.cost[a:b],
        bt.start[a : b + 1] - r0,
        bt.key[r0:r1],
        bt.prob[r0:r1],
        bt.state[r0:r1],
        bt.a[r0:r1],
        bt.b[r0:r1],
        bt.decided[r0:r1],
        bt.mcost[r0:r1],
        bt.lower[r0:r1],
    )


def _result(
    safe: tuple[float, int], tour: tuple[float, tuple[int, ...]], bt: Batch, b: JointBelief
) -> SearchResult:
    """The committed choice among the options: option order, switching only when cheaper
    by more than :data:`TIME_TOL`."""
    choice: int = 0
    cost: float = safe[0]
    if tour[0] < cost - TIME_TOL:
        choice, cost = 1, tour[0]
    for i, c in enumerate(bt.cost.tolist()):
        if c < cost - TIME_TOL:
            choice, cost = 2 + i, c
    nodes = 2 + len(bt.points) + int(bt.start[-1])
    return SearchResult(safe, tour, bt, b, choice, cost, nodes)
