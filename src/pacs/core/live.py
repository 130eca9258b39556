"""Live execution: the planner computes in a background worker while a robot moves.

The same scheduling rules as the simulation (:func:`pacs.core.scheduler.decide`,
:func:`pacs.core.scheduler.plan_while_acting`) drive a :class:`Robot` in real time,
with planning times measured and predictions calibrated online from the
measured node rate.

Safety rules:

* every motion command ends at the end of the consistent segment
  ``z(D_a*)``: if a planning step overruns its prediction the robot stops there
  and waits — it never leaves the segment;
* if the planner raises, the robot falls back to the always-feasible tentative
  plan (drive to the gate point, observe, take the decided route) and the run
  reports it. A ``MemoryError`` is such a failure wherever the planner raises it
  (in the worker or in the control loop's pruning and decisions); every reference
  to the planners is dropped and collected before the fallback runs, so that it
  has the memory they held. Should memory still run out outside the planner, the
  robot stops and the run ends as cancelled, its ``cancel`` event giving the
  ``reason``;
* cancelling (Ctrl-C, SIGTERM or SIGHUP in ``pacs live``) stops the robot at
  once; the trace is kept complete: the move in flight up to where the robot
  stopped, and the planning done during it (the step in flight is given
  :data:`GRACE` wall seconds to finish, planning while acting starts no new
  step, and a step still running is recorded as ``interrupted``).

Trace events mean what they mean in the simulation: a ``plan`` event's
``t`` and ``position`` are where its planning step started.

The planner runs in a worker *thread*: the one-step search kernel releases the
GIL, planner state stays in one address space (no copying of trees between
processes), and ``benchmarks/bench_live_worker.py`` measures that the control
loop stays on time with it (see the README).
"""

from __future__ import annotations

import functools
import gc
import logging
import math
import threading
import time
import traceback
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor, wait
from dataclasses import dataclass
from typing import Any

import numpy as np

from pacs.core.action_time import ActionDeadline
from pacs.core.clocks import AgentWait, MeasuredClock
from pacs.core.consistency import along
from pacs.core.episode import PlannerFailure, plan_episode, run_episodes
from pacs.core.geometry import Point
from pacs.core.modes import MODES
from pacs.core.overlap import OverlapMotion
from pacs.core.protocols import checked_legs
from pacs.core.resources import refused_step
from pacs.core.robot import Cancelled, Robot, SimulatedRobot
from pacs.core.scheduler import (
    Action,
    AnytimePlanner,
    Case,
    Decision,
    Domain,
    Key,
    Observation,
    PlanningClock,
    Prediction,
    PwaResult,
    initial_step,
    plan_while_acting,
)
from pacs.core.strict import strict as strict_domain
from pacs.core.trace import (
    Trial,
    initial_plan_fields,
    iteration_plan_fields,
    move_event,
    point_list,
    pwa_plan_events,
    trace_event,
)
from pacs.core.watchdog import StepOverran

log = logging.getLogger(__name__)

__all__ = ["Cancelled", "LiveExecutor", "PwaRun", "Robot", "SimulatedRobot", "run_live"]

#: Control-loop period (wall seconds) while waiting on the planner or the robot.
TICK = 0.002
#: After a cancel, wall seconds the planning step in flight may take to finish.
GRACE = 1.0


