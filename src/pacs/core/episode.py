"""THE plan → refine → commit → plan-while-acting → observe → resume loop (model §6–8).

Written once, over a :class:`Timeline` that only changes how time advances
(SimPy's model): the simulation's virtual timeline (:mod:`pacs.core.sim`)
computes a planning step's duration from the planning clock and moves the robot
analytically, and can replay whole episodes; the real-time timeline
(:mod:`pacs.core.live`) runs the step in a planner worker thread while a robot
drives, stopping it at the end of the consistent segment.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any, Protocol

from pacs.core.geometry import Point
from pacs.core.modes import Mode
from pacs.core.overlap import OverlapMotion, overlap_motion
from pacs.core.record import TrialRecorder
from pacs.core.scheduler import (
    Action,
    ActionKind,
    AnytimePlanner,
    Case,
    Decision,
    Domain,
    Key,
    Observation,
    PlanningClock,
    Prediction,
    decide,
)
from pacs.core.trace import point_list


class PlannerFailure(RuntimeError):
    """The planner raised; the run falls back to the domain's tentative plan.

    Args:
        reason: why, in one line (the run's ``fallback``).
        rule: the rule of a strict run it broke (:class:`~pacs.core.strict.RuleBroken`),
            if that is why: the run falls back, then fails.
    """

    def __init__(self, reason: str, rule: str | None = None) -> None:
        super().__init__(reason)
        self.rule = rule


class Timeline(Protocol):
    """How time advances for :func:`plan_episode` and :func:`run_episodes`.

    Its verbs are the ones that take time (plan, act, drive, record now and
    here); what does not depend on time is read from its ``mode`` and counted
    in its ``record``.

    Attributes:
        domain: the world.
        clock: the planning clock the decisions predict with.
        mode: what overlaps what (acting while planning, planning while acting,
            acting during initial computations).
    """

    domain: Domain[Any, Any, Any]
    clock: PlanningClock
    mode: Mode

    @property
    def record(self) -> TrialRecorder:
        """Where decisions and resumes are counted (the episode's or the trial's)."""
        ...

    def position(self) -> Point:
        """Where the robot decides from, now (cm)."""
        ...

    def travel_time(self, y: Point) -> float:
        """How long driving from here to ``y`` takes (s), the turn included (model §6.3)."""
        ...

    def checkpoint(self) -> None:
        """Between planning steps (the real-time timeline notices a cancel here)."""
        ...

    def new_planner(self, x: Point, state: Any) -> AnytimePlanner:
        """A planner for the problem (x, state)."""
        ...

    def generate(self, planner: AnytimePlanner, motion: OverlapMotion | None = None) -> None:
        """The initial FSS computation (trace, metrics, time): standing, or during ``motion``."""
        ...

    def iterate(self, planner: AnytimePlanner, dec: Decision, iteration: int) -> None:
        """One refinement iteration under ``dec``, moving at most ``D_a*`` towards ``y*``."""
        ...

    def emit(self, event: str, **fields: Any) -> object:
        """Record an event now, here."""
        ...

    def start_pwa(
        self,
        predictions: list[Prediction],
        make: Callable[[Any], AnytimePlanner],
        y: Point,
        budget: float,
    ) -> Any:
        """Start planning while acting for the action's predicted outcomes."""
        ...

    def episode(self, planner: AnytimePlanner | None, state: Any) -> tuple[Action, Any]:
        """Plan until ``fp*`` is executed: :func:`plan_episode`, or a replay of it."""
        ...

    def act(self, y: Point, state: Any, pwa: Any) -> tuple[Observation, dict[Key, AnytimePlanner]]:
        """Drive to ``y`` and observe; collect what planning while acting prepared."""
        ...

    def finish(self, route: str) -> None:
        """The route is decided: drive it to the destination."""
        ...

    def fallback(self, reason: str, state: Any) -> None:
        """The planner failed: the domain's always-feasible plan."""
        ...


def plan_episode(tl: Timeline, planner: AnytimePlanner | None, state: Any) -> tuple[Action, Any]:
    """Plan from where the robot is until the best plan is executed (AWP, then PWA).

    Returns:
        The action executed and the handle of planning while acting (or ``None``).
    """
    d = tl.domain
    body = d.body
    if planner is None:
        x = tl.position()
        planner = tl.new_planner(x, state)
        r_min = body.min_turning_radius
        motion = overlap_motion(x, planner.pre_fss(), r_min) if tl.mode.overlap else None
        tl.generate(planner, motion)
    iteration = 0
    while True:  # acting while planning: Case 1 / 2a / stop refine, 2b / done execute
        tl.checkpoint()
        x = tl.position()
        planner.prune(x)
        dec = decide(
            planner, x, tl.clock, awp=tl.mode.awp, speed=body.speed, r_min=body.min_turning_radius
        )
        if not dec.refines:
            if dec.case is Case.EXECUTE:
                tl.record.count(Case.EXECUTE)
            break
        iteration += 1
        tl.record.count(dec.case)
        tl.iterate(planner, dec, iteration)
    x = tl.position()
    action = d.action(planner, x)
    tl.emit(
        "commit", action=action.kind, subgoal=point_list(action.target), case=dec.case,
        cost=dec.best_cost, fss=[point_list(q) for q in dec.fss.tolist()],
    )  # fmt: skip
    pwa = None
    if action.kind is ActionKind.OBSERVE and tl.mode.pwa:
        y = action.target
        budget = tl.travel_time(y) + body.observation_time
        pwa = tl.start_pwa(d.predictions(planner, x), functools.partial(d.planner, y), y, budget)
    return action, pwa


def run_episodes(tl: Timeline) -> None:
    """The trial: episodes, observations and resumes until a route is decided and driven."""
    state = tl.domain.initial_state()
    planner: AnytimePlanner | None = None
    prepared: dict[Key, AnytimePlanner] = {}
    while True:
        try:
            action, pwa = tl.episode(planner, state)
        except PlannerFailure as exc:
            reason = str(exc)
            break
        if action.kind is ActionKind.COMMIT:
            assert action.route is not None
            tl.finish(action.route)
            return
        try:
            obs, prepared = tl.act(action.target, state, pwa)
        except PlannerFailure as exc:  # live: planning while acting broke a strict rule
            reason = str(exc)
            break
        if obs.route is not None:
            tl.finish(obs.route)
            return
        state = obs.state
        planner = prepared.get(obs.key) if obs.key is not None else None
        if planner is not None:
            tl.record.resumed()
    # The planner failed. Its tables, and those planning while acting prepared, may be
    # what exhausted memory: no reference to them is kept while the fallback runs.
    planner, prepared, pwa = None, {}, None
    tl.fallback(reason, state)
