"""Nodes a one-step search of the doors world counts, computed without costing (doors spec §5).

A one-step search of ``(x, B)`` counts ``2 + Σ_z' (1 + m_z')``, ``m_z'`` the
merged outcomes of *observe at z'*. They are counted, not built:
:func:`merged_count` counts one successor's from the distinct bin intervals of
its per-door tables, and :func:`count_nodes` the searches of many open nodes in
one compiled call over the per-door outcome store
(:class:`~pacs.doors.search.Searcher`), without building their beliefs;
:func:`count_batch` is one node's count, with the arguments of the batched
search (:func:`~pacs.doors.batch.search_batch_numba`).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from pacs.core.jit import njit
from pacs.doors.batch import Tables
from pacs.doors.rules import bin_classes, safe_time, worth_trying

__all__ = ["count_batch", "count_nodes", "merged_count"]


@njit(cache=True, nogil=True)
def merged_count(z: Any, u: Any, status: Any, distinct: Any, dt: Any, fb: Any, t_obs: Any) -> Any:
    """Merged outcomes of *observe at z*, ``Σ_P Π (1 + d_k)`` (see :func:`count_batch`).

    ``distinct[i]`` is ``d_k`` of door ``u[i]``: the distinct bin intervals of its
    table at ``z``. The sets ``P`` of doors found passable are taken by their
    door of least ``door_k(z)`` (``S_P`` is the lesser of it and ``S``): with
    the doors in that order, ``P`` led by the ``m``-th holds none before it and
    any of those after it, each of which adds a factor ``1`` (in ``P``) plus
    ``1 + d_k`` or ``1`` (not in ``P``, worth trying or not). So the ``2^|U|``
    sets are counted in ``|U|² `` steps, exactly.
    """
    nu = u.shape[0]
    safe0 = safe_time(fb[z], dt[z], status)
    order = np.empty(nu, dtype=np.int64)  # u by door_k(z) (a stable insertion sort)
    for i in range(nu):
        order[i] = i
    for i in range(1, nu):
        oi = order[i]
        m = i - 1
        while m >= 0 and dt[z, u[order[m]]] > dt[z, u[oi]]:
            order[m + 1] = order[m]
            m -= 1
        order[m + 1] = oi
    total = 1  # P empty
    for i in range(nu):
        if worth_trying(dt[z, u[i]], t_obs, safe0):
            total *= 1 + distinct[i]
    for m in range(nu):
        lead = dt[z, u[order[m]]]
        safe = lead if lead < safe0 else safe0
        prod = 1
        for j in range(nu):
            i = order[j]
            worth = worth_trying(dt[z, u[i]], t_obs, safe)
            if j < m:
                prod *= 1 + distinct[i] if worth else 1
            elif j > m:
                prod *= 2 + distinct[i] if worth else 2
        total += prod
    return total


@njit(cache=True, nogil=True)
def _search_count(  # the one count of a search, for count_nodes and count_batch
    succ: Any,
    col: Any,
    u: Any,
    rows: Any,
    status: Any,
    off: Any,
    cnt: Any,
    codes: Any,
    ab: Any,
    dt: Any,
    fb: Any,
    t_obs: Any,
    distinct_at: Any,
    scratch: Any,
    distinct: Any,
) -> Any:
    # 2 + Σ_z' (1 + m_z'): successor succ[j]'s table of door u[i] is (off, cnt)[rows[i], col[j]]
    # in the store (codes, ab); distinct_at keeps each table's distinct bin intervals (−1: not
    # yet counted); scratch and distinct are work arrays
    total = 2 + succ.shape[0]
    for j in range(succ.shape[0]):
        c = col[j]
        for i in range(u.shape[0]):  # distinct bin intervals of door u[i]'s table at z, kept
            r = rows[i]
            d = distinct_at[r, c]
            if d < 0:
                d = bin_classes(codes, ab, off[r, c], cnt[r, c], scratch) - 2
                distinct_at[r, c] = d
            distinct[i] = d
        total += merged_count(succ[j], u, status, distinct, dt, fb, t_obs)
    return total


@njit(cache=True, nogil=True)
def _count_nodes(  # the Numba kernel of count_nodes
    group: Any,
    succ: Any,
    succ_start: Any,
    tid: Any,
    status: Any,
    off: Any,
    cnt: Any,
    codes: Any,
    ab: Any,
    dt: Any,
    fb: Any,
    t_obs: Any,
    distinct_at: Any,
) -> Any:
    n, nk = tid.shape
    out = np.zeros(n, dtype=np.int64)
    u = np.empty(nk, dtype=np.int64)
    ids = np.empty(nk, dtype=np.int64)
    distinct = np.empty(nk, dtype=np.int64)
    scratch = np.zeros(max(1, cnt.max()) if cnt.size else 1, dtype=np.int64)
    for g in range(n):
        nu = 0
        for k in range(nk):
            if tid[g, k] >= 0:
                u[nu], ids[nu] = k, tid[g, k]
                nu += 1
        z = succ[succ_start[group[g]] : succ_start[group[g] + 1]]  # the tables' columns: points
        out[g] = _search_count(
            z, z, u[:nu], ids[:nu], status[g], off, cnt, codes, ab, dt, fb, t_obs, distinct_at,
            scratch, distinct,
        )  # fmt: skip
    return out


@njit(cache=True, nogil=True)
def _count_one(  # the Numba kernel of count_batch
    succ: Any,
    u: Any,
    status: Any,
    off: Any,
    cnt: Any,
    codes: Any,
    ab: Any,
    dt: Any,
    fb: Any,
    t_obs: Any,
) -> Any:
    ns, nu = succ.shape[0], u.shape[0]
    width = 1
    for j in range(ns):
        for i in range(nu):
            if cnt[j, i] > width:
                width = cnt[j, i]
    scratch = np.zeros(width, dtype=np.int64)
    distinct_at = np.full((nu, ns), -1, dtype=np.int64)
    # door u[i]'s table at successor j is row i, column j of off.T and cnt.T
    return _search_count(
        succ, np.arange(ns), u, np.arange(nu), status, off.T, cnt.T, codes, ab, dt, fb, t_obs,
        distinct_at, scratch, np.empty(nu, dtype=np.int64),
    )  # fmt: skip


def count_nodes(
    group: NDArray[np.int64],
    succ: NDArray[np.int64],
    succ_start: NDArray[np.int64],
    tid: NDArray[np.int64],
    status: NDArray[np.int64],
    store: tuple[NDArray[Any], ...],
    dt: NDArray[np.float64],
    fb: NDArray[np.float64],
    t_obs: float,
) -> NDArray[np.int64]:
    """Per open node, the nodes its one-step search counts (:func:`count_batch`'s count).

    Args:
        group: per node, its successor list (a row of ``succ_start``).
        succ: the successor lists one after another; ``succ_start``: their offsets.
        tid: per node and door, the table id of the door's interval (−1: decided).
        status: per node and door, 0 undecided, 1 passable, 2 ruled out.
        store: the store's first rows and row counts per table and point, codes
            and intervals (every table the successors need filled).
        dt, fb: ``door_k(z)`` and ``fallback(z)`` (s); t_obs: observation time (s).
    """
    off, cnt, codes, ab = store
    distinct_at = np.full(off.shape, -1, dtype=np.int64)
    return np.asarray(
        _count_nodes(
            group, succ, succ_start, tid, status, off, cnt, codes, ab, dt, fb, t_obs, distinct_at
        )
    )


def count_batch(
    succ: NDArray[np.int64],
    u: NDArray[np.int64],
    status: NDArray[np.int64],
    off: NDArray[np.int64],
    cnt: NDArray[np.int64],
    tab: Tables,
) -> int:
    """Nodes a one-step search of ``(x, B)`` counts, ``2 + Σ_z' (1 + m_z')``, costing nothing.

    The merged outcomes of *observe at z'* are counted, not built (doors spec §5):
    a door found passable is passable after normalisation, so the doors found
    passable, ``P ⊆ U``, split the outcomes into ``2^|U|`` classes that never
    merge. Within class ``P`` the safe route ``S_P`` is fixed, and each other door
    ``k`` of ``U`` contributes, independently, *ruled out* plus — if it is worth
    trying, ``door_k(z') + t_obs < S_P − 1e-9`` — its distinct bin intervals
    ``d_k``:

        m_z' = Σ_{P ⊆ U} Π_{k ∈ U∖P, worth trying} (1 + d_k)

    Arguments as in :func:`~pacs.doors.batch.search_batch_numba`; equal to its count
    (tested); one node counted as :func:`count_nodes` counts each of many.
    """
    return int(_count_one(succ, u, status, off, cnt, tab.codes, tab.ab, tab.dt, tab.fb, tab.t_obs))
