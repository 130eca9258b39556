"""Acting during the initial FSS computation: the pre-FSS and the motion it allows (model §6.1).

Before an initial FSS computation runs, its candidates are known: one per
option at the root. Their first subgoals — the *pre-FSS* — contain the FSS the
computation will produce, and the consistency test of model §6 is monotone
under subsets (every subgoal must be ahead and reachable by one arc), so a
motion consistent with the pre-FSS is consistent with that FSS. A terminal
candidate (no open node, ``ΔC = 0``) whose exact cost exceeds another terminal
candidate's by ``Δ`` is pruned after the computation wherever the robot is
within ``v·Δ/2`` of the root (its cost falls, and the other's rises, by at most
the distance over ``v``); it may be left out of the pre-FSS if the motion is
capped at that distance.

All functions here are pure; lengths in cm, times in s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from pacs.core.consistency import along, consistent_distance
from pacs.core.geometry import Point, Segment
from pacs.core.legs import LegTime

#: Lower bounds closer than this (s) tie when choosing the target.
BOUND_TOL = 1e-9
#: Margin (s) by which a terminal candidate must exceed another to be left out.
CAP_TOL = 1e-6


@dataclass(frozen=True, slots=True)
class PreFss:
    """What a planner knows of its initial FSS computation before running it.

    Attributes:
        points: first subgoals of the candidates the computation may keep,
            ``(n, 2)`` (cm), a superset of the FSS it produces.
        bounds: an admissible lower bound of each candidate's cost with the
            robot at the root, ``(n,)`` (s).
        cap: the longest motion (cm) under which the terminal candidates left
            out of ``points`` are surely pruned (``inf`` when none is left out).
    """

    points: NDArray[np.float64]
    bounds: NDArray[np.float64]
    cap: float = math.inf


@dataclass(frozen=True, slots=True)
class OverlapMotion:
    """The motion allowed while the initial FSS computation runs.

    Attributes:
        target: the point the robot drives towards (cm).
        distance: how far it may go along ``x → target`` (cm): ``D_a*`` of the
            pre-FSS, at most :attr:`PreFss.cap`.
    """

    target: Point
    distance: float

    def segment(self, x: Point) -> Segment:
        """Where the robot may be while the computation runs, starting at ``x``."""
        return Segment(x, along(x, self.target, self.distance))


def terminal_cap(cost: float, other: float, leg: LegTime) -> float:
    """Motion (cm) under which a terminal candidate of ``cost`` is pruned against ``other``.

    ``v·(cost − other − CAP_TOL)/2`` when positive, else 0 (it cannot be left
    out); for a robot that drives ``T⁻¹((cost − other − CAP_TOL)/2)``
    (:meth:`~pacs.core.legs.LegTime.within`): both costs change by at most
    ``T(|x x'|)`` (model §6.4).
    """
    gap = cost - other - CAP_TOL
    if not (gap > 0.0 and math.isfinite(gap)):
        return 0.0
    return 0.5 * leg.speed * gap if leg.ideal else leg.within(0.5 * gap)


def overlap_motion(x: Point, pre: PreFss, r_min: float) -> OverlapMotion:
    """Where to drive during the computation, and how far (model §6.1).

    The target is the pre-FSS point of least lower bound; bounds within
    :data:`BOUND_TOL` tie, and ties go to the point farthest from ``x``, then to
    the first in order. The distance is ``D_a*`` of the whole pre-FSS along
    ``x → target`` (model §6), at most ``pre.cap``; 0 when any value is not
    finite or the target is ``x``.
    """
    pts = np.asarray(pre.points, dtype=np.float64).reshape(-1, 2)
    b = np.asarray(pre.bounds, dtype=np.float64)
    if len(pts) == 0 or not (np.all(np.isfinite(b)) and np.all(np.isfinite(pts))):
        return OverlapMotion(x, 0.0)
    tied = np.flatnonzero(b <= float(b.min()) + BOUND_TOL)
    far = np.hypot(pts[tied, 0] - x[0], pts[tied, 1] - x[1])
    i = int(tied[int(np.argmax(far))])  # argmax: the first of equal distances
    target = (float(pts[i, 0]), float(pts[i, 1]))
    d = consistent_distance(x, target, pts, r_min)
    d = min(d, pre.cap) if pre.cap >= 0.0 else 0.0
    return OverlapMotion(target, d if math.isfinite(d) else 0.0)


__all__ = ["BOUND_TOL", "CAP_TOL", "OverlapMotion", "PreFss", "overlap_motion", "terminal_cap"]
