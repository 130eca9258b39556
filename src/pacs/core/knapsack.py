"""The exact 0-1 knapsack of planning while acting (model §7).

Maximise ``Σ v_i`` over the chosen options subject to ``Σ t_i ≤ capacity +
FIT_TOL``; every feasible subset whose value is within ``VALUE_TOL`` of the
maximum is tied, and ties go to fewer total nodes, then to the smaller sorted
list of keys. Two exact solvers of that one definition:

* up to :data:`BRUTE_FORCE_MAX` options, every subset is enumerated (vectorised);
* beyond, a depth-first branch and bound over the options in decreasing
  ``v/t``, bounded by the linear-programming relaxation (Dantzig's bound, from
  prefix sums in ``O(log n)`` a branch): first the maximum value, then, among
  the subsets within ``VALUE_TOL`` of it, the fewest nodes and smallest keys.
  It allocates nothing of the capacity's size (a table over node counts grew
  to gigabytes at small ``τ``), and is bounded in work by :data:`MAX_BRANCHES`.
  Past that — options of (nearly) equal ``P_j``, where the problem is a
  subset sum — a dynamic programme over integer node counts takes over if
  its table fits in :data:`MAX_TABLE_BYTES` (exact in value when times are
  proportional to nodes, as both clocks' predictions are; ties by fewer
  nodes); otherwise the options are taken by decreasing ``v/t`` while they
  fit, and the log says so (``pacs -v``).
"""

from __future__ import annotations

import bisect
import itertools
import logging
import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

log = logging.getLogger(__name__)

#: Slack when comparing planning work with the time left (s, model §7).
FIT_TOL = 1e-12
#: Knapsack values closer than this are ties (model §7).
VALUE_TOL = 1e-12
#: Above this many options the knapsack is solved by branch and bound.
BRUTE_FORCE_MAX = 20
#: Branches the branch and bound may visit in each of its two passes.
MAX_BRANCHES = 20_000
#: Largest table of the dynamic programme that replaces an unfinished branch and bound.
MAX_TABLE_BYTES = 64 << 20

#: Chosen options as a linked list (last chosen first), shared between branches.
_Chain = tuple[int, "_Chain"] | None


def knapsack(
    values: Sequence[float],
    times: Sequence[float],
    nodes: Sequence[int],
    keys: Sequence[Any],
    capacity: float,
    stop: Callable[[], bool] | None = None,
) -> list[int]:
    """Exact 0-1 knapsack over planning options (model §7; see the module).

    Args:
        values: ``P_j·t_j`` of each option.
        times: ``t_j`` (s).
        nodes: each option's node count.
        keys: each option's key (sortable), for the last tie-break.
        capacity: the time left (s).
        stop: asked now and then by the large-instance solvers: once it is true
            (the action planning while acting hides behind has ended) they give
            up and choose nothing.

    Returns:
        Indices of the chosen options, ascending.
    """
    n = len(values)
    if n == 0:
        return []
    if n > BRUTE_FORCE_MAX:
        return _branch_and_bound(values, times, nodes, keys, capacity, stop or _never)
    v = np.asarray(values, dtype=float)
    t = np.asarray(times, dtype=float)
    w = np.asarray(nodes, dtype=np.int64)
    masks = np.arange(1 << n, dtype=np.int64)
    bits = ((masks[:, None] >> np.arange(n)) & 1).astype(bool)
    tot_t = bits @ t
    ok = tot_t <= capacity + FIT_TOL
    val = np.where(ok, bits @ v, -np.inf)
    best = float(val.max())
    tied = np.flatnonzero(val >= best - VALUE_TOL)
    tot_n = bits[tied] @ w
    tied = tied[tot_n == tot_n.min()]

    def sorted_keys(mask: int) -> list[Any]:
        chosen: list[Any] = [keys[i] for i in range(n) if mask >> i & 1]
        return sorted(chosen)

    chosen = min(tied.tolist(), key=sorted_keys)
    return [i for i in range(n) if chosen >> i & 1]


class _Relaxation:
    """Options in decreasing ``v/t`` and the LP bound of what the ones from ``i`` on can add."""

    def __init__(self, values: Sequence[float], times: Sequence[float]) -> None:
        def density(i: int) -> float:
            return values[i] / times[i] if times[i] > 0 else math.inf

        self.order = sorted(range(len(values)), key=lambda i: (-density(i), i))
        self.v = [float(values[i]) for i in self.order]
        self.t = [float(times[i]) for i in self.order]
        self.density = [density(i) for i in self.order]
        self.cum_t = [0.0, *itertools.accumulate(self.t)]
        self.cum_v = [0.0, *itertools.accumulate(self.v)]

    def bound(self, i: int, room: float) -> float:
        """Largest value options ``i…`` can add in ``room`` s, a fraction of one allowed."""
        k = bisect.bisect_right(self.cum_t, self.cum_t[i] + room, lo=i) - 1
        extra = self.cum_v[k] - self.cum_v[i]
        if k < len(self.t):
            extra += (room - (self.cum_t[k] - self.cum_t[i])) * self.density[k]
        return extra


def _never() -> bool:
    return False


#: Branches between two questions to ``stop``.
_STOP_EVERY = 1024


