"""A candidate's open OR nodes, kept as arrays, and the expansion that makes them (spec §5).

An expansion makes one open node per undecided merged outcome of the option it
chooses: often thousands at once (the root of ``building`` makes some 9·10⁵).
:class:`OpenNodes` keeps them as columns — point, probability ``P(n)``,
tentative ``T``, lower bound ``LB``, gain and optimistic improvement, and the
undecided-door mask of each node's belief — and builds the :class:`OpenNode`
objects, with their beliefs, only when something iterates over the nodes (an
iteration's searches, a count of them, a test). The planner's sums over the
open nodes (``Σ P·T``, ``Σ ΔC``) add the columns one node after another, in
node order, as a loop over the objects did (:func:`~pacs.doors.batch.running_sum`).
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import overload

import numpy as np
from numpy.typing import NDArray

from pacs.core.estimators import Estimator
from pacs.core.geometry import Point, dist
from pacs.doors import rules
from pacs.doors.batch import fixed_parts, running_sum
from pacs.doors.features import DoorsNodeFeatures, features_at
from pacs.doors.model import PASSABLE, JointBelief, undecided
from pacs.doors.scenario import DoorsScenario
from pacs.doors.search import ObserveOption, Searcher
from pacs.sensing import Belief

#: A decided belief's door status by (undecided, passable): 0 undecided, 1 passable, 2 ruled out.
_STATUS = {(True, False): 0, (False, True): 1, (False, False): 2}


@dataclass(slots=True)
class OpenNode:
    """An open OR node of a candidate's tree.

    Attributes:
        point: observation-point index ``z``.
        belief: its normalised undecided belief.
        probability: ``P(n)``, the probability of reaching it.
        tentative: ``T(z, B)`` (s); lower: ``LB(z, B)`` (s).
        gain: ``P(n)·ρ(n)·(T − LB)`` (s) and optimistic: ``P(n)·(T − LB)`` (s).
    """

    point: int
    belief: JointBelief
    probability: float
    tentative: float
    lower: float
    gain: float
    optimistic: float


@dataclass(frozen=True, slots=True)
class OpenBlock:
    """The open nodes of one chosen option: its undecided merged outcomes ``rows``.

    Attributes:
        option: the option (its merged outcomes give the nodes' beliefs).
        rows: the undecided outcomes' rows in ``option.merged``, in order.
        probability, tentative, lower, gain, optimistic: per node, as in
            :class:`OpenNode` (s, except the probability).
    """

    option: ObserveOption
    rows: NDArray[np.intp]
    probability: NDArray[np.float64]
    tentative: NDArray[np.float64]
    lower: NDArray[np.float64]
    gain: NDArray[np.float64]
    optimistic: NDArray[np.float64]

    def __len__(self) -> int:
        return len(self.rows)

    def masks(self) -> NDArray[np.int64]:
        """Per node, the undecided doors of its belief as a bit mask (bit ``k``: door ``k``)."""
        u = undecided(self.option.belief)
        state = self.option.merged.state[self.rows]
        bits = np.array([1 << k for k in u], dtype=np.int64)
        return np.asarray((state == rules.S_BIN) @ bits, dtype=np.int64)

    def columns(self) -> tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.float64]]:
        """The nodes' beliefs as columns, one per door: status and interval (cm).

        Status 0 undecided (its interval ``[a, b]``), 1 passable, 2 ruled out.
        """
        b = self.option.belief
        status = np.array([[_STATUS[type(e) is Belief, e is PASSABLE] for e in b]], np.int64)
        status = np.repeat(status, len(self.rows), axis=0)
        lo, hi = np.zeros(status.shape), np.zeros(status.shape)
        u = undecided(b)
        m = self.option.merged
        st = m.state[self.rows]
        status[:, u] = np.where(st == rules.S_BIN, 0, np.where(st == rules.S_PASS, 1, 2))
        lo[:, u], hi[:, u] = m.a[self.rows], m.b[self.rows]
        return status, lo, hi

    def nodes(self) -> list[OpenNode]:
        """The :class:`OpenNode` objects (their beliefs built here)."""
        n = len(self.rows)
        return list(
            map(
                OpenNode,
                [self.option.point] * n,
                self.option.beliefs(self.rows),
                self.probability.tolist(),
                self.tentative.tolist(),
                self.lower.tolist(),
                self.gain.tolist(),
                self.optimistic.tolist(),
            )
        )


def _cat(parts: Sequence[NDArray[np.float64]]) -> NDArray[np.float64]:
    """The parts one after another (a single part as it is: the blocks do not change)."""
    if len(parts) == 1:
        return parts[0]
    return np.concatenate(parts) if parts else np.zeros(0)


class OpenNodes:
    """The open nodes of a candidate, in order: blocks of arrays, objects on demand.

    Iterating yields :class:`OpenNode` objects, built once and kept (a node
    is the same object on every pass). Slicing gives the open nodes of the
    slice.

    Args:
        blocks: the nodes' blocks, in order.
        nodes: or the nodes themselves (for a list of :class:`OpenNode`).
    """

    __slots__ = ("_blocks", "_counts", "_nodes", "gain", "optimistic", "probability", "tentative")

    def __init__(
        self, blocks: Sequence[OpenBlock] = (), nodes: Sequence[OpenNode] | None = None
    ) -> None:
        self._blocks: list[OpenBlock] | None = [b for b in blocks if len(b)]
        self._nodes: list[OpenNode] | None = None
        self._counts: int | None = None
        if nodes is not None:
            self._blocks, self._nodes = None, list(nodes)
            cols = [np.array(c, dtype=np.float64).reshape(-1) for c in _columns(self._nodes)]
            self.probability, self.tentative, self.gain, self.optimistic = cols
            return
        bl = self._blocks
        #: Per node, ``P(n)``, ``T`` (s), gain (s) and optimistic improvement (s).
        self.probability = _cat([b.probability for b in bl])
        self.tentative = _cat([b.tentative for b in bl])
        self.gain = _cat([b.gain for b in bl])
        self.optimistic = _cat([b.optimistic for b in bl])

    def __len__(self) -> int:
        return len(self.probability)

    def __bool__(self) -> bool:
        return len(self.probability) > 0

    def __iter__(self) -> Iterator[OpenNode]:
        return iter(self.nodes())

    @overload
    def __getitem__(self, i: int) -> OpenNode: ...
    @overload
    def __getitem__(self, i: slice) -> OpenNodes: ...
    def __getitem__(self, i: int | slice) -> OpenNode | OpenNodes:
        if isinstance(i, slice):
            return OpenNodes(nodes=self.nodes()[i])
        return self.nodes()[i]

    def nodes(self) -> list[OpenNode]:
        """The :class:`OpenNode` objects, in order (built on the first call, then kept)."""
        if self._nodes is None:
            assert self._blocks is not None
            self._nodes = [n for b in self._blocks for n in b.nodes()]
        return self._nodes

    def points_and_masks(self) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """Per node, its point ``z`` and its belief's undecided doors as a bit mask."""
        if self._blocks is None:
            nodes = self.nodes()
            z = np.array([n.point for n in nodes], dtype=np.int64)
            m = [sum(1 << k for k in undecided(n.belief)) for n in nodes]
            return z, np.array(m, dtype=np.int64)
        bl = self._blocks
        if not bl:
            return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
        z = np.concatenate([np.full(len(b), b.option.point, dtype=np.int64) for b in bl])
        return z, np.concatenate([b.masks() for b in bl])

    def counted(self) -> int | None:
        """The nodes :meth:`count` counted, if it did (else ``None``)."""
        return self._counts

    def count(self, searcher: Searcher) -> int:
        """Nodes the one-step searches of these nodes search (each counted; kept)."""
        if self._counts is None:
            count_all([self], searcher)
        assert self._counts is not None
        return self._counts

    def weighted_cost(self, start: float) -> float:
        """``start + Σ P(n)·T(n)`` (s), added node after node."""
        return running_sum(start, self.probability, self.tentative)

    def improvement(self, optimistic: bool = False) -> float:
        """``Σ ΔC(n)`` (s), added node after node (``ρ = 1`` with ``optimistic``)."""
        return running_sum(0.0, self.optimistic if optimistic else self.gain, None)


def count_all(opens: Sequence[OpenNodes], searcher: Searcher) -> int:
    """:meth:`OpenNodes.count` of each of ``opens`` (kept in each), in one count.

    The blocks of every one not counted yet are counted together
    (:meth:`~pacs.doors.search.Searcher.count_nodes` with a point per node);
    counts are integers, the same however they are grouped.

    Returns:
        The sum of their counts.
    """
    pts = searcher.points
    todo: list[tuple[OpenNodes, list[OpenBlock]]] = []
    for o in opens:
        if o._counts is not None:
            continue
        if o._blocks is None:  # nodes given one by one
            o._counts = sum(searcher.count(pts.point(n.point), n.belief) for n in o.nodes())
        else:
            todo.append((o, o._blocks))
    blocks = [b for _, bl in todo for b in bl]
    per = np.zeros(0, dtype=np.int64)
    if blocks:
        cols = [b.columns() for b in blocks]
        z = np.concatenate([np.full(len(b), b.option.point, dtype=np.int64) for b in blocks])
        status = np.concatenate([c[0] for c in cols])
        lo = np.concatenate([c[1] for c in cols]).astype(np.float64, copy=False)
        hi = np.concatenate([c[2] for c in cols]).astype(np.float64, copy=False)
        per = searcher.count_nodes(z, status, lo, hi)
    start = 0
    for o, bl in todo:  # each one's rows, in the order they were concatenated
        n = sum(len(b) for b in bl)
        o._counts = int(per[start : start + n].sum())
        start += n
    return sum(o._counts or 0 for o in opens)


def _columns(nodes: list[OpenNode]) -> tuple[list[float], ...]:
    """The float columns of ``nodes``: probability, tentative, gain, optimistic."""
    return (
        [n.probability for n in nodes],
        [n.tentative for n in nodes],
        [n.gain for n in nodes],
        [n.optimistic for n in nodes],
    )


#: The float columns of :class:`~pacs.doors.merging.Merged` an expansion reads.
_MERGED = ("prob", "cost", "lower")


def expand(
    s: DoorsScenario,
    sr: Searcher,
    estimator: Estimator,
    opts: Sequence[ObserveOption],
    at: Sequence[Point],
    probability: Sequence[float],
) -> tuple[list[float], list[OpenBlock]]:
    """Choosing ``opts[j]`` at a node at ``at[j]`` reached with ``probability[j]``.

    Per option, its fixed part ``P·(|x z'|/v + t_obs + Σ P_o·S_o)`` (s), the
    sum over its decided outcomes added in outcome order, and its open nodes:
    ``P = probability·P_o``, ``gap = T − LB``, ``ΔC = P·ρ·gap`` and the
    optimistic ``P·gap`` per undecided outcome, elementwise. The features of
    every option's undecided outcomes are computed at once, and so is ``ρ``
    (row by row: :meth:`~pacs.core.estimators.Estimator.ratio`).

    Args:
        s: the scenario.
        sr: its search tables.
        estimator: the improvement estimator (``ρ``).
        opts: the options chosen.
        at: per option, where its node is (cm).
        probability: per option, ``P`` of its node.

    Returns:
        The fixed parts (s) and the open nodes' blocks, one per option.
    """
    if not opts:
        return [], []
    ms = [o.merged for o in opts]
    sizes = np.array([len(m.prob) for m in ms], dtype=np.int64)
    start = np.zeros(len(ms) + 1, dtype=np.int64)
    np.cumsum(sizes, out=start[1:])
    prob, cost, lower = (np.concatenate([getattr(m, f) for m in ms]) for f in _MERGED)
    decided = np.concatenate([m.decided for m in ms])
    leg, t_obs = s.leg, s.observation_time
    first = [leg(dist(x, sr.points.point(o.point))) + t_obs for o, x in zip(opts, at, strict=True)]
    parts = fixed_parts(start, prob, cost, decided, np.array(first, dtype=np.float64))
    fixed = [p * f for p, f in zip(probability, parts.tolist(), strict=True)]
    rows = np.flatnonzero(~decided)
    cut = np.searchsorted(rows, start).tolist()  # each option's open rows
    x = _features(s, sr, opts, start, rows, cut)
    rho = estimator.ratio(DoorsNodeFeatures(x)) if len(rows) else np.ones(0)
    p = np.repeat(np.asarray(probability, dtype=np.float64), np.diff(cut)) * prob[rows]
    cost, lower = cost[rows], lower[rows]
    gap = cost - lower
    gain, optimistic = p * rho * gap, p * gap
    blocks = []
    for j, o in enumerate(opts):
        a, b = cut[j], cut[j + 1]
        local = rows[a:b] - start[j]
        blocks.append(
            OpenBlock(o, local, p[a:b], cost[a:b], lower[a:b], gain[a:b], optimistic[a:b])
        )
    return fixed, blocks


def _features(
    s: DoorsScenario,
    sr: Searcher,
    opts: Sequence[ObserveOption],
    start: NDArray[np.int64],
    rows: NDArray[np.intp],
    cut: list[int],
) -> NDArray[np.float64]:
    """The features of the options' undecided outcomes, ``(len(rows), 4)``.

    Option ``j``'s merged outcomes are ``start[j]:start[j + 1]`` of all, its
    undecided ones the rows ``cut[j]:cut[j + 1]`` of ``rows``; consecutive
    options of one belief (every option of a root) are computed in one pass.
    """
    dz, ez = sr.feature_tables()
    x = np.empty((len(rows), 4))
    j = 0
    while j < len(opts):
        e = j + 1
        while e < len(opts) and opts[e].belief is opts[j].belief:
            e += 1
        if cut[e] > cut[j]:
            group = [o.merged for o in opts[j:e]]
            mine = rows[cut[j] : cut[e]] - start[j]  # the group's undecided rows
            points = np.array([o.point for o in opts[j:e]], dtype=np.intp)
            z = np.repeat(points, np.diff(cut[j : e + 1]))
            cols = ("state", "a", "b")
            st, lo, hi = (np.concatenate([getattr(m, f) for m in group])[mine] for f in cols)
            u = undecided(opts[j].belief)
            x[cut[j] : cut[e]] = features_at(s, z, u, st, lo, hi, dz, ez).matrix()
        j = e
    return x
