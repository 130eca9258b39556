"""The contract between the scheduler and a world: planner, agent, environment, body.

Split as pomdp_py splits a problem: the **agent** side (:class:`Agent`) is what
the event loop needs to plan and act — the robot's :class:`Body`, its
planners, what executing a plan means, the predicted outcomes and what a real
measurement means; the **environment** side (:class:`Environment`) is the
hidden truth and its draws, which only a simulation has. A simulated trial
draws the truth and measures through the environment; a live run plans and
acts through the agent and measures through its robot (the simulated robot
holds the environment's draws). A :class:`Domain` is both. Every value is
generic in the domain's own types: the planning state ``S`` (a belief), the
truth ``T`` (a gate width), the measurement ``M`` and the planner ``P``.
"""

from __future__ import annotations

import math
from collections.abc import Hashable
from dataclasses import dataclass
from enum import StrEnum
from typing import Any, Generic, Protocol, TypeVar

import numpy as np
from numpy.typing import NDArray

from pacs.core.config import PlanningConfig
from pacs.core.geometry import Point, Segment
from pacs.core.motion import IDEAL, Dynamics
from pacs.core.overlap import PreFss

#: The planning state (e.g. a belief): hashable, so that equal states share work.
S = TypeVar("S", bound=Hashable)
#: The hidden truth (e.g. a gate width).
T = TypeVar("T")
#: A measurement (e.g. a width in cm, or one per door).
M = TypeVar("M")


class ActionKind(StrEnum):
    """What executing ``fp*`` means (:class:`Action`)."""

    OBSERVE = "observe"  #: move to the target and observe
    COMMIT = "commit"  #: the route is decided now (e.g. *detour now*)


#: An outcome's identity (:attr:`Prediction.key`): hashable, and ordered among its
#: domain's keys (ties are broken by key), e.g. a bin index or a tuple of them.
Key = Hashable


class AnytimePlanner(Protocol):
    """What the scheduler needs from an anytime planner (one planning problem).

    Optional, outside the protocol (looked up by name; a planner without them
    runs the same):

    * ``counts_exactly: bool`` (default true): whether :meth:`next_nodes` is the
      exact count of the next :meth:`iterate`; false: an upper bound (the doors
      world's under bound pruning, its spec §12), which the strict run then
      checks as ``≤``;
    * ``costs(x) -> NDArray[np.float64]``: every active candidate's cost ``C_p``
      (s) with the robot at ``x``, an array in the order of :meth:`fss` (or one
      per candidate made, pruned ones included, in the same order, as the gate
      world's planner gives). The scheduler never asks; the strict run and
      :func:`~pacs.core.check.check_domain` read it to check that no
      candidate's cost is NaN (a NaN that :meth:`best_cost` skips, as Python's
      ``min`` does, is seen only here), that :meth:`best_cost` is the least of
      them and that the :meth:`pre_fss` bounds are at most them (rules ``cost``
      and ``bound`` of :data:`pacs.core.strict.RULES`); without it these go
      unchecked, which ``check_domain`` warns of;
    * ``open_nodes() -> int``, the number of open nodes, which ``pacs plan``
      prints (``–`` and JSON ``null`` without it);
    * a class method ``next_nodes_many(planners) -> list[int]``, the
      :meth:`next_nodes` of many planners of the class at once, the same counts,
      which planning while acting uses to count its prepared planners together
      (:func:`pacs.core.scheduler.next_nodes_of`).
    """

    def initial_nodes(self) -> int:
        """Nodes the initial FSS computation will search."""
        ...

    def generate(self, near: Segment | None = None) -> int:
        """Initial FSS computation; returns nodes searched.

        ``near``: where the robot may be when :meth:`prune` is next called, a
        segment from the root (default: the root itself). A planner may leave out
        candidates that pruning anywhere in it would drop (bound pruning); the FSS
        after that pruning is the same.
        """
        ...

    def iterate(self) -> int:
        """One refinement iteration; returns nodes searched."""
        ...

    def prune(self, x: Point) -> int:
        """Drop candidates that cannot beat the best one; robot at ``x``."""
        ...

    def has_open(self) -> bool:
        """Whether refinement can still change any active candidate."""
        ...

    def min_next_nodes(self) -> int:
        """A lower bound of :meth:`next_nodes` that needs no search (e.g. open nodes).

        :meth:`next_nodes` may have to search to be exact; the scheduler asks
        for it only when this bound does not already settle its decision.
        """
        ...

    def next_nodes(self) -> int:
        """Nodes the next iteration will search (exact)."""
        ...

    def fss(self) -> NDArray[np.float64]:
        """First subgoals of the active candidates, ``(n, 2)``."""
        ...

    def pre_fss(self) -> PreFss:
        """Before :meth:`generate`: its candidates' first subgoals and bounds (model §6.1)."""
        ...

    def best_target(self, x: Point) -> Point:
        """First subgoal ``y*`` of the best plan ``fp*``."""
        ...

    def best_cost(self, x: Point) -> float:
        """``C_fp*`` with the robot at ``x`` (s)."""
        ...

    def min_new_cost(self, x: Point) -> float:
        """``min_p C_p^new`` with the robot at ``x`` (s)."""
        ...


