"""The gate world's batched one-step search (model §4–5).

:class:`SearchSpace` is a scenario's observation lattice
(:class:`~pacs.gate.lattice.Lattice`: points, successors, sensing errors
``e(z)``, layouts) with the one-step searches and tentative costs over it; the
planner (:mod:`pacs.gate.planner`) asks it for one-step searches.

The hot path is :meth:`SearchSpace.search`: it evaluates the one-step searches
of a whole batch of open nodes as flat NumPy arrays (one element per predicted
measurement bin edge of every successor of every node), so the work per
iteration is a fixed number of whole-array operations.

Costs are expected times to the destination (s); positions are in cm.
"""

from __future__ import annotations

import itertools
import logging
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from pacs.gate import kernels
from pacs.gate.lattice import Lattice, Layout, ranges
from pacs.gate.scenario import Scenario
from pacs.sensing import BIN_DROP

#: Relative margin taken off the bound of bound pruning (model §5), for rounding.
BOUND_MARGIN = 1e-7

log = logging.getLogger(__name__)

#: An option must be cheaper than the current choice by more than this (s).
TIE_TOL = 1e-9
#: Largest number of flat elements evaluated in one chunk of a batch search.
CHUNK_ELEMENTS = 1 << 21

DETOUR = -1  # option index of "detour now"
OPEN = -2  # choice of a node that has not been expanded


@dataclass(frozen=True, slots=True)
class SearchResult:
    """One-step searches of a batch of ``m`` (position, belief) nodes.

    Attributes:
        count: nodes searched per node (model §5 counting).
        choice: chosen option per node: ``DETOUR`` or a successor point index.
        cost: cost ``g`` of the chosen option, tentative plans below (s).
        fixed: the part of ``cost`` that is not the children's tentative costs.
        p_impassable, p_pass: outcome probabilities of the chosen observation.
        child_ptr: CSR offsets of the chosen option's undecided children.
        child_p, child_a, child_b, child_t, child_bin: per child: probability
            ``P_j``, posterior ``[a, b]``, tentative cost ``T`` and bin index.
    """

    count: NDArray[np.int64]
    choice: NDArray[np.intp]
    cost: NDArray[np.float64]
    fixed: NDArray[np.float64]
    p_impassable: NDArray[np.float64]
    p_pass: NDArray[np.float64]
    child_ptr: NDArray[np.intp]
    child_p: NDArray[np.float64]
    child_a: NDArray[np.float64]
    child_b: NDArray[np.float64]
    child_t: NDArray[np.float64]
    child_bin: NDArray[np.intp]


@dataclass(frozen=True, slots=True)
class Options:
    """Every option of a batch of one-step searches (internal)."""

    node_pair_ptr: NDArray[np.intp]  # CSR: pairs of each node
    pair_z: NDArray[np.intp]
    pair_cost: NDArray[np.float64]
    pair_fixed: NDArray[np.float64]
    pair_pimp: NDArray[np.float64]
    pair_ppass: NDArray[np.float64]
    pair_count: NDArray[np.int64]
    pair_kid_ptr: NDArray[np.intp]  # CSR: kept bins of each pair
    kid_p: NDArray[np.float64]
    kid_a: NDArray[np.float64]
    kid_b: NDArray[np.float64]
    kid_t: NDArray[np.float64]
    kid_bin: NDArray[np.intp]
    detour: NDArray[np.float64]


def _layout_ids(layouts: list[Layout]) -> NDArray[np.intp]:
    """Registry indices of layouts (rows of :class:`_Global`)."""
    return np.fromiter((lay.uid for lay in layouts), dtype=np.intp, count=len(layouts))