class LiveExecutor:
    """Run one trial live: a planner worker thread beside a :class:`Robot`.

    Args:
        domain: the world (planners, interpretation of measurements).
        robot: the robot to drive.
        mode: a key of :data:`pacs.core.modes.MODES`.
        time_scale: robot seconds per wall second (for the planning clock).
        cancel: set it to stop the run (the robot stops, the trace is kept).
        planner_factory: builds planners (default ``domain.planner``; tests
            inject slow or failing planners here).
    """

    def __init__(
        self,
        domain: Domain[Any, Any, Any],
        robot: Robot,
        mode: str = "both",
        time_scale: float = 10.0,
        cancel: threading.Event | None = None,
        planner_factory: Callable[[Point, Any], AnytimePlanner] | None = None,
    ) -> None:
        if mode not in MODES:
            raise ValueError(f"unknown mode {mode!r}")
        self.domain = self.d = domain
        self.robot = robot
        self.mode = MODES[mode]
        # The first estimate of τ before any node is measured: the configuration's.
        self.measured = MeasuredClock(domain.planning.node_time, time_scale)
        self.clock: PlanningClock = self.measured
        self.cancel = cancel or threading.Event()
        self.make_planner = planner_factory or domain.planner
        self.trial = Trial(mode=mode, seed=-1, truth=domain.truth_fields(None))
        self.worker = _new_worker()
        #: Robot time at which the cancel was noticed (and the robot stopped).
        self.t_cancel: float | None = None
        self.agent = AgentWait(robot.clock)  # the robot waiting for the agent (model §9)

    # -- plumbing --------------------------------------------------------------------
    def emit(
        self, event: str, t: float | None = None, at: Point | None = None, **fields: Any
    ) -> None:
        """Record an event at time ``t`` and position ``at`` (default: now, here)."""
        when = self.robot.clock() if t is None else t
        where = self.robot.position() if at is None else at
        self.trial.events.append(trace_event(when, event, where, **fields))

    def _check_cancel(self) -> None:
        if self.cancel.is_set():
            if self.t_cancel is None:
                self.t_cancel = self.robot.clock()
            raise Cancelled

    def _wait(self, fut: Future[Any]) -> Any:
        """Wait for the worker, keeping the control loop alive (cancel, robot)."""
        while not fut.done():
            self._check_cancel()
            wait([fut], timeout=TICK)
        try:
            return fut.result()
        except (Exception, StepOverran) as exc:  # the planner failed or overran: never let
            raise PlannerFailure(_reason(exc)) from None  # it take the robot down

    def _settle(self, fut: Future[Any]) -> Any:
        """After a cancel (robot stopped): the step in flight's result, or ``None``.

        Waits at most :data:`GRACE` wall seconds; a failed step counts as unfinished.
        """
        done, _ = wait([fut], timeout=GRACE)
        if not done or fut.exception() is not None:
            return None
        return fut.result()

    def _account(self, nodes: int, dur: float, moving: float) -> None:
        """Add a planning step of ``dur`` s, ``moving`` s of it with the robot moving."""
        tr = self.trial
        tr.nodes += nodes
        tr.planning_time += dur
        hidden = min(moving, dur)
        tr.hidden_planning_time += hidden
        tr.stopped_planning_time += dur - hidden

    def _stopped_move(self, start: Point, t0: float, speed: float, **extra: Any) -> None:
        """Record the move from ``start`` (begun at ``t0``) to where the robot is now."""
        end = self.robot.position()
        if math.dist(start, end) > 0:
            dur = self.robot.clock() - t0
            self.trial.events.append(move_event(t0, start, end, speed, dur, **extra))

    def _drive(
        self, target: Point, speed: float, length: float | None = None, **extra: Any
    ) -> None:
        """Drive to ``target`` (along a known path of ``length`` if given) and wait.

        On a cancel the robot stops and the move is recorded up to where it stopped.
        """
        start, t0 = self.robot.position(), self.robot.clock()
        straight = math.dist(start, target)
        if length is None or abs(length - straight) <= 1e-9:
            if straight <= 1e-9:
                return
            self.robot.move_towards(target, speed)
        else:
            self.robot.follow(target, length, speed)
        try:
            while self.robot.moving():
                self._check_cancel()
                time.sleep(TICK / 4)
        except Cancelled:
            self.robot.stop()
            self._stopped_move(start, t0, speed, cancelled=True, **extra)
            raise
        self._stopped_move(start, t0, speed, **extra)

    # -- the run --------------------------------------------------------------------
    def run(self) -> Trial:
        """Run until the destination (or cancel); always leaves the robot stopped."""
        tr = self.trial
        if isinstance(self.robot, SimulatedRobot):
            tr.truth = self.d.truth_fields(self.robot.truth)
        log.info("live run started (mode %s)", tr.mode)
        self.agent.section_starts()
        try:
            run_episodes(self)
        except (Cancelled, KeyboardInterrupt):
            self.robot.stop()
            tr.cancelled = True
            self.emit("cancel")
            log.info("live run cancelled")
        except MemoryError:  # outside the planner (its failure falls back): stop here
            self.robot.stop()
            gc.collect()
            tr.cancelled = True
            self.emit("cancel", reason="MemoryError: out of memory")
            log.error("live run stopped: out of memory")
        finally:
            self.robot.stop()
            self.worker.shutdown(wait=False, cancel_futures=True)
        tr.scheduler_time = self.agent.total
        tr.events.sort(key=lambda ev: ev["t"])
        return tr

    # -- the Timeline of pacs.core.episode, in real time ----------------------------
    @property
    def awp(self) -> bool:
        return self.mode.awp

    @property
    def pwa(self) -> bool:
        return self.mode.pwa

    @property
    def overlap(self) -> bool:
        return self.mode.overlap

    def position(self) -> Point:
        return self.robot.position()

    def checkpoint(self) -> None:
        self._check_cancel()

    def new_planner(self, x: Point, state: Any) -> AnytimePlanner:
        return self.make_planner(x, state)

    def count(self, case: Case) -> None:
        self.trial.cases[case] += 1

    def episode(self, planner: AnytimePlanner | None, state: Any) -> tuple[Action, Any]:
        try:
            return plan_episode(self, planner, state)
        except MemoryError as exc:  # pruning or deciding, in this thread: the planner's too
            raise PlannerFailure(_reason(exc)) from None

    def resumed(self, key: Key) -> None:
        self.trial.pwa["resumed"] += 1

    def observed(self, key: Key | None) -> None:
        pass

    def start_pwa(
        self,
        predictions: list[Prediction],
        make: Callable[[Any], AnytimePlanner],
        y: Point,
        budget: float,
    ) -> PwaRun:
        """Planning while acting in the worker thread, on the action's clock (model §9)."""
        x = self.robot.position()
        deadline = ActionDeadline(budget, self.robot.clock)
        res = PwaResult()
        fut = self.worker.submit(
            plan_while_acting, predictions, make, y, budget, self.clock, deadline, res
        )
        return PwaRun(fut, x, deadline, res, budget)

    def generate(self, planner: AnytimePlanner, motion: OverlapMotion | None = None) -> None:
        """Initial FSS computation, standing or driving along ``motion`` (model §6.1).

        The command ends at the pre-FSS segment's end, so the robot stops there
        by itself if the computation outlasts it; it is stopped when the
        computation ends, and the candidates are pruned where it stopped.
        """
        self.agent.waited()
        x = self.robot.position()
        t0 = self.robot.clock()
        v = self.d.body.speed
        if motion is not None and motion.distance > 0.0:
            self.robot.move_towards(along(x, motion.target, motion.distance), v)
        near = None if motion is None else motion.segment(x)
        fut = self.worker.submit(self.clock.run, initial_step(planner, near))

        def record(nodes: int, dur: float) -> None:
            end = self.robot.position()
            moving = math.dist(x, end) / v
            planner.prune(end)
            self._account(nodes, dur, moving)
            self.emit("plan", t=t0, at=x, **initial_plan_fields(planner, end, nodes, dur, motion))
            if end != x:
                self.trial.events.append(move_event(t0, x, end, v, moving, planning=True))

        try:
            nodes, dur = self._wait(fut)
        except Cancelled:
            self.robot.stop()
            res = self._settle(fut)
            if res is None:
                self._interrupted("initial", 0, t0, x, math.dist(x, self.robot.position()) / v)
                self._stopped_move(x, t0, v, planning=True, cancelled=True)
            else:
                record(*res)
            raise
        finally:
            self.robot.stop()
            self.agent.section_starts()
        record(nodes, dur)

    def _interrupted(self, case: str, iteration: int, t0: float, x: Point, moving: float) -> None:
        """A planning step still running after the grace period: what is known of it."""
        dur = self.robot.clock() - t0
        self._account(0, dur, moving)
        self.emit(
            "plan", t=t0, at=x, iteration=iteration, nodes=None, duration=dur, case=case,
            interrupted=True,
        )  # fmt: skip

    def act(
        self, y: Point, state: Any, pwa: PwaRun | None
    ) -> tuple[Observation, dict[Key, AnytimePlanner]]:
        """Drive to ``y`` and observe while planning while acting runs, then stop it.

        Planning while acting ends with the action (model §9): when the
        observation decides the route the robot leaves at once; otherwise what
        finished is collected without waiting for a step still running, whose
        planner is abandoned to a worker of its own. On a cancel, the same.
        """
        self.agent.waited()
        t_act = self.robot.clock()
        try:
            obs = self._observe_at(y, state)
        except Cancelled:
            if pwa is not None:
                self._collect(pwa, t_act, wait=False)
            raise
        if pwa is None:
            return obs, {}
        return obs, self._collect(pwa, t_act, wait=obs.route is None)

    def _collect(self, pwa: PwaRun, t_act: float, wait: bool) -> dict[Key, AnytimePlanner]:
        """Stop planning while acting; record and return what it prepared.

        With ``wait``, work between steps (a count, a planner being built) is
        waited for, being short; a step in flight never is. Only a worker still
        busy is left behind for a new one.
        """
        in_flight, snap = pwa.deadline.stop(functools.partial(_snapshot, pwa))
        if not pwa.future.done() and (in_flight is not None or not wait):
            # The worker finishes (or abandons) on its own; the next steps get a new one.
            self.worker.shutdown(wait=False)
            self.worker = _new_worker()
            res = snap
        else:
            try:
                res = self._wait(pwa.future)
            except PlannerFailure as exc:
                log.warning("planning while acting failed: %s", exc)
                res = snap
                res.planners = {}
        # Its steps ended within the action; the wait for the rest is the agent's (model §9).
        self._record_pwa(res, t_act, pwa.x)
        return res.planners

    def _observe_at(self, y: Point, state: Any) -> Observation:
        """Drive to ``y``, observe there and record it; what the measurement means."""
        self._drive(y, self.d.body.speed)
        self.trial.observations.append(point_list(y))
        t_obs = self.robot.clock()
        m = self.robot.observe()
        self.agent.section_starts()  # interpreting it is waited for
        obs = self.d.interpret(y, state, m)
        self.emit(
            "observe", t=t_obs, duration=self.robot.clock() - t_obs, measurement=m,
            outcome=obs.outcome, bin=obs.key,
        )  # fmt: skip
        return obs

    def _record_pwa(self, res: PwaResult, t_act: float, x: Point) -> None:
        """Trace and metrics of planning while acting: its kept steps, all hidden."""
        tr = self.trial
        tr.events.extend(pwa_plan_events(res, t_act, x))
        self._account(res.nodes, res.step_time, res.step_time)
        tr.pwa["states_predicted"] += res.states_predicted
        tr.pwa["options_run"] += res.options_run

    def iterate(self, planner: AnytimePlanner, dec: Decision, iteration: int) -> None:
        """One refinement iteration, moving along ``z(D_a*)`` at most (robot stopped at the end)."""
        self.agent.waited()
        x = self.robot.position()
        self._iterate_from(planner, dec, iteration, x, self.robot.clock(), x, keep_moving=False)

    def _iterate_from(
        self,
        planner: AnytimePlanner,
        dec: Decision,
        iteration: int,
        x: Point,
        t0: float,
        origin: Point,
        keep_moving: bool,
    ) -> None:
        """One refinement iteration with the robot at ``x`` at ``t0``, decided from ``origin``.

        The command ends at ``z(D_a*)`` from ``origin``: an overrun stops the robot
        there. Without ``keep_moving`` the robot is stopped at the end (``origin`` is
        ``x``); with it (a robot that cannot stop at once deciding from its stopping
        point ``origin``) a decision not to move brakes it (:meth:`_brake`), and it
        keeps its command at the end, which the next decision replaces.
        """
        moves = dec.speed > 0 and dec.d_a > 0
        if moves:
            self.robot.move_towards(along(origin, dec.target, dec.d_a), dec.speed)
        elif keep_moving:
            self._brake()
        # A braking robot covers ground at up to full speed.
        speed = dec.speed if moves or not keep_moving else self.d.body.speed
        fut = self.worker.submit(self.clock.run, planner.iterate)
        try:
            nodes, dur = self._wait(fut)
        except Cancelled:
            self.robot.stop()
            moving = math.dist(x, self.robot.position()) / speed if speed > 0 else 0.0
            settled = self._settle(fut)
            if settled is None:
                self._interrupted(dec.case, iteration, t0, x, moving)
            else:
                self._account(settled[0], settled[1], moving)
                self.emit("plan", t=t0, at=x, **iteration_plan_fields(dec, iteration, *settled))
            self._stopped_move(x, t0, speed, planning=True, cancelled=True)
            raise
        except BaseException:
            self.robot.stop()
            raise
        if not keep_moving:
            self.robot.stop()
        self.agent.section_starts()
        end = self.robot.position()
        moving = math.dist(x, end) / speed if speed > 0 else 0.0
        self._account(nodes, dur, moving)
        self.emit("plan", t=t0, at=x, **iteration_plan_fields(dec, iteration, nodes, dur))
        if end != x:
            self.trial.events.append(move_event(t0, x, end, speed, moving, planning=True))

    def _brake(self) -> None:
        """Start braking without waiting for rest (a robot that stops at once: stop)."""
        self.robot.stop()

    def fallback(self, reason: str, state: Any) -> None:
        """The planner failed: go to the gate point, observe, take the route.

        The robot stops first; the planners' memory (no longer referenced,
        see :func:`~pacs.core.episode.run_episodes`) is collected before anything
        is built, as a failure may have been memory running out.
        """
        self.robot.stop()
        gc.collect()
        tr = self.trial
        tr.fallback = reason
        # A step refused by the limits is reported by the caller; a crash is a warning.
        log.log(
            logging.INFO if refused_step(reason) is not None else logging.WARNING,
            "planner failed (%s): falling back to the tentative plan", reason,
        )  # fmt: skip
        g = self.d.fallback_target()
        self.emit(
            "commit", action="observe", subgoal=point_list(g), case=Case.FALLBACK, reason=reason
        )
        obs = self._observe_at(g, state)
        self.finish(obs.route or self.d.fallback_route())

    def finish(self, route: str) -> None:
        self.agent.waited()
        tr = self.trial
        tr.route = route
        tr.t_decide = self.robot.clock()
        self.emit("decide", route=route)
        for end, length in checked_legs(self.d.route_legs(self.robot.position(), route)):
            self._drive(end, self.d.body.speed, length=length, route=route)
        tr.t_arrive = self.robot.clock()
        self.emit("arrive", route=route)


