"""Merged joint outcomes of one observation and their costs (doors spec §4).

For one successor ``z`` of an OR node ``(x, B)``, the joint outcomes are the
product of the per-door outcome tables of the doors of ``U(B)`` (spec §4),
enumerated in lexicographic order of their code tuples (each table sorted by
code). The kernels compute, for each one,

* its probability, the product of the per-door probabilities in door order;
* its normalised belief's signature: per door of ``U``, *ruled out*
  (impassable, or a bin no longer worth trying at ``z``: ``door_k(z) + t_obs ≥
  S(z, B') − 1e-9``), *passable*, or the bin's interval ``[a, b]`` (cm);

merge equal signatures (exact float comparison; the first member gives the key
and the order, probabilities are added in enumeration order; a door's entry is
one of its table's classes, :func:`~pacs.doors.rules.bin_classes`, so a
combination finds its merged outcome by the mixed-radix slot of its classes, in
constant time), and cost every merged outcome: ``S(z, B')`` (s) when decided,
else the tentative ``T(z, B') = min(S(z, B'), T_tour(z, B'))`` and the lower
bound ``LB(z, B')`` (spec §4), with the tours taken from a table of every tour
of ``U(B)`` (:func:`~pacs.doors.tours.tour_table`) restricted to the doors
still undecided.

:func:`search_numba` (Numba, ``nogil=True`` so that threads can search in
parallel) and :func:`search_numpy` (array passes) do the same floating-point
operations in the same order and give identical results (tested);
:mod:`pacs.doors.batch` runs :func:`search_loop` for every successor of a node
in one compiled call. Without Numba (:data:`pacs.core.jit.AVAILABLE` false)
the "compiled" function runs as Python.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pacs.core.jit import njit
from pacs.core.legs import LegTime, leg_seconds, share_seconds
from pacs.doors.rules import S_BIN, S_OUT, S_PASS, bin_classes, safe_time
from pacs.doors.scenario import TIME_TOL
from pacs.doors.tours import tour_links

__all__ = ["Geometry", "Merged", "arrays_equal", "search_loop", "search_numba", "search_numpy"]


def arrays_equal(a: Any, b: Any) -> bool:
    """Whether two records of arrays (:class:`Merged`, a batch of them) are equal, NaN to NaN."""
    return all(np.array_equal(getattr(a, f), getattr(b, f), equal_nan=True) for f in a.__slots__)


@dataclass(frozen=True, slots=True)
class Geometry:
    """Route data of one successor ``z`` and of the door points (s, cm).

    Attributes:
        dt_z: ``door_k(z)`` (s) per door; fb_z: ``fallback(z)`` (s).
        dz: ``|z G_k|`` (cm); dgg: ``|G_j G_k|`` (cm), ``(K, K)``.
        dt_g: ``door_k(G_j)`` (s), ``(K, K)``; fb_g: ``fallback(G_j)`` (s).
        length: ``ℓ_k`` (cm); v: speed (cm/s); accel: its limit ``a`` (cm/s², ``inf``:
            the paper's robot; a leg of ``d`` takes ``T(d)``, spec §2); t_obs (s); w_r (cm).
    """

    dt_z: NDArray[np.float64]
    fb_z: float
    dz: NDArray[np.float64]
    dgg: NDArray[np.float64]
    dt_g: NDArray[np.float64]
    fb_g: NDArray[np.float64]
    length: NDArray[np.float64]
    v: float
    accel: float
    t_obs: float
    w_r: float


@dataclass(frozen=True, slots=True)
class Merged:
    """Merged joint outcomes of one observation, in order of their first members.

    Attributes:
        combo: per door of ``U``, the first member's row in its table (the search
            replaces it by the code: the key), ``(n, |U|)``.
        prob: merged probabilities.
        state, a, b: the normalised signature per door of ``U`` (``(n, |U|)``).
        decided: whether ``U(B')`` is empty.
        cost: ``S(z, B')`` if decided, else ``T(z, B')`` (s).
        lower: ``LB(z, B')`` (s), ``cost`` when decided.
    """

    combo: NDArray[np.int64]
    prob: NDArray[np.float64]
    state: NDArray[np.int64]
    a: NDArray[np.float64]
    b: NDArray[np.float64]
    decided: NDArray[np.bool_]
    cost: NDArray[np.float64]
    lower: NDArray[np.float64]

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Merged):
            return NotImplemented
        return arrays_equal(self, other)

    __hash__ = None  # type: ignore[assignment]


@njit(cache=True, nogil=True)
def search_loop(  # the Numba kernel: arrays as described in search_numba
    u: Any,
    codes: Any,
    probs: Any,
    ab: Any,
    base: Any,
    counts: Any,
    status: Any,
    dt_z: Any,
    fb_z: Any,
    dz: Any,
    dgg: Any,
    dt_g: Any,
    fb_g: Any,
    length: Any,
    v: Any,
    accel: Any,
    t_obs: Any,
    w_r: Any,
    tours: Any,
    lb_order: Any,
) -> Any:
    nu = u.shape[0]
    nk = status.shape[0]
    total = 1
    for i in range(nu):
        total *= counts[i]
    safe0 = safe_time(fb_z, dt_z, status)
    # A door's normalised entry has a class: 0 ruled out, 1 passable, 2 + c for
    # the c-th distinct bin interval of its table. Equal signatures are equal
    # class tuples, so a mixed-radix slot of the classes finds a combination's
    # merged outcome in O(1) (the first member's slot opens it).
    width = 0
    for i in range(nu):
        if counts[i] > width:
            width = counts[i]
    cls = np.zeros((nu, width), dtype=np.int64)
    stride = np.ones(nu, dtype=np.int64)
    radix = np.zeros(nu, dtype=np.int64)
    for i in range(nu):
        radix[i] = bin_classes(codes, ab, base[i], counts[i], cls[i])
    for i in range(nu - 2, -1, -1):
        stride[i] = stride[i + 1] * radix[i + 1]
    slots = np.full(stride[0] * radix[0] if nu > 0 else 1, -1, dtype=np.int64)
    st = np.empty((total, nu), dtype=np.int64)  # rows written as merged outcomes open
    sa = np.empty((total, nu))
    sb = np.empty((total, nu))
    prob = np.empty(total)
    gcombo = np.empty((total, nu), dtype=np.int64)
    combo = np.zeros(nu, dtype=np.int64)
    # The combinations in lexicographic order, as an odometer: the running
    # product of the probabilities and the running safe time up to each door
    # are kept, so a combination recomputes them from its first changed door
    # only (the same operations, in door order).
    run_p = np.zeros(nu)
    run_safe = np.zeros(nu)
    tried = np.empty(nu)  # door_k(z) + t_obs
    for i in range(nu):
        tried[i] = dt_z[u[i]] + t_obs
    ng = 0
    changed = 0
    for _ in range(total):
        for i in range(changed, nu):
            row = base[i] + combo[i]
            run_p[i] = probs[row] if i == 0 else run_p[i - 1] * probs[row]
            s = safe0 if i == 0 else run_safe[i - 1]
            if codes[row] == -1 and dt_z[u[i]] < s:
                s = dt_z[u[i]]
            run_safe[i] = s
        p = run_p[nu - 1] if nu > 0 else 1.0
        # worth trying: door_k(z) + t_obs below it
        limit = (run_safe[nu - 1] if nu > 0 else safe0) - TIME_TOL
        slot = 0
        for i in range(nu):
            code = codes[base[i] + combo[i]]
            if code == -1:
                slot += stride[i]
            elif code != -2 and tried[i] < limit:
                slot += stride[i] * cls[i, combo[i]]
        found = slots[slot]
        if found >= 0:
            prob[found] = prob[found] + p
        else:
            slots[slot] = ng
            prob[ng] = p
            for i in range(nu):
                row = base[i] + combo[i]
                code = codes[row]
                gcombo[ng, i] = combo[i]
                st[ng, i] = 0
                sa[ng, i] = 0.0
                sb[ng, i] = 0.0
                if code == -1:
                    st[ng, i] = 1
                elif code != -2 and tried[i] < limit:
                    st[ng, i] = 2
                    sa[ng, i] = ab[row, 0]
                    sb[ng, i] = ab[row, 1]
            ng += 1
        changed = nu - 1  # the next combination: carry from the last door
        while changed >= 0:
            combo[changed] += 1
            if combo[changed] < counts[changed]:
                break
            combo[changed] = 0
            changed -= 1
    # costs of the merged outcomes
    pos = np.full(nk, -1, dtype=np.int64)  # door -> column in U
    for i in range(nu):
        pos[u[i]] = i
    parent, last, need = tour_links(tours, pos)
    nt = tours.shape[0]
    # the tours of each set of open columns, in table order
    n_masks = 1 << nu
    valid_start = np.zeros(n_masks + 1, dtype=np.int64)
    for m in range(n_masks):
        c = 0
        for t in range(nt):
            if not need[t] & ~m:
                c += 1
        valid_start[m + 1] = valid_start[m] + c
    valid = np.empty(valid_start[n_masks], dtype=np.int64)
    for m in range(n_masks):
        c = valid_start[m]
        for t in range(nt):
            if not need[t] & ~m:
                valid[c] = t
                c += 1
    leg = np.empty((nk, nk))  # T(|G_j G_k|) (s)
    for j in range(nk):
        for k in range(nk):
            leg[j, k] = leg_seconds(dgg[j, k], v, accel)
    t_cc = np.empty(nt)  # per tour, its cost before the safe route at its end (s)
    t_r = np.empty(nt)  # and the probability that every door of it fails
    dead = np.zeros(nt, dtype=np.bool_)  # no tour that extends it can lower the best
    s_end = np.zeros(nk)
    first = np.zeros(nk)  # per open door: the first leg of a tour from it (s)
    gain = np.zeros(nk)  # π_k T(ℓ_k) (s)
    fail = np.zeros(nk)  # 1 − π_k
    onward = np.zeros(nk)  # per open door, the least next leg of a tour from it (s)
    decided = np.zeros(ng, dtype=np.bool_)
    cost = np.zeros(ng)
    lower = np.zeros(ng)
    passable = np.zeros(nk, dtype=np.bool_)
    pi = np.zeros(nk)
    for g in range(ng):
        n_open = 0
        open_mask = 0
        bounded = t_obs >= 0.0  # and every π in [0, 1]: tour costs grow along a tour
        for k in range(nk):
            i = pos[k]
            if i >= 0:
                passable[k] = st[g, i] == 1
                if st[g, i] == 2:
                    n_open += 1
                    open_mask |= 1 << i
                    pi[k] = (sb[g, i] - w_r) / (sb[g, i] - sa[g, i])
                    if not (pi[k] >= 0.0 and pi[k] <= 1.0):
                        bounded = False
            else:
                passable[k] = status[k] == 1
        s_z = fb_z
        for k in range(nk):
            if passable[k] and dt_z[k] < s_z:
                s_z = dt_z[k]
        if n_open == 0:
            decided[g] = True
            cost[g] = s_z
            lower[g] = s_z
            continue
        for i in range(nu):  # per open door: its legs' parts, the safe route from it
            if open_mask >> i & 1:
                prev = u[i]
                gain[prev] = share_seconds(pi[prev], length[prev], v, accel)
                fail[prev] = 1.0 - pi[prev]
                first[prev] = leg_seconds(dz[prev], v, accel) + t_obs + gain[prev]
                s = fb_g[prev]
                for k in range(nk):
                    if passable[k] and dt_g[prev, k] < s:
                        s = dt_g[prev, k]
                s_end[prev] = s
        for i in range(nu):  # the least leg from each open door to another (s)
            if open_mask >> i & 1:
                prev = u[i]
                least = np.inf
                for j in range(nu):
                    if j != i and open_mask >> j & 1:
                        k = u[j]
                        step = leg[prev, k] + t_obs + gain[k]
                        if step < least:
                            least = step
                onward[prev] = least
        # Every tour of open doors, in table order: a tour's cost extends its
        # prefix's (the same operations as costing it from its first door:
        # ``cc + r·(|G_j G_k|/v + t_obs + π_k ℓ_k/v)``), and a tour whose
        # extensions all cost at least ``cc + r·(its least next leg) ≥ best − 1e-9``
        # ends them (costs only grow along a tour, and ``best`` only falls).
        best = np.inf
        for q in range(valid_start[open_mask], valid_start[open_mask + 1]):
            t = valid[q]
            par = parent[t]
            k = last[t]
            if par < 0:
                cc = 0.0 + 1.0 * first[k]
                r = 1.0 * fail[k]
            else:
                if dead[par]:
                    dead[t] = True
                    continue
                r = t_r[par]
                cc = t_cc[par] + r * (leg[last[par], k] + t_obs + gain[k])
                r = r * fail[k]
            t_cc[t] = cc
            t_r[t] = r
            dead[t] = bounded and cc + r * onward[k] >= best - TIME_TOL
            cc = cc + r * s_end[k]
            if cc < best - TIME_TOL:
                best = cc
        cost[g] = s_z if s_z <= best else best
        tot = 0.0
        r = 1.0
        for j in range(lb_order.shape[0]):
            k = lb_order[j]
            if st[g, pos[k]] == 2:
                tot += r * pi[k] * dt_z[k]
                r *= 1.0 - pi[k]
        lower[g] = tot + r * s_z
    return (
        gcombo[:ng].copy(),
        prob[:ng].copy(),
        st[:ng].copy(),
        sa[:ng].copy(),
        sb[:ng].copy(),
        decided,
        cost,
        lower,
    )


def search_numba(
    u: NDArray[np.int64],
    codes: NDArray[np.int64],
    probs: NDArray[np.float64],
    ab: NDArray[np.float64],
    counts: NDArray[np.int64],
    status: NDArray[np.int64],
    geo: Geometry,
    tours: NDArray[np.int64],
    lb_order: NDArray[np.int64],
) -> Merged:
    """Merged, costed joint outcomes of one observation (compiled).

    Args:
        u: the doors of ``U(B)`` (0-based, ascending).
        codes, probs, ab: the per-door outcome tables of ``u`` concatenated in
            door order: codes (−2, −1, bins), probabilities, bin intervals (cm).
        counts: outcomes per door of ``u``.
        status: per door, 0 undecided, 1 passable, 2 ruled out (in ``B``).
        geo: route data of ``z`` and of the door points.
        tours: :func:`~pacs.doors.tours.tour_table` of ``u``.
        lb_order: ``u`` sorted by ``door_k(z)``, ties by index.
    """
    base = (np.cumsum(counts) - counts).astype(np.int64)
    return Merged(
        *search_loop(
            u,
            codes,
            probs,
            ab,
            base,
            counts,
            status,
            geo.dt_z,
            geo.fb_z,
            geo.dz,
            geo.dgg,
            geo.dt_g,
            geo.fb_g,
            geo.length,
            geo.v,
            geo.accel,
            geo.t_obs,
            geo.w_r,
            tours,
            lb_order,
        )
    )


def search_numpy(
    u: NDArray[np.int64],
    codes: NDArray[np.int64],
    probs: NDArray[np.float64],
    ab: NDArray[np.float64],
    counts: NDArray[np.int64],
    status: NDArray[np.int64],
    geo: Geometry,
    tours: NDArray[np.int64],
    lb_order: NDArray[np.int64],
) -> Merged:
    """:func:`search_numba` in NumPy array passes, with identical results."""
    nu, nk = len(u), len(status)
    base = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)
    grids = np.meshgrid(*(np.arange(c) for c in counts), indexing="ij")
    combo = np.stack([g.ravel() for g in grids], axis=1).astype(np.int64)  # lexicographic
    rows = combo + base[None, :]
    p = probs[rows[:, 0]].copy()
    for i in range(1, nu):
        p = p * probs[rows[:, i]]
    safe0 = float(geo.fb_z)
    leg = LegTime(geo.v, geo.accel)
    for k in range(nk):
        if status[k] == 1 and geo.dt_z[k] < safe0:
            safe0 = float(geo.dt_z[k])
    c = codes[rows]
    dtu = geo.dt_z[u]
    safe = np.full(len(combo), safe0)
    for i in range(nu):
        safe = np.where((c[:, i] == -1) & (dtu[i] < safe), dtu[i], safe)
    worth = dtu[None, :] + geo.t_obs < safe[:, None] - TIME_TOL
    state = np.where(c == -1, S_PASS, np.where((c == -2) | ~worth, S_OUT, S_BIN))
    is_bin = state == S_BIN
    sa = np.where(is_bin, ab[rows, 0], 0.0)
    sb = np.where(is_bin, ab[rows, 1], 0.0)
    sig = np.concatenate([state.astype(np.float64), sa, sb], axis=1)
    _, first, inverse = np.unique(sig, axis=0, return_index=True, return_inverse=True)
    order = np.argsort(first, kind="stable")
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    group = rank[np.asarray(inverse).ravel()]
    prob = np.zeros(len(first))
    np.add.at(prob, group, p)  # unbuffered: added in enumeration order
    f = first[order]
    st, ga, gb = state[f].astype(np.int64), sa[f], sb[f]
    ng = len(f)
    # costs
    pos = np.full(nk, -1, dtype=np.int64)
    pos[u] = np.arange(nu)
    passable = np.zeros((ng, nk), dtype=bool)
    is_open = np.zeros((ng, nk), dtype=bool)
    pi = np.zeros((ng, nk))
    for k in range(nk):
        i = pos[k]
        if i >= 0:
            passable[:, k] = st[:, i] == S_PASS
            is_open[:, k] = st[:, i] == S_BIN
            with np.errstate(invalid="ignore", divide="ignore"):
                pi[:, k] = np.where(
                    is_open[:, k], (gb[:, i] - geo.w_r) / (gb[:, i] - ga[:, i]), 0.0
                )
        else:
            passable[:, k] = status[k] == 1
    s_z = np.full(ng, float(geo.fb_z))
    for k in range(nk):
        s_z = np.where(passable[:, k] & (geo.dt_z[k] < s_z), geo.dt_z[k], s_z)
    decided = np.asarray(~is_open.any(axis=1))
    best = np.full(ng, np.inf)
    for t in tours:
        doors = t[t >= 0]
        ok = is_open[:, doors].all(axis=1)
        cc = np.zeros(ng)
        r = np.ones(ng)
        prev = -1
        for k in doors:
            dd = geo.dz[k] if prev < 0 else geo.dgg[prev, k]
            if leg.ideal:
                gain = pi[:, k] * geo.length[k] / geo.v
            else:
                gain = pi[:, k] * leg(float(geo.length[k]))
            cc = cc + r * (leg(float(dd)) + geo.t_obs + gain)
            r = r * (1.0 - pi[:, k])
            prev = int(k)
        s_end = np.full(ng, float(geo.fb_g[prev]))
        for k in range(nk):
            s_end = np.where(passable[:, k] & (geo.dt_g[prev, k] < s_end), geo.dt_g[prev, k], s_end)
        cc = cc + r * s_end
        best = np.where(ok & (cc < best - TIME_TOL), cc, best)
    tent = np.where(s_z <= best, s_z, best)
    tot = np.zeros(ng)
    r = np.ones(ng)
    for k in lb_order:
        o = is_open[:, k]
        tot = np.where(o, tot + r * pi[:, k] * geo.dt_z[k], tot)
        r = np.where(o, r * (1.0 - pi[:, k]), r)
    lower = tot + r * s_z
    cost = np.where(decided, s_z, tent)
    lower = np.where(decided, s_z, lower)
    return Merged(combo[f], prob, st, ga, gb, decided, cost, lower)
