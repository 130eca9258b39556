"""Batched kernels of the doors world's one-step search: every successor in one call.

A one-step search of an OR node ``(x, B)`` evaluates *observe at z'* for every
successor ``z'``. :func:`search_batch_numba` does it in one compiled call
(Numba, ``nogil=True``): per successor, :func:`pacs.doors.merging.search_loop`
over the per-door outcome tables kept in one store of arrays (:class:`Tables`),
then ``Σ P·cost`` in outcome order and the option's cost ``|x z'|/v + t_obs +
Σ P·cost`` (s). The results come back stacked (:class:`Batch`), so the caller
builds Python objects only for the options it keeps.
:func:`search_batch_numpy` is the reference: one
:func:`pacs.doors.merging.search_numpy` call per successor, with the same
floating-point operations in the same order (tested identical).
:func:`best_tour_numba` is :func:`pacs.doors.model.best_tour` compiled;
:func:`running_sum` and :func:`fixed_parts` add a batch's terms in order, as a
loop over them would. The nodes such a search counts are counted without
costing any outcome in :mod:`pacs.doors.counting`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pacs.core.jit import njit
from pacs.core.legs import leg_seconds, share_seconds
from pacs.doors.merging import Geometry, Merged, arrays_equal, search_loop, search_numpy
from pacs.doors.scenario import TIME_TOL

__all__ = [
    "Batch",
    "Tables",
    "best_tour_numba",
    "search_batch_numba",
    "search_batch_numpy",
]


@dataclass(frozen=True, slots=True)
class Tables:
    """Everything the batched search reads, as arrays (s, cm).

    Attributes:
        codes, probs, ab: the per-door outcome tables, every table's rows one after
            another: codes (−2, −1, bins), probabilities, bin intervals (cm, NaN
            for decided outcomes).
        dt: ``door_k(z)`` (s), ``(n, K)``; fb: ``fallback(z)`` (s), ``(n,)``.
        dzg: ``|z G_k|`` (cm), ``(n, K)``; dgg, dt_g, fb_g, length, v, accel, t_obs,
            w_r: as in :class:`Geometry`.
    """

    codes: NDArray[np.int64]
    probs: NDArray[np.float64]
    ab: NDArray[np.float64]
    dt: NDArray[np.float64]
    fb: NDArray[np.float64]
    dzg: NDArray[np.float64]
    dgg: NDArray[np.float64]
    dt_g: NDArray[np.float64]
    fb_g: NDArray[np.float64]
    length: NDArray[np.float64]
    v: float
    accel: float
    t_obs: float
    w_r: float

    def geometry(self, z: int) -> Geometry:
        """The :class:`Geometry` of point ``z``."""
        return Geometry(
            self.dt[z].copy(),
            float(self.fb[z]),
            self.dzg[z].copy(),
            self.dgg,
            self.dt_g,
            self.fb_g,
            self.length,
            self.v,
            self.accel,
            self.t_obs,
            self.w_r,
        )


@dataclass(frozen=True, slots=True)
class Batch:
    """The *observe at z'* options of one OR node: costs and merged outcomes, stacked.

    Option ``j``'s merged outcomes are the rows ``start[j]:start[j + 1]``.

    Attributes:
        points: the successors, ``(m,)``; cost: each option's cost (s).
        start: row offsets, ``(m + 1,)``.
        key: per merged outcome, the first member's code per door of ``U``.
        prob, state, a, b, decided, mcost, lower: as in :class:`Merged` (``mcost``
            is its ``cost``).
    """

    points: NDArray[np.int64]
    cost: NDArray[np.float64]
    start: NDArray[np.int64]
    key: NDArray[np.int64]
    prob: NDArray[np.float64]
    state: NDArray[np.int64]
    a: NDArray[np.float64]
    b: NDArray[np.float64]
    decided: NDArray[np.bool_]
    mcost: NDArray[np.float64]
    lower: NDArray[np.float64]

    def merged(self, j: int) -> Merged:
        """Option ``j``'s merged outcomes (``combo`` holds the key codes)."""
        r = slice(int(self.start[j]), int(self.start[j + 1]))
        return Merged(
            self.key[r],
            self.prob[r],
            self.state[r],
            self.a[r],
            self.b[r],
            self.decided[r],
            self.mcost[r],
            self.lower[r],
        )

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Batch):
            return NotImplemented
        return arrays_equal(self, other)

    __hash__ = None  # type: ignore[assignment]


