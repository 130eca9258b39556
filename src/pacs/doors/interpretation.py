"""A real observation of the doors world, interpreted (doors spec §9).

A measurement of every door at an observation point lands in one merged outcome
of *observe at z* under the belief the robot observed with:
:func:`interpret_observation` finds it (its key, its belief, whether it is
decided), for the domain adapter and the planner
(:meth:`~pacs.doors.planner.DoorsPlanner.interpret`).
"""

from __future__ import annotations

import numpy as np

from pacs.core.geometry import Point
from pacs.doors.model import PASSABLE, RULED_OUT, JointBelief, interpret, normalise, undecided
from pacs.doors.scenario import DoorsScenario
from pacs.doors.search import Searcher
from pacs.sensing import Belief

__all__ = ["interpret_observation"]


def interpret_observation(
    s: DoorsScenario,
    searcher: Searcher,
    at: Point,
    belief: JointBelief,
    measurements: list[float] | tuple[float, ...],
) -> tuple[tuple[int, ...], JointBelief, bool]:
    """A real observation at ``at`` (spec §9): its merged outcome's key, belief, decided.

    :meth:`~pacs.doors.planner.DoorsPlanner.interpret` without a planner (the domain
    adapter's use).

    Raises:
        ValueError: a measurement is not finite, or ``at`` is not an observation point.
    """
    if len(measurements) != s.k or not all(np.isfinite(measurements)):
        raise ValueError("need one finite measurement per door")
    z = searcher.points.index(at)
    if searcher.points.point(z) != (float(at[0]), float(at[1])):
        raise ValueError(f"{at} is not an observation point")
    codes, _ = interpret(s, at, belief, measurements)
    member = _member(s, searcher, z, belief, codes)
    for o in searcher.observe(at, belief, z).outcomes:
        if o.belief == member:
            return o.key, o.belief, o.decided
    raise AssertionError("every real observation lands in an outcome")  # pragma: no cover


def _member(
    s: DoorsScenario, searcher: Searcher, z: int, b: JointBelief, codes: tuple[int, ...]
) -> JointBelief:
    """The normalised belief of the joint outcome with code tuple ``codes`` at ``z``."""
    new = list(b)
    for k, c in zip(undecided(b), codes, strict=True):
        if c == -2:
            new[k] = RULED_OUT
        elif c == -1:
            new[k] = PASSABLE
        else:
            tab = searcher.door_table(z, k, b[k])  # type: ignore[arg-type]
            row = int(np.flatnonzero(tab[0] == c)[0])
            new[k] = Belief(float(tab[2][row, 0]), float(tab[2][row, 1]))
    return normalise(s, searcher.points.point(z), tuple(new))
