"""What a planner charges for a leg: the time of the robot that drives it (model §6.3).

A plan's legs each start and end at rest (an observation stops the robot, and
so does a leg of the decided route), so the time of a leg of length ``d`` is
the rest-to-rest trapezoid ``T(d)`` of :func:`pacs.core.motion.rest_to_rest`:
``d/v + v/a`` when ``d ≥ v²/a``, else ``2·sqrt(d/a)``; ``d/v`` for the paper's
robot (``a = ∞``). The planners of both worlds charge every leg with
:class:`LegTime` (model §6.4), turns on the spot excepted.

``T`` is increasing, concave and ``T(0) = 0``, hence **subadditive**:
``T(d + e) ≤ T(d) + T(e)``. That is all the proofs of the admissible bounds
and of the pruning under motion need where the paper's ``d/v`` used
linearity: ``|T(d) − T(d')| ≤ T(|d − d'|)``, and a route through a point
costs at least the straight leg, ``T(|yG|) + T(|GE|) ≥ T(|yE|)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from pacs.core.jit import njit
from pacs.core.motion import Dynamics, rest_to_rest

__all__ = ["LegTime", "leg_seconds", "share_seconds"]


@njit(cache=True, nogil=True)
def leg_seconds(distance: float, speed: float, accel: float) -> float:
    """``T(d)`` (s) in a compiled kernel: :meth:`LegTime.__call__`'s operations."""
    if accel == math.inf:
        return distance / speed
    if distance <= 0.0:
        return 0.0
    if distance >= speed * speed / accel:
        return distance / speed + speed / accel
    return 2.0 * math.sqrt(distance / accel)


@njit(cache=True, nogil=True)
def share_seconds(share: float, distance: float, speed: float, accel: float) -> float:
    """``π·T(d)`` (s): for the paper's robot ``π·d/v`` in that order, as its kernels had it."""
    if accel == math.inf:
        return share * distance / speed
    return share * leg_seconds(distance, speed, accel)


@dataclass(frozen=True, slots=True)
class LegTime:
    """The time (s) a planner charges for a leg of ``d`` cm, rest to rest.

    Attributes:
        speed: the top speed ``v`` (cm/s).
        accel: the acceleration and braking limit ``a`` (cm/s²); ``inf``: the
            paper's robot, whose legs take ``d / v`` exactly.
    """

    speed: float
    accel: float = math.inf

    @classmethod
    def of(cls, speed: float, dynamics: Dynamics) -> LegTime:
        """The legs of a robot of top ``speed`` (cm/s) and these limits."""
        return cls(speed, dynamics.accel)

    @property
    def ideal(self) -> bool:
        """Whether legs take ``d / v`` (the paper's robot)."""
        return self.accel == math.inf

    def __call__(self, distance: float) -> float:
        """``T(d)`` (s) of one leg of ``distance`` cm."""
        return rest_to_rest(distance, self.speed, self.accel)

    def many(self, distances: NDArray[np.float64]) -> NDArray[np.float64]:
        """``T(d)`` of every distance (s), with the operations of :meth:`__call__`."""
        d = np.asarray(distances, dtype=float)
        v, a = self.speed, self.accel
        if self.ideal:
            return d / v
        ramp = 2.0 * np.sqrt(np.maximum(d, 0.0) / a)
        cruise = d / v + v / a
        return np.where(d <= 0.0, 0.0, np.where(d >= v * v / a, cruise, ramp))

    def route(self, *distances: float) -> float:
        """A route of several legs, each rest to rest: ``Σ T(d_i)`` (s).

        For the paper's robot ``(Σ d_i) / v``, summed before dividing, as the
        paper's formulas (and the golden traces) have it.
        """
        if self.ideal:
            return sum(distances, 0.0) / self.speed
        return sum((self(d) for d in distances), 0.0)

    def route_many(self, *distances: NDArray[np.float64] | float) -> NDArray[np.float64]:
        """:meth:`route` element-wise over arrays of leg lengths (s)."""
        if self.ideal:
            return np.asarray(sum(distances, 0.0) / self.speed, dtype=float)
        return np.asarray(sum((self.many(np.asarray(d, dtype=float)) for d in distances), 0.0))

    def within(self, seconds: float) -> float:
        """``T⁻¹``: the longest leg (cm) that takes at most ``seconds``.

        ``v·t`` for the paper's robot; else ``a·t²/4`` while ``t ≤ 2·v/a`` (the
        triangle) and ``v·(t − v/a)`` beyond; 0 for ``t ≤ 0``. By
        subadditivity a point ``x'`` with ``|x x'| < within(t)`` changes a cost
        ``T(|x y|) + rest`` by less than ``t``.
        """
        if not seconds > 0.0:
            return 0.0
        v, a = self.speed, self.accel
        if self.ideal:
            return v * seconds
        if seconds <= 2.0 * v / a:
            return a * seconds * seconds / 4.0
        return v * (seconds - v / a)
