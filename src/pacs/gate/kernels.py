"""Compiled kernel of the batched one-step search (Numba).

:meth:`pacs.gate.search.SearchSpace.search` evaluates, for every open node of an
iteration, every option at that node. In NumPy this is a few dozen passes over
flat arrays of about one element per searched node; this kernel makes one pass
and keeps each element in registers, which measured about 4× faster on the
``miura-shirai-fine`` benchmark (see ``benchmarks/bench_planner.py``). The
formulas are those of the NumPy path, in the same order, and a test checks that
both give identical choices, counts and children.

Without Numba (:data:`pacs.core.jit.AVAILABLE` false) the planner uses NumPy;
:mod:`pacs.core.jit` also handles a missing Numba cache directory.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from pacs.core.jit import AVAILABLE, njit

__all__ = ["AVAILABLE", "chosen_children", "search_nodes", "search_nodes_pruned", "warm_up"]


@njit(cache=True, nogil=True)
def _edge_cdf(t: float, a: float, b: float, e: float) -> float:
    s1 = t - a
    s2 = t - b
    inv4e = 0.25 / e
    if s1 >= e:
        p1 = s1
    else:
        u = s1 + e
        p1 = u * u * inv4e if u > 0.0 else 0.0
    if s2 >= e:
        p2 = s2
    else:
        u = s2 + e
        p2 = u * u * inv4e if u > 0.0 else 0.0
    return (p1 - p2) / (b - a)


@njit(cache=True, nogil=True, inline="always")
def _posterior(
    mid: float, e: float, a: float, b: float, c1: float, w_r: float, gel_v: float, gd_v: float
) -> tuple[float, float, float]:
    """Posterior ``I_j = [max(a, m_j − e), min(b, m_j + e)]`` and its tentative cost ``T``."""
    lo = max(a, mid - e)
    hi = min(b, mid + e)
    pp = (hi - w_r) / (hi - lo)
    return lo, hi, c1 + gel_v - pp * (gel_v - gd_v)


@njit(cache=True, nogil=True, inline="always")
def _option(
    q: int, ai: float, bi: float,
    g_t: Any, g_e: Any, g_mid: Any, g_c1: Any, g_pz: Any, g_leg: Any, g_nel: Any, g_isg: Any,
    pair_el: Any, det_cost: Any, gate_cost: Any,
    w_r: float, gel_v: float, gd_v: float, drop: float,
) -> tuple[float, float, float, float, int]:  # fmt: skip
    """Cost, fixed part, ``P_impassable``, ``P_pass`` and kept bins of option (pair) ``q``."""
    z = g_pz[q]
    nel = g_nel[q]
    e0 = pair_el[q]
    if g_isg[q]:
        pp = (bi - w_r) / (bi - ai)
        pp = min(1.0, max(0.0, pp))
        pimp = 1.0 - pp
        ppass = pp
        child = 0.0
        nk = 0
    else:
        e = g_e[e0]
        f_prev = _edge_cdf(g_t[e0], ai, bi, e)
        pimp = f_prev
        child = 0.0
        nk = 0
        for k in range(e0 + 1, e0 + nel):
            f = _edge_cdf(g_t[k], ai, bi, e)
            p = f - f_prev
            if p > drop:
                _, _, tent = _posterior(g_mid[k - 1], e, ai, bi, g_c1[k - 1], w_r, gel_v, gd_v)
                child += p * tent
                nk += 1
            f_prev = f
        ppass = 1.0 - f_prev
    fixed = g_leg[q] + pimp * det_cost[z] + ppass * gate_cost[z]
    return fixed + child, fixed, pimp, ppass, nk


@njit(cache=True, nogil=True, inline="always")
def _lower(
    q: int, ai: float, bi: float, g_t: Any, g_e: Any, g_pz: Any, g_leg: Any, g_isg: Any,
    pair_el: Any, det_cost: Any, floor: Any, w_r: float, keep: float,
) -> float:  # fmt: skip
    """Bound of option ``q`` (model §5): ``(leg + P_imp·detour(z) + (1 − P_imp)·floor(z))·keep``."""
    z = g_pz[q]
    if g_isg[q]:
        pp = (bi - w_r) / (bi - ai)
        pimp = 1.0 - min(1.0, max(0.0, pp))
    else:
        e0 = pair_el[q]
        pimp = _edge_cdf(g_t[e0], ai, bi, g_e[e0])
    return (g_leg[q] + pimp * det_cost[z] + (1.0 - pimp) * floor[z]) * keep


@njit(cache=True, nogil=True)
def search_nodes(
    lid: Any, a: Any, b: Any,
    el_off: Any, pr_off: Any, n_pr: Any, detour: Any,
    g_t: Any, g_e: Any, g_mid: Any, g_c1: Any,
    g_pz: Any, g_leg: Any, g_nel: Any, g_isg: Any,
    pair_el: Any, det_cost: Any, gate_cost: Any,
    w_r: float, gel_v: float, gd_v: float, drop: float, tie: float,
    out_count: Any, out_pair: Any, out_cost: Any, out_fixed: Any,
    out_pimp: Any, out_ppass: Any, out_nkid: Any,
) -> None:  # fmt: skip
    """Choose an option per node by the model §5 scan; write per-node results.

    ``out_pair`` receives the chosen pair index within the node's layout
    (``-1`` for *detour now*). The option's cost is written out here rather than
    called from :func:`_option` (which :func:`search_nodes_pruned` uses, as it
    costs the probe twice): through the call this kernel ran at about 24 M
    nodes/s on ``miura-shirai-fine`` against 36 M written out. The two must
    compute the same floats; the tests compare their choices, costs and counts.
    """
    m = lid.shape[0]
    for i in range(m):
        u = lid[i]
        ai = a[i]
        bi = b[i]
        best_cost = detour[u]
        best_pair = -1
        best_fixed = detour[u]
        best_pimp = 0.0
        best_ppass = 0.0
        best_nkid = 0
        count = 1
        p0 = pr_off[u]
        for q in range(p0, p0 + n_pr[u]):
            z = g_pz[q]
            nel = g_nel[q]
            e0 = pair_el[q]
            if g_isg[q]:
                pp = (bi - w_r) / (bi - ai)
                pp = min(1.0, max(0.0, pp))
                pimp = 1.0 - pp
                ppass = pp
                child = 0.0
                nk = 0
            else:
                e = g_e[e0]
                f_prev = _edge_cdf(g_t[e0], ai, bi, e)
                pimp = f_prev
                child = 0.0
                nk = 0
                for k in range(e0 + 1, e0 + nel):
                    f = _edge_cdf(g_t[k], ai, bi, e)
                    p = f - f_prev
                    if p > drop:
                        _, _, tent = _posterior(
                            g_mid[k - 1], e, ai, bi, g_c1[k - 1], w_r, gel_v, gd_v
                        )
                        child += p * tent
                        nk += 1
                    f_prev = f
                ppass = 1.0 - f_prev
            fixed = g_leg[q] + pimp * det_cost[z] + ppass * gate_cost[z]
            cost = fixed + child
            count += 3 + nk
            if cost < best_cost - tie:
                best_cost = cost
                best_pair = q - p0
                best_fixed = fixed
                best_pimp = pimp
                best_ppass = ppass
                best_nkid = nk
        out_count[i] = count
        out_pair[i] = best_pair
        out_cost[i] = best_cost
        out_fixed[i] = best_fixed
        out_pimp[i] = best_pimp
        out_ppass[i] = best_ppass
        out_nkid[i] = best_nkid


@njit(cache=True, nogil=True)
def search_nodes_pruned(
    lid: Any, a: Any, b: Any,
    el_off: Any, pr_off: Any, n_pr: Any, detour: Any,
    g_t: Any, g_e: Any, g_mid: Any, g_c1: Any,
    g_pz: Any, g_leg: Any, g_nel: Any, g_isg: Any,
    pair_el: Any, det_cost: Any, gate_cost: Any,
    w_r: float, gel_v: float, gd_v: float, drop: float, tie: float,
    out_count: Any, out_pair: Any, out_cost: Any, out_fixed: Any,
    out_pimp: Any, out_ppass: Any, out_nkid: Any,
    floor: Any, keep: float,
) -> None:  # fmt: skip
    """:func:`search_nodes` with bound pruning (model §5), ``keep = 1 − 1e-7``.

    Each option has the bound :func:`_lower`: the option of least bound
    (the probe) is costed first if its bound is below *detour now* less
    ``tie``, and an option is not costed (and counts no node) when its bound is
    at least the running best less ``tie``, or, after the probe in the scan
    order, at least the probe's cost.
    """
    m = lid.shape[0]
    for i in range(m):
        u = lid[i]
        ai = a[i]
        bi = b[i]
        best_cost = detour[u]
        best_pair = -1
        best_fixed = detour[u]
        best_pimp = 0.0
        best_ppass = 0.0
        best_nkid = 0
        count = 1
        p0 = pr_off[u]
        probe = -1
        probe_cost = np.inf
        if keep > 0.0:
            least = best_cost - tie
            for q in range(p0, p0 + n_pr[u]):
                low = _lower(
                    q, ai, bi, g_t, g_e, g_pz, g_leg, g_isg, pair_el, det_cost, floor, w_r, keep
                )
                if low < least:
                    least = low
                    probe = q
            if probe >= 0:
                probe_cost = _option(
                    probe, ai, bi, g_t, g_e, g_mid, g_c1, g_pz, g_leg, g_nel, g_isg,
                    pair_el, det_cost, gate_cost, w_r, gel_v, gd_v, drop,
                )[0]  # fmt: skip
        for q in range(p0, p0 + n_pr[u]):
            if keep > 0.0 and q != probe:
                low = _lower(
                    q, ai, bi, g_t, g_e, g_pz, g_leg, g_isg, pair_el, det_cost, floor, w_r, keep
                )
                if low >= best_cost - tie or (probe >= 0 and q > probe and low >= probe_cost):
                    continue
            cost, fixed, pimp, ppass, nk = _option(
                q, ai, bi, g_t, g_e, g_mid, g_c1, g_pz, g_leg, g_nel, g_isg,
                pair_el, det_cost, gate_cost, w_r, gel_v, gd_v, drop,
            )  # fmt: skip
            count += 3 + nk
            if cost < best_cost - tie:
                best_cost = cost
                best_pair = q - p0
                best_fixed = fixed
                best_pimp = pimp
                best_ppass = ppass
                best_nkid = nk
        out_count[i] = count
        out_pair[i] = best_pair
        out_cost[i] = best_cost
        out_fixed[i] = best_fixed
        out_pimp[i] = best_pimp
        out_ppass[i] = best_ppass
        out_nkid[i] = best_nkid


@njit(cache=True, nogil=True)
def chosen_children(
    lid: Any, a: Any, b: Any, pair: Any, child_ptr: Any,
    pr_off: Any, g_t: Any, g_e: Any, g_mid: Any, g_c1: Any, g_bin: Any, g_nel: Any,
    pair_el: Any, w_r: float, gel_v: float, gd_v: float, drop: float,
    out_p: Any, out_a: Any, out_b: Any, out_t: Any, out_bin: Any,
) -> None:  # fmt: skip
    """Undecided children (kept bins) of each node's chosen observation."""
    m = lid.shape[0]
    for i in range(m):
        if pair[i] < 0:
            continue
        q = pr_off[lid[i]] + pair[i]
        ai = a[i]
        bi = b[i]
        e0 = pair_el[q]
        nel = g_nel[q]
        if nel == 1:
            continue
        e = g_e[e0]
        j = child_ptr[i]
        f_prev = _edge_cdf(g_t[e0], ai, bi, e)
        for k in range(e0 + 1, e0 + nel):
            f = _edge_cdf(g_t[k], ai, bi, e)
            p = f - f_prev
            if p > drop:
                lo, hi, tent = _posterior(g_mid[k - 1], e, ai, bi, g_c1[k - 1], w_r, gel_v, gd_v)
                out_p[j] = p
                out_a[j] = lo
                out_b[j] = hi
                out_t[j] = tent
                out_bin[j] = g_bin[k - 1]
                j += 1
            f_prev = f


def warm_up() -> None:
    """Compile (or load from cache) the kernels on a tiny input."""
    if not AVAILABLE:
        return
    f = np.zeros(1)
    i = np.zeros(1, dtype=np.intp)
    bo = np.zeros(1, dtype=np.bool_)
    search_nodes(
        i, f + 40.0, f + 80.0, i, i, i, f, f, f + 1.0, f, f, i, f, i + 1, bo | True,
        i, f, f, 60.0, 1.0, 1.0, 1e-12, 1e-9, i.copy(), i.copy(), f.copy(), f.copy(),
        f.copy(), f.copy(), i.copy(),
    )  # fmt: skip