@njit(cache=True, nogil=True)
def _grow2(x: Any, n: int) -> Any:
    out = np.empty((n, x.shape[1]), dtype=x.dtype)
    out[: x.shape[0]] = x
    return out


@njit(cache=True, nogil=True)
def _grow1(x: Any, n: int) -> Any:
    out = np.empty(n, dtype=x.dtype)
    out[: x.shape[0]] = x
    return out


@njit(cache=True, nogil=True)
def _batch_loop(  # the batched Numba kernel: arrays as described in search_batch_numba
    succ: Any,
    dx: Any,
    u: Any,
    status: Any,
    tours: Any,
    off: Any,
    cnt: Any,
    codes: Any,
    probs: Any,
    ab: Any,
    dt: Any,
    fb: Any,
    dzg: Any,
    dgg: Any,
    dt_g: Any,
    fb_g: Any,
    length: Any,
    v: Any,
    accel: Any,
    t_obs: Any,
    w_r: Any,
) -> Any:
    ns = succ.shape[0]
    nu = u.shape[0]
    start = np.zeros(ns + 1, dtype=np.int64)
    ocost = np.zeros(ns)
    cap = 256
    key = np.empty((cap, nu), dtype=np.int64)
    prob = np.empty(cap)
    st = np.empty((cap, nu), dtype=np.int64)
    sa = np.empty((cap, nu))
    sb = np.empty((cap, nu))
    dec = np.empty(cap, dtype=np.bool_)
    cst = np.empty(cap)
    low = np.empty(cap)
    lb = np.empty(nu, dtype=np.int64)
    n = 0
    for j in range(ns):
        z = succ[j]
        # u sorted by door_k(z), ties by index (u is ascending: a stable insertion sort)
        for i in range(nu):
            lb[i] = u[i]
        for i in range(1, nu):
            kk = lb[i]
            t = dt[z, kk]
            m = i - 1
            while m >= 0 and dt[z, lb[m]] > t:
                lb[m + 1] = lb[m]
                m -= 1
            lb[m + 1] = kk
        g_combo, g_prob, g_st, g_a, g_b, g_dec, g_cost, g_low = search_loop(
            u,
            codes,
            probs,
            ab,
            off[j],
            cnt[j],
            status,
            dt[z],
            fb[z],
            dzg[z],
            dgg,
            dt_g,
            fb_g,
            length,
            v,
            accel,
            t_obs,
            w_r,
            tours,
            lb,
        )
        ng = g_prob.shape[0]
        expected = 0.0
        for g in range(ng):
            expected += g_prob[g] * g_cost[g]
        ocost[j] = leg_seconds(dx[j], v, accel) + t_obs + expected
        if n + ng > cap:
            while n + ng > cap:
                cap *= 2
            key = _grow2(key, cap)
            st = _grow2(st, cap)
            sa = _grow2(sa, cap)
            sb = _grow2(sb, cap)
            prob = _grow1(prob, cap)
            dec = _grow1(dec, cap)
            cst = _grow1(cst, cap)
            low = _grow1(low, cap)
        for g in range(ng):
            for i in range(nu):
                key[n + g, i] = codes[off[j, i] + g_combo[g, i]]
                st[n + g, i] = g_st[g, i]
                sa[n + g, i] = g_a[g, i]
                sb[n + g, i] = g_b[g, i]
            prob[n + g] = g_prob[g]
            dec[n + g] = g_dec[g]
            cst[n + g] = g_cost[g]
            low[n + g] = g_low[g]
        n += ng
        start[j + 1] = n
    return (
        ocost,
        start,
        key[:n].copy(),
        prob[:n].copy(),
        st[:n].copy(),
        sa[:n].copy(),
        sb[:n].copy(),
        dec[:n].copy(),
        cst[:n].copy(),
        low[:n].copy(),
    )


