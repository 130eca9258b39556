"""Compiled kernel of the per-door outcome store (doors spec §3).

The one-step search reads per-door outcome tables — the outcomes of observing
one door under one belief interval from one point — from a store of arrays
(:class:`~pacs.doors.search.Searcher`). :func:`door_rows` computes a door's
tables at many points in one compiled call, with the floating-point operations
of :func:`pacs.sensing.outcomes` (tested equal). The nodes a search of them
counts are counted in :mod:`pacs.doors.counting`.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from pacs.core.jit import njit
from pacs.sensing import BIN_DROP, BIN_SLACK

__all__ = ["door_rows"]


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
