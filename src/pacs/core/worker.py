"""The planner's worker thread, as the live executor's control thread waits for it.

:class:`PlannerWorker` runs planning steps and planning while acting in one
worker thread and is the control thread's one place of waiting: while it waits
it notices a cancel (:meth:`PlannerWorker.checkpoint`, raising
:class:`~pacs.core.robot.Cancelled`), a step that failed becomes a
:class:`~pacs.core.episode.PlannerFailure` (never taking the robot down), and
after a cancel the step in flight is given :data:`GRACE` wall seconds to
finish (:meth:`PlannerWorker.settle`). Planning while acting ends with its
action (model §9): :meth:`PlannerWorker.stop_pwa` collects what finished and
leaves a step still running to a worker of its own.
"""

from __future__ import annotations

import functools
import logging
import threading
import traceback
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor, wait
from dataclasses import dataclass
from typing import Any

from pacs.core.action_time import ActionDeadline
from pacs.core.episode import PlannerFailure
from pacs.core.geometry import Point
from pacs.core.robot import Cancelled
from pacs.core.scheduler import (
    AnytimePlanner,
    PlanningClock,
    Prediction,
    PwaResult,
    plan_while_acting,
)
from pacs.core.strict import RuleBroken
from pacs.core.watchdog import StepOverran

#: The live run's logger: what it says is said as the live executor's.
log = logging.getLogger("pacs.core.live")

__all__ = ["GRACE", "TICK", "PlannerWorker", "PwaBroken", "PwaRun", "failure_reason"]

#: Control-loop period (wall seconds) while waiting on the planner or the robot.
TICK = 0.002
#: After a cancel, wall seconds the planning step in flight may take to finish.
GRACE = 1.0


@dataclass(frozen=True, slots=True)
class PwaRun:
    """Planning while acting under way in the worker: what the control thread holds.

    Attributes:
        future: the worker's run.
        x: where the action began (cm).
        deadline: the action's clock, which ends it.
        result: filled in place by the worker.
        budget: ``T_pwa`` (s).
    """

    future: Future[PwaResult]
    x: Point
    deadline: ActionDeadline
    result: PwaResult
    budget: float


class PwaBroken(PlannerFailure):
    """Planning while acting broke a rule of the strict run: the run falls back.

    Attributes:
        result: what it finished before (its steps, for the trace; no planners).
    """

    def __init__(self, reason: str, rule: str, result: PwaResult) -> None:
        super().__init__(reason, rule)
        self.result = result


class PlannerWorker:
    """The planner's worker thread and the control thread's waits for it (see the module).

    Args:
        cancel: set to stop the run.
        clock: the robot's clock (s), read when the cancel is noticed.
    """

    def __init__(self, cancel: threading.Event, clock: Callable[[], float]) -> None:
        self.cancel = cancel
        self.clock = clock
        #: Robot time at which the cancel was noticed (s), once it was.
        self.t_cancel: float | None = None
        self._pool = _new_pool()

    def checkpoint(self) -> None:
        """Raise :class:`~pacs.core.robot.Cancelled` if the run was cancelled."""
        if self.cancel.is_set():
            if self.t_cancel is None:
                self.t_cancel = self.clock()
            raise Cancelled

    def submit(self, fn: Callable[..., Any], /, *args: Any) -> Future[Any]:
        """Run ``fn(*args)`` in the worker."""
        return self._pool.submit(fn, *args)

    def wait(self, fut: Future[Any]) -> Any:
        """Wait for ``fut``, noticing a cancel every :data:`TICK`; its result.

        Raises:
            Cancelled: the run was cancelled meanwhile (``fut`` still runs).
            PlannerFailure: the planner raised or overran (the one-line reason).
        """
        while not fut.done():
            self.checkpoint()
            wait([fut], timeout=TICK)
        try:
            return fut.result()
        except (Exception, StepOverran) as exc:  # the planner failed or overran: never let
            rule = exc.rule if isinstance(exc, RuleBroken) else None  # it take the robot down
            raise PlannerFailure(failure_reason(exc), rule) from None

    def settle(self, fut: Future[Any]) -> Any:
        """After a cancel (robot stopped): the step in flight's result, or ``None``.

        Waits at most :data:`GRACE` wall seconds; a failed step counts as unfinished.
        """
        done, _ = wait([fut], timeout=GRACE)
        if not done or fut.exception() is not None:
            return None
        return fut.result()

    def start_pwa(
        self,
        predictions: list[Prediction],
        make: Callable[[Any], AnytimePlanner],
        y: Point,
        budget: float,
        clock: PlanningClock,
        x: Point,
    ) -> PwaRun:
        """Start planning while acting from ``x`` (cm), on the action's clock (model §9).

        ``budget`` is ``T_pwa`` (s), the action's time; ``clock`` times its steps.
        """
        deadline = ActionDeadline(budget, self.clock)
        res = PwaResult()
        fut = self.submit(plan_while_acting, predictions, make, y, budget, clock, deadline, res)
        return PwaRun(fut, x, deadline, res, budget)

    def stop_pwa(self, pwa: PwaRun, wait: bool) -> PwaResult:
        """Stop planning while acting (its action ended); what it prepared.

        With ``wait``, work between steps (a count, a planner being built) is
        waited for, being short; a step in flight never is: a worker still
        busy is left to finish (or abandon) it on its own, and the next steps
        get a new one. A failure keeps the steps that finished, no planners;
        a rule of the strict run broken is the planner's failure: the run falls
        back (a step abandoned in flight is dropped unchecked).

        Raises:
            PwaBroken: planning while acting broke a rule (strict runs only).
        """
        in_flight, snap = pwa.deadline.stop(functools.partial(_snapshot, pwa))
        if not pwa.future.done() and (in_flight is not None or not wait):
            self._pool.shutdown(wait=False)
            self._pool = _new_pool()
            return snap
        try:
            res: PwaResult = self.wait(pwa.future)
        except PlannerFailure as exc:
            snap.planners = {}
            if exc.rule is not None:  # strict: a broken rule ends the run, not just PWA
                raise PwaBroken(f"{exc} (planning while acting)", exc.rule, snap) from None
            log.warning("planning while acting failed: %s", exc)
            return snap
        return res

    def close(self) -> None:
        """Stop taking work (a step still running finishes on its own)."""
        self._pool.shutdown(wait=False, cancel_futures=True)


def _new_pool() -> ThreadPoolExecutor:
    """The planner's worker thread."""
    return ThreadPoolExecutor(max_workers=1, thread_name_prefix="pacs-planner")


def _snapshot(pwa: PwaRun) -> PwaResult:
    """What planning while acting finished by now (taken under its deadline's lock)."""
    r = pwa.result
    planners = {k: p for k, p in r.planners.items() if k != pwa.deadline.abandoned}
    time_used = min(pwa.deadline.elapsed(), pwa.budget)
    return PwaResult(
        planners, list(r.steps), r.nodes, time_used, r.options_run, r.states_predicted,
        pwa.deadline.abandoned, r.step_time,
    )  # fmt: skip


def failure_reason(exc: BaseException) -> str:
    """Why the planner failed, in one line: ``exc``'s type and message's first line.

    The frames of ``exc``'s traceback are cleared first (the worker's, with what it
    had allocated), and building the text allocates little: with memory exhausted
    this must not fail too.
    """
    traceback.clear_frames(exc.__traceback__)
    exc.__traceback__ = None
    name = type(exc).__name__
    try:
        lines = str(exc).splitlines()
        return f"{name}: {lines[0][:200]}" if lines else name
    except MemoryError:
        return name