def search_batch_numba(
    succ: NDArray[np.int64],
    dx: NDArray[np.float64],
    u: NDArray[np.int64],
    status: NDArray[np.int64],
    tours: NDArray[np.int64],
    off: NDArray[np.int64],
    cnt: NDArray[np.int64],
    tab: Tables,
) -> Batch:
    """Every *observe at z'* option of one OR node in one compiled call.

    Args:
        succ: the successors ``z'`` (point indices), ``(m,)``.
        dx: ``|x z'|`` (cm) per successor.
        u: the doors of ``U(B)`` (0-based, ascending).
        status: per door, 0 undecided, 1 passable, 2 ruled out (in ``B``).
        tours: :func:`~pacs.doors.tours.tour_table` of ``u``.
        off, cnt: per successor and door of ``u``, the first row of its outcome
            table in ``tab`` and its number of rows, ``(m, |U|)``.
        tab: the tables.
    """
    return Batch(
        succ,
        *_batch_loop(
            succ,
            dx,
            u,
            status,
            tours,
            off,
            cnt,
            tab.codes,
            tab.probs,
            tab.ab,
            tab.dt,
            tab.fb,
            tab.dzg,
            tab.dgg,
            tab.dt_g,
            tab.fb_g,
            tab.length,
            tab.v,
            tab.accel,
            tab.t_obs,
            tab.w_r,
        ),
    )


def search_batch_numpy(
    succ: NDArray[np.int64],
    dx: NDArray[np.float64],
    u: NDArray[np.int64],
    status: NDArray[np.int64],
    tours: NDArray[np.int64],
    off: NDArray[np.int64],
    cnt: NDArray[np.int64],
    tab: Tables,
) -> Batch:
    """:func:`search_batch_numba` as one :func:`search_numpy` call per successor (the reference)."""
    ul = u.tolist()
    parts: list[Merged] = []
    costs: list[float] = []
    for j, z in enumerate(succ.tolist()):
        geo = tab.geometry(z)
        lb_order = np.array(sorted(ul, key=lambda k: (geo.dt_z[k], k)), dtype=np.int64)
        rows = [np.arange(o, o + c) for o, c in zip(off[j].tolist(), cnt[j].tolist(), strict=True)]
        idx = np.concatenate(rows)
        codes, probs, ab = tab.codes[idx], tab.probs[idx], tab.ab[idx]
        m = search_numpy(u, codes, probs, ab, cnt[j], status, geo, tours, lb_order)
        base = np.cumsum(cnt[j]) - cnt[j]
        m = Merged(
            codes[m.combo + base[None, :]], m.prob, m.state, m.a, m.b, m.decided, m.cost, m.lower
        )
        expected = 0.0
        for p, c in zip(m.prob.tolist(), m.cost.tolist(), strict=True):
            expected += p * c
        costs.append(float(dx[j]) / tab.v + tab.t_obs + expected)
        parts.append(m)
    nu = len(ul)
    start = np.zeros(len(parts) + 1, dtype=np.int64)
    start[1:] = np.cumsum([len(m.prob) for m in parts])

    def cat(field: str, shape: tuple[int, ...], dtype: type) -> NDArray[Any]:
        if not parts:
            return np.zeros(shape, dtype=dtype)
        return np.concatenate([getattr(m, field) for m in parts]).astype(dtype)

    return Batch(
        succ,
        np.array(costs, dtype=np.float64),
        start,
        cat("combo", (0, nu), np.int64),
        cat("prob", (0,), np.float64),
        cat("state", (0, nu), np.int64),
        cat("a", (0, nu), np.float64),
        cat("b", (0, nu), np.float64),
        cat("decided", (0,), np.bool_),
        cat("cost", (0,), np.float64),
        cat("lower", (0,), np.float64),
    )