def _branch_and_bound(
    values: Sequence[float],
    times: Sequence[float],
    nodes: Sequence[int],
    keys: Sequence[Any],
    capacity: float,
    stop: Callable[[], bool],
) -> list[int]:
    """The exact knapsack by branch and bound (see the module)."""
    lp = _Relaxation(values, times)
    n, cap = len(lp.v), capacity + FIT_TOL
    # Pass 1: the maximum value. A branch: (next option, value, time used).
    best, branches = 0.0, 0
    stack: list[tuple[int, float, float]] = [(0, 0.0, 0.0)]
    while stack:
        i, val, used = stack.pop()
        branches += 1
        best = max(best, val)
        if i == n or val + lp.bound(i, cap - used) <= best:
            continue
        stack.append((i + 1, val, used))
        if used + lp.t[i] <= cap:
            stack.append((i + 1, val + lp.v[i], used + lp.t[i]))
        if branches % _STOP_EVERY == 0 and stop():
            return []
        if branches > MAX_BRANCHES:
            return _dynamic_programme(values, times, nodes, capacity, lp, best, stop)
    if best <= VALUE_TOL:
        return []  # the empty set ties with the best and has the fewest nodes
    # Pass 2: among subsets worth at least best - VALUE_TOL, fewest nodes, smallest keys.
    floor = best - VALUE_TOL
    slack = 1e-12 * max(1.0, abs(best))  # the bound's rounding: never prune a tied subset
    w = [int(nodes[j]) for j in lp.order]

    def members(chosen: _Chain) -> list[int]:
        out = []
        while chosen is not None:
            out.append(chosen[0])
            chosen = chosen[1]
        return out

    def sorted_keys(chosen: _Chain) -> list[Any]:
        return sorted(keys[lp.order[j]] for j in members(chosen))

    top: tuple[int, list[Any], _Chain] | None = None
    branches = 0
    stack2: list[tuple[int, float, float, int, _Chain]] = [(0, 0.0, 0.0, 0, None)]
    while stack2:
        i, val, used, cnt, chosen = stack2.pop()
        branches += 1
        if top is not None and cnt > top[0]:
            continue
        if val >= floor:
            if top is None or cnt < top[0]:
                top = (cnt, sorted_keys(chosen), chosen)
            elif cnt == top[0] and (ks := sorted_keys(chosen)) < top[1]:
                top = (cnt, ks, chosen)
        if i == n or val + lp.bound(i, cap - used) < floor - slack:
            continue
        stack2.append((i + 1, val, used, cnt, chosen))
        if used + lp.t[i] <= cap:
            stack2.append((i + 1, val + lp.v[i], used + lp.t[i], cnt + w[i], (i, chosen)))
        if branches % _STOP_EVERY == 0 and stop():
            return []
        if branches > MAX_BRANCHES:
            log.info("knapsack: %d options, over %d branches: best found", n, MAX_BRANCHES)
            break
    assert top is not None
    return sorted(lp.order[j] for j in members(top[2]))


def _greedy(lp: _Relaxation, cap: float) -> list[int]:
    """Options in decreasing ``v/t`` while they fit: the fallback's fallback."""
    chosen, used = [], 0.0
    for j, t in enumerate(lp.t):
        if used + t <= cap:
            chosen.append(lp.order[j])
            used += t
    return sorted(chosen)


def _dynamic_programme(
    values: Sequence[float],
    times: Sequence[float],
    nodes: Sequence[int],
    capacity: float,
    lp: _Relaxation,
    found: float,
    stop: Callable[[], bool],
) -> list[int]:
    """Over integer node counts, if its table is small enough (see the module)."""
    v = np.asarray(values, dtype=float)
    t = np.asarray(times, dtype=float)
    w = np.asarray(nodes, dtype=np.int64)
    per_node = t.sum() / max(int(w.sum()), 1)
    cap = math.floor((capacity + FIT_TOL) / per_node) if per_node > 0 else int(w.sum())
    cap = min(cap, int(w.sum()))
    if len(v) * ((cap + 8) // 8) + 16 * (cap + 1) > MAX_TABLE_BYTES:
        log.info(
            "knapsack: %d options, over %d branches and a table of %d node counts: "
            "options by probability while they fit (best found %.6g)",
            len(v), MAX_BRANCHES, cap, found,
        )  # fmt: skip
        return _greedy(lp, capacity + FIT_TOL)
    best = np.full(cap + 1, -np.inf)
    best[0] = 0.0
    # One bit per (option, capacity): the choices, packed 8 to a byte.
    take = np.zeros((len(v), (cap + 8) // 8), dtype=np.uint8)
    for i in range(len(v)):
        if stop():
            return []
        wi = int(w[i])
        cand = np.full(cap + 1, -np.inf)
        if wi <= cap:
            cand[wi:] = best[: cap + 1 - wi] + v[i]
        better = cand > best + VALUE_TOL
        take[i] = np.packbits(better, bitorder="little")
        best = np.where(better, cand, best)
    top = float(best.max())
    c = int(np.flatnonzero(best >= top - VALUE_TOL)[0])
    chosen = []
    for i in range(len(v) - 1, -1, -1):
        if take[i, c >> 3] >> (c & 7) & 1:
            chosen.append(i)
            c -= int(w[i])
    return sorted(chosen)