def _new_worker() -> ThreadPoolExecutor:
    """The planner's worker thread."""
    return ThreadPoolExecutor(max_workers=1, thread_name_prefix="pacs-planner")


@dataclass(frozen=True, slots=True)
class PwaRun:
    """Planning while acting under way in the worker: what the control thread holds."""

    future: Future[PwaResult]
    x: Point  # where the action began
    deadline: ActionDeadline
    result: PwaResult  # filled in place by the worker
    budget: float  # T_pwa (s)


def _snapshot(pwa: PwaRun) -> PwaResult:
    """What planning while acting finished by now (taken under its deadline's lock)."""
    r = pwa.result
    planners = {k: p for k, p in r.planners.items() if k != pwa.deadline.abandoned}
    time_used = min(pwa.deadline.elapsed(), pwa.budget)
    return PwaResult(
        planners, list(r.steps), r.nodes, time_used, r.options_run, r.states_predicted,
        pwa.deadline.abandoned, r.step_time,
    )  # fmt: skip


def _reason(exc: BaseException) -> str:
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


def run_live(
    domain: Domain[Any, Any, Any],
    mode: str = "both",
    seed: int = 1,
    time_scale: float = 20.0,
    truth: Any = None,
    cancel: threading.Event | None = None,
    planner_factory: Callable[[Point, Any], AnytimePlanner] | None = None,
    strict: bool = False,
) -> Trial:
    """A live trial of ``domain`` with a :class:`SimulatedRobot` (its draws).

    ``strict`` checks the rules the docs require of the domain as it runs
    (:mod:`pacs.core.strict`); a broken one falls back, its rule the reason.
    """
    robot = SimulatedRobot(domain, np.random.default_rng(seed), time_scale, truth)
    agent = strict_domain(domain) if strict else domain
    ex = LiveExecutor(agent, robot, mode, time_scale, cancel, planner_factory)
    trial = ex.run()
    trial.seed = seed
    return trial
