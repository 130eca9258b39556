"""The live executor's control thread: the robot's motions and the planning steps beside them.

:class:`ControlLoop` is the real-time part every live run shares, whatever the
robot: it commands the robot, waits for it or for the planner's worker while
noticing a cancel (:class:`~pacs.core.worker.PlannerWorker`), and records
what happened (:class:`~pacs.core.record.TrialRecorder`). A planning step
(:meth:`ControlLoop.planning_step`) runs the cancel and settle machine: on a
cancel the robot stops at once, the step in flight is given
:data:`~pacs.core.worker.GRACE` to finish and is recorded as finished or as
``interrupted``, and the move is recorded up to where the robot stopped. The
:class:`~pacs.core.robot.LiveObserver` objects attached are told of every step
(the path it allows, before the command; its ``plan`` event, after).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from typing import Any, NamedTuple

from pacs.core.clocks import AgentWait
from pacs.core.geometry import Point
from pacs.core.record import TrialRecorder
from pacs.core.robot import Cancelled, LiveObserver, Robot
from pacs.core.scheduler import PlanningClock
from pacs.core.trace import Trial
from pacs.core.worker import TICK, PlannerWorker

__all__ = ["ControlLoop", "Step", "StepDone"]

#: ``done(nodes, duration, cancelled)``: record a planning step that finished (its
#: nodes, its duration in s; ``cancelled`` if the run was cancelled meanwhile) and
#: return its ``plan`` event.
StepDone = Callable[[int, float, bool], dict[str, Any]]


class Step(NamedTuple):
    """A planning step about to run beside the robot.

    Attributes:
        kind: ``initial`` (an initial FSS computation) or ``iteration``.
        case: its AWP case (``initial`` for an initial computation).
        iteration: its iteration number (0 for an initial computation).
        x: where it starts (cm).
        t0: when (robot s).
        speed: the speed its motion is charged at (cm/s).
        allowed: the polyline (cm) the robot may be on until it ends.
    """

    kind: str
    case: str
    iteration: int
    x: Point
    t0: float
    speed: float
    allowed: tuple[Point, ...]


class ControlLoop:
    """The robot commanded, waited for and recorded, from the control thread (see the module).

    Args:
        robot: the robot.
        worker: the planner's worker thread.
        clock: the planning clock that times a step.
        record: where the run is recorded.
        agent: the robot's waits for the agent (model §9).
        observers: told of every planning step.
    """

    def __init__(
        self,
        robot: Robot,
        worker: PlannerWorker,
        clock: PlanningClock,
        record: TrialRecorder,
        agent: AgentWait,
        observers: Sequence[LiveObserver],
    ) -> None:
        self.robot = robot
        self.worker = worker
        self.clock = clock
        self.record = record
        self.agent = agent
        self.observers = tuple(observers)

    def planning_step(
        self,
        step: Step,
        command: Callable[[], None] | None,
        work: Callable[[], int],
        done: StepDone,
        stop_at_end: bool = True,
    ) -> None:
        """Give the robot ``command``, run ``work`` in the worker, record it with ``done``.

        At the end the robot is stopped (unless not ``stop_at_end``) and the
        agent's work from then on is waited for. On a cancel the robot stops,
        the step is given the grace to finish and is recorded, finished or
        interrupted, and :class:`~pacs.core.robot.Cancelled` propagates; on a
        failure the robot stops and it propagates.
        """
        for ob in self.observers:
            ob.step_started(step.kind, step.allowed)
        plan = None
        try:
            if command is not None:
                command()
            fut = self.worker.submit(self.clock.run, work)
            try:
                nodes, dur = self.worker.wait(fut)
            except Cancelled:
                self.robot.stop()
                settled = self.worker.settle(fut)
                if settled is None:
                    plan = self._interrupted(step)
                else:
                    plan = done(settled[0], settled[1], True)
                raise
            except BaseException:
                self.robot.stop()
                raise
            if stop_at_end:
                self.robot.stop()
            self.agent.section_starts()
            plan = done(nodes, dur, False)
        finally:
            for ob in self.observers:
                ob.step_ended(plan)

    def _interrupted(self, step: Step) -> dict[str, Any]:
        """A step still running after the grace period: what is known of it, and the move."""
        x, t0 = step.x, step.t0
        dur = self.robot.clock() - t0
        moving = self.moving_since(x, step.speed)
        self.record.planning_step(0, dur, min(moving, dur))
        plan = self.record.emit(
            t0, "plan", x, iteration=step.iteration, nodes=None, duration=dur, case=step.case,
            interrupted=True,
        )  # fmt: skip
        self.stopped_move(x, t0, step.speed, planning=True, cancelled=True)
        return plan

    def action_started(self, action: str) -> None:
        """Tell the observers that the robot drives to observe (``observe``) or the route."""
        for ob in self.observers:
            ob.action_started(action)

    def run_ended(self, trial: Trial) -> None:
        """The run ended: the observers amend ``trial``; its ``robot`` fields are the
        robot's report and theirs (none for a robot and observers that report nothing)."""
        for ob in self.observers:
            ob.run_ended(trial)
        report = dict(self.robot.report())
        for ob in self.observers:
            report |= ob.report()
        if report:
            trial.robot = report

    def drive(self, target: Point, speed: float, length: float | None = None, **extra: Any) -> None:
        """Drive to ``target`` (along a known path of ``length`` cm if given) and wait.

        At ``speed`` (cm/s). On a cancel the robot stops and the move is recorded
        up to where it stopped; ``extra`` fields go into the ``move`` event.
        """
        robot = self.robot
        start, t0 = robot.position(), robot.clock()
        straight = math.dist(start, target)
        if length is None or abs(length - straight) <= 1e-9:
            if straight <= 1e-9:
                return
            robot.move_towards(target, speed)
        else:
            robot.follow(target, length, speed)
        try:
            while robot.moving():
                self.worker.checkpoint()
                time.sleep(TICK / 4)
        except Cancelled:
            robot.stop()
            self.stopped_move(start, t0, speed, cancelled=True, **extra)
            raise
        self.stopped_move(start, t0, speed, **extra)

    def stopped_move(self, start: Point, t0: float, speed: float, **extra: Any) -> None:
        """Record the move from ``start`` (cm, begun at ``t0`` s) to where the robot is now."""
        end = self.robot.position()
        if math.dist(start, end) > 0:
            self.record.move(t0, start, end, speed, self.robot.clock() - t0, **extra)

    def moving_since(self, x: Point, speed: float) -> float:
        """How long (s) the robot took from ``x`` to here at ``speed`` (cm/s); 0 at speed 0."""
        return math.dist(x, self.robot.position()) / speed if speed > 0 else 0.0