@njit(cache=True, nogil=True)
def _best_tour(  # the Numba kernel of best_tour_numba
    dxg: Any,
    pi: Any,
    status: Any,
    tours: Any,
    dgg: Any,
    dt_g: Any,
    fb_g: Any,
    length: Any,
    v: Any,
    accel: Any,
    t_obs: Any,
) -> Any:
    nk = status.shape[0]
    best = np.inf
    which = -1
    for t in range(tours.shape[0]):
        cc = 0.0
        r = 1.0
        prev = -1
        for j in range(tours.shape[1]):
            k = tours[t, j]
            if k < 0:
                break
            dd = dxg[k] if prev < 0 else dgg[prev, k]
            gain = share_seconds(pi[k], length[k], v, accel)
            cc = cc + r * (leg_seconds(dd, v, accel) + t_obs + gain)
            r = r * (1.0 - pi[k])
            prev = k
        if prev < 0:
            continue
        s_end = fb_g[prev]
        for k in range(nk):
            if status[k] == 1 and dt_g[prev, k] < s_end:
                s_end = dt_g[prev, k]
        cc = cc + r * s_end
        if cc < best - TIME_TOL:
            best = cc
            which = t
    return best, which


def best_tour_numba(
    dxg: NDArray[np.float64],
    pi: NDArray[np.float64],
    status: NDArray[np.int64],
    tours: NDArray[np.int64],
    tab: Tables,
) -> tuple[float, tuple[int, ...]]:
    """``T_tour(x, B)`` (s) and the best tour, as :func:`pacs.doors.model.best_tour` (compiled).

    Args:
        dxg: ``|x G_k|`` (cm) per door.
        pi: ``π_k`` per door (read for the doors of ``U`` only).
        status: per door, 0 undecided, 1 passable, 2 ruled out.
        tours: :func:`~pacs.doors.tours.tour_table` of ``U`` (its order is the tie rule).
        tab: the tables (door-point geometry).
    """
    best, which = _best_tour(
        dxg, pi, status, tours, tab.dgg, tab.dt_g, tab.fb_g, tab.length, tab.v, tab.accel, tab.t_obs
    )
    if which < 0:
        return float(best), ()
    row = tours[which]
    return float(best), tuple(int(k) for k in row[row >= 0])


@njit(cache=True, nogil=True)
def _running(start: Any, a: Any, b: Any, weighted: Any) -> Any:
    total = start
    for i in range(a.shape[0]):
        total += a[i] * b[i] if weighted else a[i]
    return total


def running_sum(
    start: float, a: NDArray[np.float64], b: NDArray[np.float64] | None = None
) -> float:
    """``start + Σ_i a_i`` (or ``+ Σ_i a_i·b_i``), added in order, one term at a time.

    The sum a Python loop over the terms makes, to the last bit (NumPy's own
    sums add in pairs).
    """
    if b is None:
        return float(_running(float(start), a, a, False))
    return float(_running(float(start), a, b, True))


@njit(cache=True, nogil=True)
def _fixed_parts(start: Any, prob: Any, cost: Any, decided: Any, first: Any) -> Any:
    out = np.empty(start.shape[0] - 1)
    for j in range(start.shape[0] - 1):
        total = first[j]
        for g in range(start[j], start[j + 1]):
            if decided[g]:
                total += prob[g] * cost[g]
        out[j] = total
    return out


def fixed_parts(
    start: NDArray[np.int64],
    prob: NDArray[np.float64],
    cost: NDArray[np.float64],
    decided: NDArray[np.bool_],
    first: NDArray[np.float64],
) -> NDArray[np.float64]:
    """Per option ``j``, ``first_j + Σ P·cost`` over its decided outcomes, added in order.

    Args:
        start: row offsets of the options' merged outcomes, ``(m + 1,)``.
        prob, cost, decided: per merged outcome (s for the cost).
        first: per option, the sum's first term (s).
    """
    return np.asarray(_fixed_parts(start, prob, cost, decided, first))
