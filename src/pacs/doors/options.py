"""What a one-step search of the doors world returns (doors spec §4–5): values.

:class:`SearchResult` holds every option of an OR node as arrays and the
committed choice; :class:`ObserveOption` and :class:`Outcome` are the Python
objects built on demand for the options a caller keeps. The helpers below
assemble a result from the kernels' batches (chunks of successors joined, put
back in order, sliced) and commit to the cheapest option.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pacs.core.geometry import Point
from pacs.doors import rules
from pacs.doors.batch import Batch, Tables
from pacs.doors.merging import Merged
from pacs.doors.model import PASSABLE, RULED_OUT, Entry, JointBelief, undecided
from pacs.doors.scenario import TIME_TOL
from pacs.sensing import Belief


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
    merged: Merged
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
            sig = np.where(state == rules.S_BIN, m.combo[rows, i], state - 2)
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
    """One search prepared for the kernels (see :meth:`pacs.doors.search.Searcher.search_many`)."""

    x: Point
    b: JointBelief
    safe: tuple[float, int]
    arrays: tuple[NDArray[np.int64], ...]
    dx: NDArray[np.float64]
    tab: Tables
    tour_args: tuple[NDArray[np.float64], NDArray[np.float64]] | None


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