#: A measurement, as the domain defines it (the gate world: a width in cm; the
#: doors world: one width per door, a tuple); JSON-serialisable for the trace.
Measurement = Any


@dataclass(frozen=True, slots=True)
class Action:
    """What executing ``fp*`` means in a domain.

    Attributes:
        kind: :attr:`ActionKind.OBSERVE` (move to ``target`` and observe) or
            :attr:`ActionKind.COMMIT` (the route is decided now, e.g. *detour now*).
        target: the first subgoal ``y*`` (cm).
        route: the route committed to, for ``"commit"``.
    """

    kind: ActionKind
    target: Point
    route: str | None = None

    def __post_init__(self) -> None:
        """The robot never moves on a value that is not finite.

        Raises:
            ValueError: an observation's target that is not two finite numbers.
        """
        if self.kind == ActionKind.OBSERVE:
            try:
                ok = len(self.target) == 2 and all(math.isfinite(float(v)) for v in self.target)
            except (TypeError, ValueError):
                ok = False
            if not ok:
                raise ValueError(f"an action's target must be two finite numbers (cm), got "
                                 f"{self.target!r:.60}")  # fmt: skip


@dataclass(frozen=True, slots=True)
class Observation(Generic[M, S]):
    """The result of a real observation, generic in the measurement ``M`` and state ``S``.

    Attributes:
        measurement: the value measured.
        outcome: the domain's name of the outcome (e.g. ``"pass"``); an outcome
            that leaves the route open has a ``key`` and a ``state``.
        key: for undecided outcomes, the predicted outcome it falls in (or, if
            it falls in none, the one the domain continues from).
        state: the planning state after it (undecided only).
        route: the route decided (decided outcomes only).
    """

    measurement: M
    outcome: str
    key: Key | None = None
    state: S | None = None
    route: str | None = None


@dataclass(frozen=True, slots=True)
class Prediction(Generic[S]):
    """A predicted undecided outcome of the observation being executed (state type ``S``).

    Attributes:
        key: the outcome's identity (e.g. the bin index ``j``).
        probability: ``P_j``.
        state: the planning state after it (e.g. the belief ``I_j``).
    """

    key: Key
    probability: float
    state: S


@dataclass(frozen=True, slots=True)
class Body:
    """The robot as the scheduler sees it.

    Attributes:
        speed: maximum speed ``v`` (cm/s).
        min_turning_radius: ``r_min`` of the consistency criterion (cm).
        observation_time: the duration of one observation (s).
        dynamics: its acceleration and turn limits (model §6.3; default: none, the
            paper's robot).
        radius: half its width (cm): how near a wall its centre may pass.
        heading: where it faces at the start (rad, counter-clockwise from +x): a
            driving robot's first turn depends on it (model §6.3 starts it facing
            the destination).
    """

    speed: float
    min_turning_radius: float
    observation_time: float
    dynamics: Dynamics = IDEAL
    radius: float = 0.0
    heading: float = 0.0

    def __post_init__(self) -> None:
        """Refuse a body no robot has: a speed that is not positive, a value not finite.

        Raises:
            ValueError: with one line naming the field.
        """
        if not (isinstance(self.speed, int | float) and math.isfinite(self.speed)) or not (
            self.speed > 0
        ):
            raise ValueError(f"Body.speed must be a positive number of cm/s, got {self.speed!r}")
        if not isinstance(self.dynamics, Dynamics):
            raise ValueError(f"Body.dynamics must be a Dynamics, got {self.dynamics!r:.60}")
        if not (isinstance(self.heading, int | float) and math.isfinite(self.heading)):
            raise ValueError(f"Body.heading must be a finite angle (rad), got {self.heading!r}")
        for name in ("min_turning_radius", "observation_time", "radius"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v >= 0):
                raise ValueError(f"Body.{name} must be a finite number ≥ 0, got {v!r}")


