"""The doors planner's plans (doors spec §5, §7, §9).

A :class:`Candidate` is one candidate plan at the root, the planner's mutable
bookkeeping: its first subgoal, the fixed part of its cost and its open nodes.
What the best of them means to the domain adapter is an :class:`Action` (drive
a decided route, or observe at the first subgoal) and, for an observation, the
:class:`Predicted` OR-node outcomes.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from pacs.core.geometry import Point
from pacs.doors.model import FALLBACK, JointBelief
from pacs.doors.opens import OpenNodes
from pacs.doors.search import ObserveOption

__all__ = ["Action", "Candidate", "Kind", "Predicted"]


Kind = Literal["safe", "tour", "observe"]


@dataclass(slots=True)
class Candidate:
    """One candidate plan at the root (mutable bookkeeping of the planner).

    Attributes:
        kind: ``safe``, ``tour`` or ``observe``.
        subgoal: first subgoal ``y_p`` (cm).
        fixed: the fixed part of ``rest_p`` (s).
        open: its open nodes.
        route: for ``safe``, the route (−1 fallback, else a door); tour: the doors.
        option: for ``observe``, the root's option *observe at y_p* (its merged outcomes).
        nodes: nodes searched in this candidate's tree.
    """

    kind: Kind
    subgoal: Point
    fixed: float
    open: OpenNodes = field(default_factory=OpenNodes)
    route: int = FALLBACK
    tour: tuple[int, ...] = ()
    option: ObserveOption | None = None
    point: int = -1

    def rest(self) -> float:
        """``rest_p`` (s): fixed part plus ``Σ_open P·T``."""
        return self.open.weighted_cost(self.fixed)


@dataclass(frozen=True, slots=True)
class Action:
    """What executing the best plan means (for the scheduler's domain adapter).

    Attributes:
        kind: ``route`` (drive a decided route) or ``observe`` (go to ``target``
            and observe there).
        target: the first subgoal (cm).
        route: for ``route``, −1 fallback or the door index.
    """

    kind: Literal["route", "observe"]
    target: Point
    route: int = FALLBACK


@dataclass(frozen=True, slots=True)
class Predicted:
    """A predicted OR-node outcome of the best plan's observation (spec §7)."""

    key: tuple[int, ...]
    probability: float
    belief: JointBelief
