"""Compiled kernels of the per-door outcome store (doors spec §3, §5).

The one-step search reads per-door outcome tables — the outcomes of observing
one door under one belief interval from one point — from a store of arrays
(:class:`~pacs.doors.search.Searcher`). :func:`door_rows` computes a door's
tables at many points in one compiled call, with the floating-point operations
of :func:`pacs.sensing.outcomes` (tested equal); :func:`count_nodes` counts the
nodes the one-step searches of many open nodes would search, as
:func:`~pacs.doors.batch.count_batch` does for one, without building their
beliefs.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from pacs.core.jit import njit
from pacs.doors.batch import merged_count
from pacs.doors.kernels import bin_classes
from pacs.sensing import BIN_DROP, BIN_SLACK

__all__ = ["count_nodes", "door_rows"]


@njit(cache=True, nogil=True)
def _phi(s: Any, e: Any) -> Any:  # pacs.sensing._phi of one value
    if s >= e:
        return s
    m = s + e if s + e > 0.0 else 0.0
    return m * m / (4.0 * e)


@njit(cache=True, nogil=True)
def _door_rows(a: Any, b: Any, errors: Any, w_r: Any, granularity: Any) -> Any:
    n_pts = errors.shape[0]
    nb = np.zeros(n_pts, dtype=np.int64)
    for i in range(n_pts):
        e = errors[i]
        if e > 0.0:
            nb[i] = max(1, int(np.ceil(2.0 * e / granularity - BIN_SLACK)))
    size = 2 * n_pts + int(nb.sum())
    cnt = np.zeros(n_pts, dtype=np.int64)
    codes = np.empty(size, dtype=np.int64)
    probs = np.empty(size)
    ab = np.full((size, 2), np.nan)
    r = 0
    for i in range(n_pts):
        e = errors[i]
        r0 = r
        codes[r], codes[r + 1] = -2, -1
        if e <= 0.0:  # Belief.p_pass
            if b <= a:
                pp = 1.0 if a > w_r else 0.0
            else:
                pp = min(1.0, max(0.0, (b - w_r) / (b - a)))
            probs[r], probs[r + 1] = 1.0 - pp, pp
            r += 2
        else:
            n = nb[i]
            width = 2.0 * e / n
            lo = w_r - e
            t = lo
            cdf = (_phi(t - a, e) - _phi(t - b, e)) / (b - a)
            probs[r] = cdf
            r += 2
            for j in range(n):
                t_next = w_r + e if j == n - 1 else lo + (j + 1) * width
                nxt = (_phi(t_next - a, e) - _phi(t_next - b, e)) / (b - a)
                p = nxt - cdf
                if p > BIN_DROP:
                    mid = (t + t_next) / 2.0
                    codes[r] = j
                    probs[r] = p
                    ab[r, 0] = max(a, mid - e)
                    ab[r, 1] = min(b, mid + e)
                    r += 1
                t, cdf = t_next, nxt
            probs[r0 + 1] = 1.0 - cdf
        cnt[i] = r - r0
    return cnt, codes[:r].copy(), probs[:r].copy(), ab[:r].copy()


def door_rows(
    a: float, b: float, errors: NDArray[np.float64], w_r: float, granularity: float
) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64], NDArray[np.float64]]:
    """Per-door outcome tables of an undecided door ``[a, b]`` seen with each error of ``errors``.

    :func:`pacs.doors.model.door_outcomes` (by :func:`pacs.sensing.outcomes`) at
    every error at once, compiled, with the same floating-point operations:
    per error ``e`` (cm) the rows *impassable* (code −2), *pass* (−1) and the
    kept bins ``j`` (probability above :data:`~pacs.sensing.BIN_DROP`, interval
    ``[max(a, m_j − e), min(b, m_j + e)]``), one table after another.

    Returns:
        Rows per error, then the rows' codes, probabilities and intervals (cm,
        NaN for the decided outcomes).
    """
    return _door_rows(float(a), float(b), errors, float(w_r), float(granularity))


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
        j = group[g]
        total = 2 + succ_start[j + 1] - succ_start[j]
        for q in range(succ_start[j], succ_start[j + 1]):
            z = succ[q]
            for i in range(nu):  # distinct bin intervals of door u[i]'s table at z, kept
                d = distinct_at[ids[i], z]
                if d < 0:
                    d = bin_classes(codes, ab, off[ids[i], z], cnt[ids[i], z], scratch) - 2
                    distinct_at[ids[i], z] = d
                distinct[i] = d
            total += merged_count(z, u[:nu], status[g], distinct[:nu], dt, fb, t_obs)
        out[g] = total
    return out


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