def checked_legs(legs: object) -> list[tuple[Point, float]]:
    """A domain's :meth:`~Agent.route_legs`, checked before the robot drives them.

    Raises:
        ValueError: not a list of (finite point, finite length ≥ 0 cm) pairs.
    """
    out: list[tuple[Point, float]] = []
    try:
        for end, length in legs:  # type: ignore[attr-defined]
            x, y, d = float(end[0]), float(end[1]), float(length)
            if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(d) and d >= 0):
                raise ValueError
            out.append(((x, y), d))
    except (TypeError, ValueError, IndexError):
        raise ValueError(
            f"route_legs gave {legs!r:.80}: legs are (end point, length ≥ 0 cm), all finite"
        ) from None
    return out


#: The domain's planner.
P = TypeVar("P", bound=AnytimePlanner)


class Agent(Protocol[S, P]):
    """What the event loop needs to plan and act in a world (live and simulated)."""

    @property
    def body(self) -> Body:
        """The robot's speed, turning radius and observation time."""
        ...

    @property
    def planning(self) -> PlanningConfig:
        """The planning configuration the domain was made with: its planners search
        with it, and the runner builds the planning clock from it."""
        ...

    def start(self) -> Point:
        """The robot's start position."""
        ...

    def initial_state(self) -> S:
        """The planning state at the start (the prior belief)."""
        ...

    def planner(self, position: Point, state: S) -> P:
        """A fresh planner for the problem (position, state)."""
        ...

    def action(self, planner: P, x: Point) -> Action:
        """What executing the planner's best plan means, robot at ``x``."""
        ...

    def predictions(self, planner: P, x: Point) -> list[Prediction[S]]:
        """Predicted undecided outcomes of the best plan's observation."""
        ...

    def interpret(self, at: Point, state: S, measurement: Any) -> Observation[Any, S]:
        """What a measurement taken at ``at`` means for the planning state."""
        ...

    def fallback_target(self) -> Point:
        """Where the always-feasible plan observes (used if the planner fails)."""
        ...

    def fallback_route(self) -> str:
        """The route the always-feasible plan takes if its observation decides nothing."""
        ...

    def route_legs(self, at: Point, route: str) -> list[tuple[Point, float]]:
        """The legs (end point, length in cm) of a decided route to the destination."""
        ...


class Environment(Protocol[T]):
    """The hidden truth of a world and its draws: what only a simulation has."""

    def draw_truth(self, rng: np.random.Generator, fixed: T | None) -> T:
        """Draw the hidden truth (first use of ``rng``); ``fixed`` replaces the draw."""
        ...

    def truth_fields(self, truth: T | None) -> dict[str, Any]:
        """The truth as JSON fields of a trial's summary (``None``: not drawn yet)."""
        ...

    def measure(self, at: Point, truth: T, rng: np.random.Generator) -> Any:
        """A simulated measurement at ``at`` (draws from ``rng`` as the domain defines);
        the agent's :meth:`Agent.interpret` reads it."""
        ...


class Domain(Agent[S, P], Environment[T], Protocol[S, T, P]):
    """A world a trial can be simulated in: an :class:`Agent` and its :class:`Environment`.

    Generic in the planning state ``S`` (e.g. a belief), the hidden truth ``T``
    (e.g. a gate width) and the domain's planner ``P``. The domain owns every
    random draw: the truth first, then whatever each measurement needs.
    """


__all__ = [
    "Action",
    "ActionKind",
    "Agent",
    "AnytimePlanner",
    "Body",
    "Domain",
    "Environment",
    "Key",
    "Measurement",
    "Observation",
    "Prediction",
]
