"""The gate world's observation lattice and the layouts of its one-step searches (model §4).

:class:`Lattice` holds the observation points of one scenario, their
successors, sensing errors ``e(z)`` and route times, and the :class:`Layout`
of a one-step search from each position: everything a search reads that does
not depend on the belief, cached. The batched one-step search over it is
:class:`~pacs.gate.search.SearchSpace`'s.

Costs are times (s); positions are in cm.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from pacs.core.geometry import (
    Point,
    in_triangle,
    lattice_in_triangle,
    lexsort_points,
    line_distance,
)
from pacs.gate.scenario import Scenario, validate
from pacs.sensing import BIN_SLACK

__all__ = ["ERROR_TOL", "LINE_TOL", "Lattice", "Layout", "ranges"]

#: Slack on the distance-to-line rule ``d(z) < d(x) − 1e-9`` (cm).
LINE_TOL = 1e-9
#: Slack on the re-observation rule ``e(z) ≤ γ·e(x) + 1e-12`` (cm).
ERROR_TOL = 1e-12


@dataclass(frozen=True, slots=True)
class Layout:
    """The fixed shape of a one-step search from one position.

    Everything that does not depend on the belief: the successors ``z`` in
    (x, y) order and, for each, the edges of its measurement bins. Element
    arrays have one entry per bin edge (``n_z + 1`` per successor, one for
    ``G``); pair arrays one per successor.
    """

    uid: int  # index in the search space's layout registry
    position: Point
    detour_cost: float  # detour(x) (s)
    pair_z: NDArray[np.intp]  # successor point indices
    pair_leg: NDArray[np.float64]  # T(|xz|) + t_obs (s), T(d) = d/v for the paper's robot
    pair_nel: NDArray[np.intp]  # elements per successor
    pair_is_gate: NDArray[np.bool_]  # exact observation (e = 0): G, or any point if k = 0
    max_bins: int  # most undecided bins of one successor (bounds a node's children)
    el_t: NDArray[np.float64]  # bin edge (cm); 0 for an exact point's element
    el_e: NDArray[np.float64]  # error half-width e(z) (cm); 1 for an exact point's element
    el_mid: NDArray[np.float64]  # midpoint of the bin that starts here (cm)
    el_bin: NDArray[np.intp]  # bin index j starting at this edge, -1 for the last edge
    el_c1: NDArray[np.float64]  # T(|zG|) + t_obs (s)

    @property
    def n_pairs(self) -> int:
        return len(self.pair_z)

    @property
    def n_elements(self) -> int:
        return len(self.el_t)


@dataclass(frozen=True, slots=True)
class _Global:
    """Every registered layout concatenated; offsets per layout (internal)."""

    el_off: NDArray[np.intp]
    pr_off: NDArray[np.intp]
    n_el: NDArray[np.intp]
    n_pr: NDArray[np.intp]
    detour: NDArray[np.float64]
    t: NDArray[np.float64]
    e: NDArray[np.float64]
    mid: NDArray[np.float64]
    bin: NDArray[np.intp]
    c1: NDArray[np.float64]
    pz: NDArray[np.intp]
    leg: NDArray[np.float64]
    nel: NDArray[np.intp]
    isg: NDArray[np.bool_]
    pair_el: NDArray[np.intp]


def ranges(starts: NDArray[np.intp], lengths: NDArray[np.intp]) -> NDArray[np.intp]:
    """Concatenation of ``arange(s, s + n)`` for each start ``s`` and length ``n``."""
    total = int(lengths.sum())
    if total == 0:
        return np.zeros(0, dtype=np.intp)
    ends = np.cumsum(lengths)
    shift = np.repeat(starts - (ends - lengths), lengths)
    return np.arange(total, dtype=np.intp) + shift


class Lattice:
    """Observation points, successors, errors, route times and layouts of one scenario (model §4).

    Built once per scenario; pure apart from caches. The scenario is validated
    first (a :class:`Scenario` built directly has not been), so its tables fit
    the memory limit.

    Args:
        scenario: the world and planner parameters.

    Raises:
        ScenarioError: an invalid scenario, or one whose tables would not fit.
    """

    def __init__(self, scenario: Scenario) -> None:
        validate(scenario)
        self.scenario = scenario
        s = scenario
        v = s.robot.max_speed
        self.w_r = s.robot.width
        self.v = v
        #: What a leg costs (model §6.4): ``d/v``, or the driving robot's ``T(d)``.
        self.leg = leg = s.robot.leg
        self.t_obs = s.sensor.observation_time
        self.k = s.sensor.error_coefficient
        self.gamma = s.planner.reobserve_ratio
        self.delta = s.planner.granularity
        self.gate = s.gate
        self.entrance = s.detour_entrance
        lattice = lattice_in_triangle(s.start, s.gate, s.detour_entrance, s.planner.grid_spacing)
        pts = [tuple(p) for p in lattice.tolist()]
        for extra in (s.gate, s.detour_entrance):
            if not any(abs(p[0] - extra[0]) <= 1e-9 and abs(p[1] - extra[1]) <= 1e-9 for p in pts):
                pts.append(extra)
        arr = np.array(pts, dtype=float)
        arr = arr[lexsort_points(arr)]
        self.points: NDArray[np.float64] = arr
        self.n_points = len(arr)
        self._index = {(float(x), float(y)): i for i, (x, y) in enumerate(arr.tolist())}
        self.gate_index = self.nearest_index(s.gate)
        self.entrance_index = self.nearest_index(s.detour_entrance)
        d_g = np.hypot(arr[:, 0] - s.gate[0], arr[:, 1] - s.gate[1])
        d_e = np.hypot(arr[:, 0] - s.detour_entrance[0], arr[:, 1] - s.detour_entrance[1])
        gd = math.dist(s.gate, s.destination)
        ge = math.dist(s.gate, s.detour_entrance)
        self.d_gate = d_g
        self.error = self.k * d_g * d_g
        self.error[self.gate_index] = 0.0
        self.line_dist = line_distance(s.gate, s.detour_entrance, arr)
        self.gate_cost = leg.route_many(d_g, gd)  # gate(z) = T(|zG|) + T(|GD|)
        self.detour_cost = leg.route_many(d_e, s.detour_length)  # detour(z) = T(|zE|) + T(L)
        self.c1 = leg.many(d_g) + self.t_obs  # T(|zG|) + t_obs
        self.gd_v = leg(gd)  # T(|GD|)
        self.gel_v = leg.route(ge, s.detour_length)  # T(|GE|) + T(L)
        # Optimistic gap T - LB = t_obs + (1 - P_pass)(T(|zG|) + T(|GE|) - T(|zE|)),
        # for the paper's robot (|zG| + |GE| - |zE|)/v.
        if leg.ideal:
            self.gap_slope = (d_g + ge - d_e) / v
        else:
            self.gap_slope = leg.many(d_g) + leg(ge) - leg.many(d_e)
        self.start_to_gate = math.dist(s.start, s.gate)
        self._layouts: dict[Point, Layout] = {}
        self._registry: list[Layout] = []
        self._glob: _Global | None = None
        self._edge_table()

    # -- points ------------------------------------------------------------
    def nearest_index(self, p: Point) -> int:
        """Index of the observation point at ``p`` (within 1e-9 cm), else -1."""
        i = self._index.get((float(p[0]), float(p[1])))
        if i is not None:
            return i
        d = np.hypot(self.points[:, 0] - p[0], self.points[:, 1] - p[1])
        j = int(np.argmin(d))
        return j if d[j] <= 1e-9 else -1

    def point(self, i: int) -> Point:
        return (float(self.points[i, 0]), float(self.points[i, 1]))

    def error_at(self, p: Point) -> float:
        """``e(p) = k·|pG|²`` (cm), exactly 0 at the gate."""
        i = self.nearest_index(p)
        if i >= 0:
            return float(self.error[i])
        d = math.dist(p, self.gate)
        return self.k * d * d

    def successors(self, p: Point) -> NDArray[np.intp]:
        """Successor point indices of position ``p`` in (x, y) order (model §4)."""
        pts = self.points
        i_self = self.nearest_index(p)
        d_x = float(line_distance(self.gate, self.entrance, p))
        e_x = self.error_at(p)
        if d_x <= LINE_TOL:
            ok = np.zeros(self.n_points, dtype=bool)
        else:
            ok = in_triangle(p, self.gate, self.entrance, pts)
            ok &= self.line_dist < d_x - LINE_TOL
            ok &= self.error <= self.gamma * e_x + ERROR_TOL
        ok[self.gate_index] = True
        if i_self >= 0:
            ok[i_self] = False
        return np.flatnonzero(ok)

    def layout(self, p: Point) -> Layout:
        """The (cached) one-step search layout of position ``p``."""
        key = (float(p[0]), float(p[1]))
        lay = self._layouts.get(key)
        if lay is None:
            lay = self._make_layout(key)
            self._layouts[key] = lay
            self._registry.append(lay)
            self._glob = None
        return lay

    def _edge_table(self) -> None:
        """Bin edges of every observation point as one flat table (vectorised)."""
        e = self.error
        n = np.maximum(1, np.ceil(2.0 * e / self.delta - BIN_SLACK)).astype(np.intp)
        n_el = n + 1
        # Exact observations (e = 0: the gate, or every point of a perfect sensor)
        # have no undecided bins: one element, outcomes pass / impassable (model §3).
        exact = e <= 0.0
        exact[self.gate_index] = True
        self.exact = exact
        n_el[exact] = 1
        ptr = np.zeros(self.n_points + 1, dtype=np.intp)
        np.cumsum(n_el, out=ptr[1:])
        owner = np.repeat(np.arange(self.n_points), n_el)
        k = np.arange(ptr[-1]) - ptr[owner]
        width = 2.0 * e / n
        t = (self.w_r - e[owner]) + k * width[owner]
        last = ptr[1:] - 1
        t[last] = self.w_r + e
        mid = np.zeros_like(t)
        mid[:-1] = (t[:-1] + t[1:]) / 2.0
        binj = k.astype(np.intp)
        binj[last] = -1
        ee = e[owner].copy()
        g = ptr[:-1][exact]
        t[g], ee[g], mid[g] = 0.0, 1.0, 0.0
        mid[last] = 0.0
        self._tab_ptr = ptr
        self._tab_t, self._tab_e, self._tab_mid = t, ee, mid
        self._tab_bin, self._tab_c1 = binj, self.c1[owner]

    def _make_layout(self, p: Point) -> Layout:
        succ = self.successors(p)
        zs = self.points[succ]
        leg = self.leg.many(np.hypot(zs[:, 0] - p[0], zs[:, 1] - p[1])) + self.t_obs
        ptr = self._tab_ptr
        nel = (ptr[succ + 1] - ptr[succ]).astype(np.intp)
        idx = ranges(ptr[succ], nel)
        i = self.nearest_index(p)
        detour = (
            float(self.detour_cost[i])
            if i >= 0
            else self.leg.route(math.dist(p, self.entrance), self.scenario.detour_length)
        )
        return Layout(
            uid=len(self._registry),
            position=p,
            detour_cost=detour,
            pair_z=succ,
            pair_leg=leg,
            pair_nel=nel,
            pair_is_gate=self.exact[succ],
            max_bins=int(nel.max()) - 1 if len(nel) else 0,
            el_t=self._tab_t[idx],
            el_e=self._tab_e[idx],
            el_mid=self._tab_mid[idx],
            el_bin=self._tab_bin[idx],
            el_c1=self._tab_c1[idx],
        )

    def _global(self) -> _Global:
        """All layouts concatenated (rebuilt when a layout was added)."""
        if self._glob is None:
            reg = self._registry
            cat = np.concatenate
            n_el = np.array([u.n_elements for u in reg], dtype=np.intp)
            n_pr = np.array([u.n_pairs for u in reg], dtype=np.intp)
            nel = cat([u.pair_nel for u in reg]).astype(np.intp)
            self._glob = _Global(
                el_off=(np.cumsum(n_el) - n_el).astype(np.intp),
                pr_off=(np.cumsum(n_pr) - n_pr).astype(np.intp),
                n_el=n_el,
                n_pr=n_pr,
                detour=np.array([u.detour_cost for u in reg]),
                t=cat([u.el_t for u in reg]),
                e=cat([u.el_e for u in reg]),
                mid=cat([u.el_mid for u in reg]),
                bin=cat([u.el_bin for u in reg]).astype(np.intp),
                c1=cat([u.el_c1 for u in reg]),
                pz=cat([u.pair_z for u in reg]).astype(np.intp),
                leg=cat([u.pair_leg for u in reg]),
                nel=nel,
                isg=cat([u.pair_is_gate for u in reg]),
                pair_el=(np.cumsum(nel) - nel).astype(np.intp),
            )
        return self._glob
