"""A trial's bookkeeping as it runs: one recorder for both timelines and the episode loop.

:class:`TrialRecorder` holds a trial's trace events and its tallies (planning
time hidden or standing, nodes, AWP cases, planning while acting, the robot's
waits for the agent), under the names of :class:`~pacs.core.trace.Trial`,
which :meth:`TrialRecorder.fill` writes at the end. The real-time timeline
records into one for the whole trial; the simulated one keeps one per
episode too (times from the episode's start, replayed from its cache) and adds
it into the trial's (:meth:`TrialRecorder.add`); the loop
(:mod:`pacs.core.episode`) counts decisions and resumes through the timeline's
``record``.
"""

from __future__ import annotations

from typing import Any

from pacs.core.geometry import Point
from pacs.core.scheduler import CASES, Case, PwaResult
from pacs.core.trace import Trial, move_event, pwa_plan_events, trace_event

__all__ = ["TrialRecorder"]


class TrialRecorder:
    """The events and tallies of a trial, or of one episode of it (model §9).

    Args:
        events: the list to append trace events to (a trial's own, say); a new
            one by default.

    Attributes:
        events: trace events (times in s, positions in cm).
        nodes: nodes searched by the planning steps.
        planning_time: the planning steps' time (s), split into
            ``hidden_planning_time`` (the robot moving, s) and
            ``stopped_planning_time`` (it standing, s).
        scheduler_time: the robot's waits for the agent's work outside planning
            steps (s).
        cases: AWP decisions, by case.
        pwa: planning while acting: ``states_predicted``, ``options_run`` and
            ``resumed`` (planners prepared that the next episode resumed).
    """

    __slots__ = (
        "cases",
        "events",
        "hidden_planning_time",
        "nodes",
        "planning_time",
        "pwa",
        "scheduler_time",
        "stopped_planning_time",
    )

    def __init__(self, events: list[dict[str, Any]] | None = None) -> None:
        self.events: list[dict[str, Any]] = [] if events is None else events
        self.nodes = 0
        self.planning_time = 0.0
        self.hidden_planning_time = 0.0
        self.stopped_planning_time = 0.0
        self.scheduler_time = 0.0
        self.cases: dict[str, int] = dict.fromkeys(CASES, 0)
        self.pwa: dict[str, int] = {"states_predicted": 0, "options_run": 0, "resumed": 0}

    def emit(self, t: float, event: str, at: Point, **fields: Any) -> dict[str, Any]:
        """Record ``event`` at time ``t`` (s) and position ``at`` (cm); returns it."""
        ev = trace_event(t, event, at, **fields)
        self.events.append(ev)
        return ev

    def move(
        self, t: float, start: Point, end: Point, speed: float, duration: float, **extra: Any
    ) -> None:
        """Record a move from ``start`` to ``end`` (cm) at ``speed`` (cm/s) for ``duration`` (s)."""
        self.events.append(move_event(t, start, end, speed, duration, **extra))

    def planning_step(self, nodes: int, duration: float, moving: float) -> None:
        """A planning step of ``nodes`` nodes and ``duration`` s, ``moving`` s of it hidden.

        ``moving`` is the time the robot moved during the step (s), at most
        ``duration`` as the caller rounds it; the rest of the step it stood.
        """
        self.nodes += nodes
        self.planning_time += duration
        self.hidden_planning_time += moving
        self.stopped_planning_time += duration - moving

    def planned_while_acting(
        self, res: PwaResult, t0: float, x: Point, duration: float, hidden: float
    ) -> None:
        """Planning while acting from ``x`` (cm) at ``t0`` (s): its steps and counts.

        Args:
            res: what it did.
            t0: when the action began (s); its steps' events are placed from there.
            x: where the action began (cm).
            duration: the planning time charged for it (s).
            hidden: how much of that the action hid (s).
        """
        self.events.extend(pwa_plan_events(res, t0, x))
        self.planning_step(res.nodes, duration, hidden)
        self.pwa["states_predicted"] += res.states_predicted
        self.pwa["options_run"] += res.options_run

    def count(self, case: Case) -> None:
        """Count an AWP decision of ``case``."""
        self.cases[case] += 1

    def resumed(self) -> None:
        """The next episode resumes a planner that planning while acting prepared."""
        self.pwa["resumed"] += 1

    def waited(self, seconds: float) -> None:
        """The robot waited ``seconds`` (s) for the agent's work outside planning steps."""
        self.scheduler_time += seconds

    def add(self, other: TrialRecorder, t: float) -> None:
        """Append ``other`` (an episode's record, its times from its start) at time ``t`` (s)."""
        for ev in other.events:
            shifted = dict(ev)
            shifted["t"] = t + ev["t"]
            self.events.append(shifted)
        self.nodes += other.nodes
        self.planning_time += other.planning_time
        self.hidden_planning_time += other.hidden_planning_time
        self.stopped_planning_time += other.stopped_planning_time
        self.scheduler_time += other.scheduler_time
        for k, n in other.cases.items():
            self.cases[k] += n
        for k, n in other.pwa.items():
            self.pwa[k] += n

    def fill(self, trial: Trial) -> None:
        """Write the tallies into ``trial`` (its events are this recorder's if it shares them)."""
        if trial.events is not self.events:
            trial.events[:] = self.events
        trial.nodes = self.nodes
        trial.planning_time = self.planning_time
        trial.hidden_planning_time = self.hidden_planning_time
        trial.stopped_planning_time = self.stopped_planning_time
        trial.scheduler_time = self.scheduler_time
        trial.cases = dict(self.cases)
        trial.pwa = dict(self.pwa)
