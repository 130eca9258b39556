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
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from pacs.core.budget import SearchRate
from pacs.core.cancel import checkpoint
from pacs.core.config import MAX_WORKERS
from pacs.core.geometry import Point, dist
from pacs.core.jit import AVAILABLE
from pacs.doors.batch import Batch, Tables, best_tour_numba, search_batch_numba, search_batch_numpy
from pacs.doors.bounds import commit_needed, lower_bounds, option_betas, probe
from pacs.doors.counting import count_batch, count_nodes
from pacs.doors.merging import Geometry
from pacs.doors.model import (
    PASSABLE,
    JointBelief,
    Points,
    best_tour,
    make_points,
    p_pass,
    safe_route,
    undecided,
)
from pacs.doors.options import (
    ObserveOption,
    Outcome,
    SearchResult,
    _concat,
    _Job,
    _ordered,
    _result,
)
from pacs.doors.scenario import TIME_TOL, DoorsScenario
from pacs.doors.tables import door_rows
from pacs.doors.tours import tour_table
from pacs.sensing import Belief

log = logging.getLogger(__name__)

__all__ = ["Backend", "ObserveOption", "Outcome", "SearchResult", "Searcher"]

Backend = Literal["numba", "numpy"]
#: Option kinds, in option order.
SAFE, TOUR, OBSERVE = 0, 1, 2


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
            backend = "numba" if AVAILABLE else "numpy"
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
        and counts the merged outcomes (:func:`pacs.doors.counting.count_batch`).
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
        z: int | NDArray[np.int64],
        status: NDArray[np.int64],
        a: NDArray[np.float64],
        b: NDArray[np.float64],
    ) -> NDArray[np.int64]:
        """:meth:`count` of many nodes at point ``z`` (one point, or one per node).

        Node ``g``'s belief has, for door ``k``, ``status[g, k]`` (0 undecided,
        1 passable, 2 ruled out) and, undecided, the interval ``[a[g, k], b[g, k]]``.
        The tables are filled as the counts need them; equal intervals share a
        table, and nodes of one point and one set of undecided doors share their
        successors, so many planners' open nodes are counted in one call.
        """
        n, nk = status.shape
        open_ = status == 0
        tid = np.full((n, nk), -1, dtype=np.int64)
        masks = open_.astype(np.int64) @ (np.int64(1) << np.arange(nk, dtype=np.int64))
        at = np.broadcast_to(np.asarray(z, dtype=np.int64), (n,))
        groups, group = np.unique(at * (np.int64(1) << nk) + masks, return_inverse=True)
        group = np.asarray(group, dtype=np.int64).reshape(-1)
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
            width = 1 << nk
            succs = [
                self._layout(self.points.point(key // width), key % width)[0]
                for key in groups.tolist()
            ]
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

    def geometry(self, z: int) -> Geometry:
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
            s.dynamics.accel,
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
            tours = self._tours[mask] = tour_table(u)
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
        lower = lower_bounds(self.s.leg.many(job.dx), self.betas(job))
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