class SearchSpace(Lattice):
    """The batched one-step search over a scenario's observation lattice (model §4–5).

    Built once per scenario; pure apart from caches. The points, successors,
    errors and layouts are the :class:`~pacs.gate.lattice.Lattice`'s.

    Args:
        scenario: the world and planner parameters.
        prune_by_bound: one-step searches skip the options a bound proves useless.

    Raises:
        ScenarioError: an invalid scenario, or one whose tables would not fit.
    """

    def __init__(self, scenario: Scenario, prune_by_bound: bool = False) -> None:
        super().__init__(scenario)
        self.use_kernel = kernels.AVAILABLE
        #: Bound pruning of one-step searches (model §5): the least route time from
        #: each point, ``min(gate(z), detour(z))`` (s), bounds every outcome's cost
        #: but *impassable*'s.
        self.prune = prune_by_bound
        self.route_floor = np.minimum(self.gate_cost, self.detour_cost)

    def options(
        self, layouts: list[Layout], a: NDArray[np.float64], b: NDArray[np.float64]
    ) -> Options:
        """Evaluate every option of one-step searches from ``(layouts[i], [a_i, b_i])``."""
        m = len(layouts)
        gl = self._global()
        lid = _layout_ids(layouts)
        el_off, pr_off = gl.el_off, gl.pr_off
        n_el = gl.n_el[lid]
        n_pr = gl.n_pr[lid]
        g_t, g_e, g_mid, g_bin, g_c1 = gl.t, gl.e, gl.mid, gl.bin, gl.c1
        g_pz, g_leg, g_nel, g_isg = gl.pz, gl.leg, gl.nel, gl.isg
        detour = gl.detour[lid]

        el = ranges(el_off[lid], n_el)
        pr = ranges(pr_off[lid], n_pr)
        node_of_el = np.repeat(np.arange(m), n_el)
        node_of_pr = np.repeat(np.arange(m), n_pr)
        t = g_t[el]
        e = g_e[el]
        an = a[node_of_el]
        bn = b[node_of_el]
        # Predictive CDF F(t) = (Φ(t − a) − Φ(t − b))/(b − a) at every bin edge.
        s1 = t - an
        s2 = t - bn
        inv4e = 0.25 / e
        phi1 = np.where(s1 >= e, s1, np.square(np.maximum(s1 + e, 0.0)) * inv4e)
        phi2 = np.where(s2 >= e, s2, np.square(np.maximum(s2 + e, 0.0)) * inv4e)
        cdf = (phi1 - phi2) / (bn - an)
        binj = g_bin[el]
        is_bin = binj >= 0
        p = np.zeros_like(cdf)
        p[:-1] = cdf[1:] - cdf[:-1]
        keep = is_bin & (p > BIN_DROP)
        mid = g_mid[el]
        lo = np.maximum(an, mid - e)
        hi = np.minimum(bn, mid + e)
        with np.errstate(invalid="ignore", divide="ignore"):
            pp = (hi - self.w_r) / (hi - lo)
        tent = g_c1[el] + self.gel_v - pp * (self.gel_v - self.gd_v)
        contrib = np.where(keep, p * tent, 0.0)

        nel = g_nel[pr]
        pstart = np.cumsum(nel) - nel  # pair starts in batch element space
        child_sum = np.add.reduceat(contrib, pstart)
        n_kept = np.add.reduceat(keep.astype(np.int64), pstart)
        pimp = cdf[pstart]
        ppass = 1.0 - cdf[pstart + nel - 1]
        isg = g_isg[pr]
        if isg.any():
            gi = np.flatnonzero(isg)
            ag, bg = a[node_of_pr[gi]], b[node_of_pr[gi]]
            ppg = np.clip((bg - self.w_r) / (bg - ag), 0.0, 1.0)
            ppass[gi] = ppg
            pimp[gi] = 1.0 - ppg
            child_sum[gi] = 0.0
            n_kept[gi] = 0
        z = g_pz[pr]
        fixed = g_leg[pr] + pimp * self.detour_cost[z] + ppass * self.gate_cost[z]
        cost = fixed + child_sum
        count = 3 + n_kept
        kid = np.flatnonzero(keep)
        kid_pair = np.repeat(np.arange(len(pr)), nel)[kid]
        kid_ptr = np.zeros(len(pr) + 1, dtype=np.intp)
        np.cumsum(np.bincount(kid_pair, minlength=len(pr)), out=kid_ptr[1:])
        node_ptr = np.zeros(m + 1, dtype=np.intp)
        np.cumsum(n_pr, out=node_ptr[1:])
        return Options(
            node_pair_ptr=node_ptr,
            pair_z=z,
            pair_cost=cost,
            pair_fixed=fixed,
            pair_pimp=pimp,
            pair_ppass=ppass,
            pair_count=count,
            pair_kid_ptr=kid_ptr,
            kid_p=p[kid],
            kid_a=lo[kid],
            kid_b=hi[kid],
            kid_t=tent[kid],
            kid_bin=binj[kid],
            detour=detour,
        )

    def search(
        self, layouts: list[Layout], a: NDArray[np.float64], b: NDArray[np.float64]
    ) -> SearchResult:
        """One-step searches from ``(layouts[i], [a_i, b_i])``, committed (model §5).

        Options are scanned in the order *detour now*, then successors in (x, y)
        order; a later option replaces the current one only if it is cheaper by
        more than ``TIE_TOL``. Batches are split into chunks of bounded size.
        """
        m = len(layouts)
        if m == 0:
            z = np.zeros(0)
            zi = np.zeros(0, dtype=np.intp)
            return SearchResult(
                np.zeros(0, dtype=np.int64), zi, z, z, z, z, np.zeros(1, dtype=np.intp),
                z, z, z, z, zi,
            )  # fmt: skip
        sizes = np.array([lay.n_elements for lay in layouts])
        bounds = [0]
        acc = 0
        for i, sz in enumerate(sizes.tolist()):
            if acc and acc + sz > CHUNK_ELEMENTS:
                bounds.append(i)
                acc = 0
            acc += sz
        bounds.append(m)
        parts = [
            self._search_chunk(layouts[lo:hi], a[lo:hi], b[lo:hi])
            for lo, hi in itertools.pairwise(bounds)
        ]
        if len(parts) == 1:
            return parts[0]
        ptr = [np.zeros(1, dtype=np.intp)]
        base = 0
        for part in parts:
            ptr.append(part.child_ptr[1:] + base)
            base += int(part.child_ptr[-1])
        cat = np.concatenate
        return SearchResult(
            count=cat([q.count for q in parts]),
            choice=cat([q.choice for q in parts]),
            cost=cat([q.cost for q in parts]),
            fixed=cat([q.fixed for q in parts]),
            p_impassable=cat([q.p_impassable for q in parts]),
            p_pass=cat([q.p_pass for q in parts]),
            child_ptr=cat(ptr),
            child_p=cat([q.child_p for q in parts]),
            child_a=cat([q.child_a for q in parts]),
            child_b=cat([q.child_b for q in parts]),
            child_t=cat([q.child_t for q in parts]),
            child_bin=cat([q.child_bin for q in parts]),
        )

    def _search_chunk(
        self, layouts: list[Layout], a: NDArray[np.float64], b: NDArray[np.float64]
    ) -> SearchResult:
        if self.use_kernel:
            return self._search_kernel(layouts, a, b)
        return self._search_numpy(layouts, a, b)

    def _search_kernel(
        self, layouts: list[Layout], a: NDArray[np.float64], b: NDArray[np.float64]
    ) -> SearchResult:
        """The compiled path: same formulas and scan as :meth:`_search_numpy`."""
        m = len(layouts)
        gl = self._global()
        lid = _layout_ids(layouts)
        a = np.ascontiguousarray(a, dtype=np.float64)
        b = np.ascontiguousarray(b, dtype=np.float64)
        count = np.empty(m, dtype=np.int64)
        pair = np.empty(m, dtype=np.intp)
        cost, fixed, pimp, ppass = (np.empty(m) for _ in range(4))
        nkid = np.empty(m, dtype=np.intp)
        consts = (self.w_r, self.gel_v, self.gd_v)
        args = (
            lid, a, b, gl.el_off, gl.pr_off, gl.n_pr, gl.detour,
            gl.t, gl.e, gl.mid, gl.c1, gl.pz, gl.leg, gl.nel, gl.isg, gl.pair_el,
            self.detour_cost, self.gate_cost, *consts, BIN_DROP, TIE_TOL,
            count, pair, cost, fixed, pimp, ppass, nkid,
        )  # fmt: skip
        if self.prune:  # a kernel of its own: the unpruned one keeps its tight loop
            kernels.search_nodes_pruned(*args, self.route_floor, 1.0 - BOUND_MARGIN)
        else:
            kernels.search_nodes(*args)
        child_ptr = np.zeros(m + 1, dtype=np.intp)
        np.cumsum(nkid, out=child_ptr[1:])
        k = int(child_ptr[-1])
        cp, ca, cb, ct = (np.empty(k) for _ in range(4))
        cbin = np.empty(k, dtype=np.intp)
        kernels.chosen_children(
            lid, a, b, pair, child_ptr, gl.pr_off, gl.t, gl.e, gl.mid, gl.c1, gl.bin,
            gl.nel, gl.pair_el, *consts, BIN_DROP, cp, ca, cb, ct, cbin,
        )  # fmt: skip
        obs = pair >= 0
        choice = np.where(obs, gl.pz[gl.pr_off[lid] + np.maximum(pair, 0)], DETOUR)
        return SearchResult(
            count=count,
            choice=choice.astype(np.intp),
            cost=cost,
            fixed=fixed,
            p_impassable=pimp,
            p_pass=ppass,
            child_ptr=child_ptr,
            child_p=cp,
            child_a=ca,
            child_b=cb,
            child_t=ct,
            child_bin=cbin,
        )

    def _search_numpy(
        self, layouts: list[Layout], a: NDArray[np.float64], b: NDArray[np.float64]
    ) -> SearchResult:
        """The NumPy path: whole-array evaluation of every option, then the scan."""
        o = self.options(layouts, a, b)
        m = len(layouts)
        ptr = o.node_pair_ptr
        starts = ptr[:-1]
        pmin = np.minimum.reduceat(o.pair_cost, starts)
        best = np.minimum(pmin, o.detour)
        rep = np.repeat(best, np.diff(ptr))
        near = np.add.reduceat((o.pair_cost <= rep + TIE_TOL).astype(np.int64), starts)
        near += o.detour <= best + TIE_TOL
        # Unique near-minimum: the scan ends on the minimum itself.
        first_min = np.full(m, -1, dtype=np.intp)
        eq = np.flatnonzero(o.pair_cost == np.repeat(pmin, np.diff(ptr)))
        node_of_pair = np.repeat(np.arange(m), np.diff(ptr))
        nodes_eq, first = np.unique(node_of_pair[eq], return_index=True)
        first_min[nodes_eq] = eq[first]
        chosen = np.where(o.detour <= pmin, -1, first_min)  # pair index or -1 for detour
        for i in np.flatnonzero(near > 1).tolist():
            cur_cost = o.detour[i]
            cur = -1
            for j in range(ptr[i], ptr[i + 1]):
                if o.pair_cost[j] < cur_cost - TIE_TOL:
                    cur_cost = o.pair_cost[j]
                    cur = j
            chosen[i] = cur
        if self.prune:
            count = 1 + self._pruned_counts(o, layouts)
        else:
            count = 1 + np.add.reduceat(o.pair_count, starts)
        obs = chosen >= 0
        q = np.where(obs, chosen, 0)
        choice = np.where(obs, o.pair_z[q], DETOUR)
        cost = np.where(obs, o.pair_cost[q], o.detour)
        fixed = np.where(obs, o.pair_fixed[q], o.detour)
        pimp = np.where(obs, o.pair_pimp[q], 0.0)
        ppass = np.where(obs, o.pair_ppass[q], 0.0)
        nk = np.where(obs, o.pair_kid_ptr[q + 1] - o.pair_kid_ptr[q], 0)
        kids = ranges(o.pair_kid_ptr[q], nk)
        child_ptr = np.zeros(m + 1, dtype=np.intp)
        np.cumsum(nk, out=child_ptr[1:])
        return SearchResult(
            count=count.astype(np.int64),
            choice=choice.astype(np.intp),
            cost=cost,
            fixed=fixed,
            p_impassable=pimp,
            p_pass=ppass,
            child_ptr=child_ptr,
            child_p=o.kid_p[kids],
            child_a=o.kid_a[kids],
            child_b=o.kid_b[kids],
            child_t=o.kid_t[kids],
            child_bin=o.kid_bin[kids],
        )

    def _pruned_counts(self, o: Options, layouts: list[Layout]) -> NDArray[np.int64]:
        """Nodes per search under bound pruning: the options the scan had to cost.

        With ``lower = (leg + P_imp·detour(z) + (1 − P_imp)·min(gate(z), detour(z)))·(1 − 1e-7)``
        (``P_imp`` the option's probability of *impassable*): the probe (least
        ``lower``, the first on ties, if below *detour now* less ``TIE_TOL``) is
        costed, and any other option unless ``lower`` is at least the running best
        less ``TIE_TOL`` when the scan reaches it, or, after the probe, at least
        the probe's cost (the compiled path skips exactly those; model §5).
        Options not costed would not have changed the running best, so the scan
        over all costs gives the same running bests.
        """
        ptr = o.node_pair_ptr
        z, pimp = o.pair_z, o.pair_pimp
        leg = np.concatenate([lay.pair_leg for lay in layouts])
        floor = self.route_floor[z]
        lower = (leg + pimp * self.detour_cost[z] + (1.0 - pimp) * floor) * (1.0 - BOUND_MARGIN)
        out = np.zeros(len(layouts), dtype=np.int64)
        costs, counts = o.pair_cost.tolist(), o.pair_count.tolist()
        low = lower.tolist()
        for i in range(len(layouts)):
            best = float(o.detour[i])
            lo, hi = int(ptr[i]), int(ptr[i + 1])
            probe, least = -1, best - TIE_TOL
            for j in range(lo, hi):
                if low[j] < least:
                    probe, least = j, low[j]
            probe_cost = costs[probe] if probe >= 0 else math.inf
            n = 0
            for j in range(lo, hi):
                if j != probe and (
                    low[j] >= best - TIE_TOL or (0 <= probe < j and low[j] >= probe_cost)
                ):
                    continue
                n += counts[j]
                if costs[j] < best - TIE_TOL:
                    best = costs[j]
            out[i] = n
        return out

    def tentative(self, z: int, a: float, b: float) -> float:
        """Tentative cost ``T(z, [a, b])`` (s): go to G, observe, gate or detour."""
        pp = (b - self.w_r) / (b - a)
        return float(self.c1[z] + self.gel_v - pp * (self.gel_v - self.gd_v))
