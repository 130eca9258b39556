"""The doors world's rules as pure functions (doors spec §2–4).

A planning belief is a tuple with one entry per door: :data:`PASSABLE`,
:data:`RULED_OUT`, or an undecided :class:`pacs.sensing.Belief` interval
``[a, b]`` (cm). Route times are in s, distances and errors in cm. Everything
here is plain Python on small values: the reference for the fast search of
:mod:`pacs.doors.search`, and what the robot uses on a real observation.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from enum import Enum

import numpy as np
from numpy.typing import NDArray

from pacs.core.geometry import Point, dist
from pacs.core.legs import leg_seconds, share_seconds
from pacs.doors.geometry import observation_points
from pacs.doors.scenario import TIME_TOL, DoorsScenario
from pacs.sensing import Belief, Status, classify, measurement_bin, outcomes

#: Slack (cm) of the successor rule on the error sums.
ERROR_TOL = 1e-12
#: Per-door outcome codes (spec §3): impassable, pass; a bin has its index ``j ≥ 0``.
IMPASSABLE, PASS = -2, -1
#: Route names: the fallback is −1, door ``k`` (0-based) is ``k``.
FALLBACK = -1


class DoorState(Enum):
    """Status of a decided door in a planning belief."""

    PASSABLE = "passable"
    RULED_OUT = "ruled out"


PASSABLE = DoorState.PASSABLE
RULED_OUT = DoorState.RULED_OUT
Entry = DoorState | Belief
JointBelief = tuple[Entry, ...]


def prior_belief(s: DoorsScenario) -> JointBelief:
    """Every door at its prior ``[a0_k, b0_k]`` (not normalised)."""
    return tuple(Belief(*s.prior(k)) for k in range(s.k))


def undecided(b: JointBelief) -> list[int]:
    """``U(B)``: indices of the undecided doors, ascending."""
    return [k for k, x in enumerate(b) if isinstance(x, Belief)]


def safe_route(s: DoorsScenario, p: Point, b: JointBelief) -> tuple[float, int]:
    """``S(p, B)`` (s) and its route (:data:`FALLBACK` or a door index).

    ``min(fallback(p), min_{k ∈ P(B)} door_k(p))``, scanned fallback first, then
    doors by index, switching only to a strictly smaller value.
    """
    cost, route = s.fallback_time(p), FALLBACK
    for k, x in enumerate(b):
        if x is PASSABLE:
            t = s.door_time(k, p)
            if t < cost:
                cost, route = t, k
    return cost, route


def normalise(s: DoorsScenario, p: Point, b: JointBelief) -> JointBelief:
    """Rule out every undecided door not worth trying at ``p``.

    Door ``k ∈ U(B)`` is worth trying when ``door_k(p) + t_obs < S(p, B) − 1e-9``.
    """
    safe, _ = safe_route(s, p, b)
    return tuple(
        RULED_OUT
        if isinstance(x, Belief) and not s.door_time(k, p) + s.observation_time < safe - TIME_TOL
        else x
        for k, x in enumerate(b)
    )


def p_pass(s: DoorsScenario, x: Belief) -> float:
    """``π = (b − w_r)/(b − a)`` of an undecided door."""
    return x.p_pass(s.robot_width)


@dataclass(frozen=True, slots=True)
class DoorOutcome:
    """One per-door outcome (spec §3): code, probability and resulting entry."""

    code: int
    probability: float
    entry: Entry


def door_outcomes(s: DoorsScenario, x: Belief, e: float) -> list[DoorOutcome]:
    """Per-door outcomes of observing an undecided door with error ``e`` (cm), by code.

    Reuses :func:`pacs.sensing.outcomes`: impassable (−2), pass (−1), kept bins.
    """
    o = outcomes(x, e, s.robot_width, s.granularity)
    out = [
        DoorOutcome(IMPASSABLE, o.p_impassable, RULED_OUT),
        DoorOutcome(PASS, o.p_pass, PASSABLE),
    ]
    for j, p, ab in zip(o.bins, o.p_bins, o.beliefs, strict=True):
        out.append(DoorOutcome(int(j), float(p), Belief(float(ab[0]), float(ab[1]))))
    return out


@dataclass(frozen=True, slots=True)
class JointOutcome:
    """A merged joint outcome of one observation (spec §4).

    Attributes:
        key: code tuple of its first member, one code per door of ``U(B)``.
        probability: sum of its members' probabilities.
        belief: the normalised belief after it.
        decided: whether ``U(belief)`` is empty (terminal, cost ``S(z, B')``).
    """

    key: tuple[int, ...]
    probability: float
    belief: JointBelief
    decided: bool


def joint_outcomes(s: DoorsScenario, z: Point, b: JointBelief) -> list[JointOutcome]:
    """Merged joint outcomes of observing at ``z`` under ``B``, in enumeration order."""
    u = undecided(b)
    per = [door_outcomes(s, b[k], s.error(k, z)) for k in u]  # type: ignore[arg-type]
    merged: dict[JointBelief, list[object]] = {}
    for combo in itertools.product(*per):
        p = combo[0].probability
        for o in combo[1:]:
            p = p * o.probability
        new = list(b)
        for k, o in zip(u, combo, strict=True):
            new[k] = o.entry
        nb = normalise(s, z, tuple(new))
        if nb in merged:
            merged[nb][1] = float(merged[nb][1]) + p  # type: ignore[arg-type]
        else:
            merged[nb] = [tuple(o.code for o in combo), p]
    return [
        JointOutcome(key, float(p), nb, not undecided(nb))  # type: ignore[arg-type]
        for nb, (key, p) in merged.items()
    ]


def tour_cost(s: DoorsScenario, z: Point, b: JointBelief, seq: tuple[int, ...]) -> float:
    """Cost (s) from ``z`` of the tour ``seq`` (doors of ``U(B)``, spec §4)."""
    c, r, p = 0.0, 1.0, z
    v, a = s.max_speed, s.dynamics.accel
    for k in seq:
        pi = p_pass(s, b[k])  # type: ignore[arg-type]
        g = s.doors[k].position
        gain = share_seconds(pi, s.doors[k].route_length, v, a)
        c = c + r * (leg_seconds(dist(p, g), v, a) + s.observation_time + gain)
        r = r * (1.0 - pi)
        p = g
    return c + r * safe_route(s, p, b)[0]


def best_tour(s: DoorsScenario, z: Point, b: JointBelief) -> tuple[float, tuple[int, ...]]:
    """``T_tour(z, B)`` (s) and the best tour: by length, then lexicographically."""
    u = undecided(b)
    best: float = math.inf
    seq: tuple[int, ...] = ()
    for n in range(1, len(u) + 1):
        for t in itertools.permutations(u, n):
            c = tour_cost(s, z, b, t)
            if c < best - TIME_TOL:
                best, seq = c, t
    return best, seq


def tentative(s: DoorsScenario, z: Point, b: JointBelief) -> float:
    """``T(z, B) = min(S(z, B), T_tour(z, B))`` (s) of an open node."""
    return min(safe_route(s, z, b)[0], best_tour(s, z, b)[0])


def lower_bound(s: DoorsScenario, z: Point, b: JointBelief) -> float:
    """``LB(z, B)`` (s): perfect information at no cost (spec §4)."""
    u = sorted(undecided(b), key=lambda k: (s.door_time(k, z), k))
    total, r = 0.0, 1.0
    for k in u:
        pi = p_pass(s, b[k])  # type: ignore[arg-type]
        total += r * pi * s.door_time(k, z)
        r *= 1.0 - pi
    return total + r * safe_route(s, z, b)[0]


@dataclass(frozen=True, slots=True)
class Points:
    """The observation points (spec §4) with their door indices (−1: lattice point)."""

    xy: NDArray[np.float64]
    door: NDArray[np.intp]

    def index(self, p: Point) -> int:
        """Index of the observation point nearest to ``p``."""
        return int(np.argmin(np.hypot(self.xy[:, 0] - p[0], self.xy[:, 1] - p[1])))

    def point(self, i: int) -> Point:
        """Point ``i`` as a tuple."""
        return (float(self.xy[i, 0]), float(self.xy[i, 1]))


def make_points(s: DoorsScenario) -> Points:
    """The observation points of ``s`` in (x, y) lexicographic order."""
    xy, door = observation_points(s.start, [d.position for d in s.doors], s.grid_spacing)
    return Points(xy, door)


def successors(s: DoorsScenario, pts: Points, x: Point, b: JointBelief) -> list[int]:
    """Indices of the successors of ``x`` under ``B`` (spec §4), in lexicographic order.

    Door points of ``U(B)``, and lattice points ``z`` with
    ``Σ_{k∈U} e_k(z) ≤ γ·Σ_{k∈U} e_k(x) + 1e-12``; never ``x`` itself.
    """
    u = undecided(b)
    ex = sum(s.error(k, x) for k in u)
    out = []
    for i in range(len(pts.xy)):
        z = pts.point(i)
        if z == x:
            continue
        k = int(pts.door[i])
        if k >= 0:
            if k in u:
                out.append(i)
        elif sum(s.error(j, z) for j in u) <= s.reobserve_ratio * ex + ERROR_TOL:
            out.append(i)
    return out


def interpret(
    s: DoorsScenario, y: Point, b: JointBelief, measurements: list[float] | tuple[float, ...]
) -> tuple[tuple[int, ...], list[int]]:
    """Joint code tuple of a real observation at ``y`` (spec §9), one code per ``U(B)`` door.

    Each undecided door is classified from its own ``M_k`` and ``e_k(y)``;
    an undecided one falls in the bin containing ``M_k``, or the nearest kept bin
    by index (the lower on a tie). Returns the codes and ``U(B)``.
    """
    u = undecided(b)
    codes = []
    for k in u:
        e, m = s.error(k, y), float(measurements[k])
        st = classify(m, e, s.robot_width)
        if st is Status.PASSABLE:
            codes.append(PASS)
        elif st is Status.IMPASSABLE:
            codes.append(IMPASSABLE)
        else:
            j = measurement_bin(m, e, s.robot_width, s.granularity)
            kept = [o.code for o in door_outcomes(s, b[k], e) if o.code >= 0]  # type: ignore[arg-type]
            codes.append(min(kept, key=lambda c: (abs(c - j), c)))
    return tuple(codes), u
