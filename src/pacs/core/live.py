"""Live execution: the planner computes in a background worker while a robot moves.

The same scheduling rules as the simulation (:func:`pacs.core.scheduler.decide`,
:func:`pacs.core.scheduler.plan_while_acting`) drive a :class:`Robot` in real time,
with planning times measured and predictions calibrated online from the
measured node rate.

One executor for every robot: :class:`LiveExecutor` is the real-time
:class:`~pacs.core.episode.Timeline` of the one loop; what differs between
robots is the robot's hooks (:class:`~pacs.core.robot.Robot`: the decision
point, braking, the route driven, a report) and the
:class:`~pacs.core.robot.LiveObserver` objects attached to it (the IR-SIM
robot's stray and collision check). Its jobs live in pieces of their own: the
worker thread and the waits for it, with the cancel and the settling of the
step in flight (:mod:`pacs.core.worker`), the bookkeeping shared with the
simulation (:mod:`pacs.core.record`), the fallback (:mod:`pacs.core.fallback`).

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
* a strict run's broken rule (:mod:`pacs.core.strict`) is such a failure too,
  wherever the planner breaks it (a planning step, planning while acting, a
  decision); one ``interpret()`` breaks stops the robot where it is, the run
  cancelled with the rule as its ``reason``;
* cancelling (Ctrl-C, SIGTERM or SIGHUP in ``pacs live``) stops the robot at
  once; the trace is kept complete: the move in flight up to where the robot
  stopped, and the planning done during it (the step in flight is given
  :data:`~pacs.core.worker.GRACE` wall seconds to finish, planning while acting
  starts no new step, and a step still running is recorded as ``interrupted``).

Trace events mean what they mean in the simulation: a ``plan`` event's
``t`` and ``position`` are where its planning step started.

The planner runs in a worker *thread*: the one-step search kernel releases the
GIL, planner state stays in one address space (no copying of trees between
processes), and ``benchmarks/bench_live_worker.py`` measures that the control
loop stays on time with it (see the README).
"""

from __future__ import annotations

import gc
import logging
import math
import threading
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from pacs.core.clocks import AgentWait, MeasuredClock
from pacs.core.consistency import along
from pacs.core.episode import PlannerFailure, plan_episode, run_episodes
from pacs.core.fallback import tentative_plan
from pacs.core.geometry import Point
from pacs.core.modes import MODES
from pacs.core.overlap import OverlapMotion
from pacs.core.protocols import checked_legs
from pacs.core.realtime import ControlLoop, Step
from pacs.core.record import TrialRecorder
from pacs.core.robot import Cancelled, LiveObserver, Robot, SimulatedRobot
from pacs.core.scheduler import (
    Action,
    AnytimePlanner,
    Decision,
    Domain,
    Key,
    Observation,
    PlanningClock,
    Prediction,
    initial_step,
)
from pacs.core.strict import RuleBroken
from pacs.core.strict import strict as strict_domain
from pacs.core.trace import Trial, initial_plan_fields, iteration_plan_fields, point_list
from pacs.core.worker import PlannerWorker, PwaBroken, PwaRun, failure_reason

log = logging.getLogger(__name__)

__all__ = ["Cancelled", "LiveExecutor", "PwaRun", "Robot", "SimulatedRobot", "run_live"]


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
        observers: told of every planning step and action; their reports join
            the robot's in the trial's ``robot`` fields.
    """

    def __init__(
        self,
        domain: Domain[Any, Any, Any],
        robot: Robot,
        mode: str = "both",
        time_scale: float = 10.0,
        cancel: threading.Event | None = None,
        planner_factory: Callable[[Point, Any], AnytimePlanner] | None = None,
        observers: Sequence[LiveObserver] = (),
    ) -> None:
        if mode not in MODES:
            raise ValueError(f"unknown mode {mode!r}")
        self.domain = domain
        self.robot = robot
        self.mode = MODES[mode]
        # The first estimate of τ before any node is measured: the configuration's.
        self.clock: PlanningClock = MeasuredClock(domain.planning.node_time, time_scale)
        self.cancel = cancel or threading.Event()
        self.make_planner = planner_factory or domain.planner
        self.trial = Trial(mode=mode, seed=-1, truth=domain.truth_fields(None))
        self.record = TrialRecorder(self.trial.events)
        self.worker = PlannerWorker(self.cancel, robot.clock)
        self.agent = AgentWait(robot.clock)  # the robot waiting for the agent (model §9)
        self.loop = ControlLoop(robot, self.worker, self.clock, self.record, self.agent, observers)
        self._decided_at: Point | None = None  # the last decision point (cm)

    def emit(
        self, event: str, t: float | None = None, at: Point | None = None, **fields: Any
    ) -> dict[str, Any]:
        """Record an event at time ``t`` (s) and position ``at`` (cm), default now and here."""
        when = self.robot.clock() if t is None else t
        where = self.robot.position() if at is None else at
        return self.record.emit(when, event, where, **fields)

    def run(self) -> Trial:
        """Run until the destination (or cancel); always leaves the robot stopped."""
        tr, robot = self.trial, self.robot
        drawn = robot.drawn_truth()
        if drawn is not None:
            tr.truth = self.domain.truth_fields(drawn)
        log.info("live run started (mode %s)", tr.mode)
        self.agent.section_starts()
        try:
            run_episodes(self)
        except (Cancelled, KeyboardInterrupt, RuleBroken, MemoryError) as exc:
            # Cancelled; a strict rule interpret() broke (the fallback needs it too); memory
            # run out outside the planner (its failure falls back): the robot stops here.
            robot.stop()
            gc.collect()
            tr.cancelled = True
            why = _stop_reason(exc)
            self.emit("cancel") if why is None else self.emit("cancel", reason=why)
            level = logging.ERROR if isinstance(exc, MemoryError) else logging.INFO
            log.log(level, "live run cancelled" if why is None else f"live run stopped: {why}")
        finally:
            robot.stop()
            self.worker.close()
            robot.close()
        self.record.waited(self.agent.total)
        self.record.fill(tr)
        tr.events.sort(key=lambda ev: ev["t"])
        self.loop.run_ended(tr)
        return tr

    # -- the Timeline of pacs.core.episode, in real time ----------------------------
    def position(self) -> Point:
        """Where the scheduler decides from: the robot's decision point."""
        self._decided_at = self.robot.decision_point()
        return self._decided_at

    def travel_time(self, y: Point) -> float:
        """The drive from the last decision point to ``y`` (s); a live robot's turn not counted."""
        x = self.robot.position() if self._decided_at is None else self._decided_at
        body = self.domain.body
        return body.dynamics.straight(math.dist(x, y), body.speed)

    def checkpoint(self) -> None:
        self.worker.checkpoint()

    def new_planner(self, x: Point, state: Any) -> AnytimePlanner:
        return self.make_planner(x, state)

    def episode(self, planner: AnytimePlanner | None, state: Any) -> tuple[Action, Any]:
        try:
            return plan_episode(self, planner, state)
        except MemoryError as exc:  # pruning or deciding, in this thread: the planner's too
            raise PlannerFailure(failure_reason(exc)) from None
        except RuleBroken as exc:  # strict: a cost, an action or predictions, in this thread
            raise PlannerFailure(failure_reason(exc), exc.rule) from None

    def start_pwa(
        self,
        predictions: list[Prediction],
        make: Callable[[Any], AnytimePlanner],
        y: Point,
        budget: float,
    ) -> PwaRun:
        """Planning while acting in the worker thread, on the action's clock (model §9)."""
        x = self.robot.position()
        return self.worker.start_pwa(predictions, make, y, budget, self.clock, x)

    def generate(self, planner: AnytimePlanner, motion: OverlapMotion | None = None) -> None:
        """Initial FSS computation, standing or driving along ``motion`` (model §6.1).

        The command ends at the pre-FSS segment's end, so the robot stops there
        by itself if the computation outlasts it; it is stopped when the
        computation ends, and the candidates are pruned where it stopped.
        """
        self.agent.waited()
        robot, v = self.robot, self.domain.body.speed
        x, t0 = robot.position(), robot.clock()
        near, to, drives = None, x, False
        if motion is not None:
            near = motion.segment(x)
            drives = motion.distance > 0.0
            to = near.end if drives else x

        def done(nodes: int, dur: float, cancelled: bool) -> dict[str, Any]:
            end = robot.position()
            moving = math.dist(x, end) / v
            planner.prune(end)
            self.record.planning_step(nodes, dur, min(moving, dur))
            fields = initial_plan_fields(planner, end, nodes, dur, motion)
            plan = self.emit("plan", t=t0, at=x, **fields)
            if end != x:
                self.record.move(t0, x, end, v, moving, planning=True)
            return plan

        command = (lambda: robot.move_towards(to, v)) if drives else None
        step = Step("initial", "initial", 0, x, t0, v, (x, to))
        self.loop.planning_step(step, command, initial_step(planner, near), done)

    def iterate(self, planner: AnytimePlanner, dec: Decision, iteration: int) -> None:
        """One refinement iteration, commanded to ``z(D_a*)`` (an overrun stops there).

        Stopped at its end, unless the robot keeps moving (:attr:`Robot.keeps_moving`,
        model §6.2): then its command stands until the next decision replaces it.
        """
        robot, keep = self.robot, self.robot.keeps_moving
        if not keep:
            self.agent.waited()
        x, t0 = robot.position(), robot.clock()
        origin = (self._decided_at or x) if keep else x
        moves = dec.speed > 0 and dec.d_a > 0
        to = along(origin, dec.target, dec.d_a) if moves else origin
        # A braking robot covers ground at up to full speed.
        speed = dec.speed if moves or not keep else self.domain.body.speed

        def done(nodes: int, dur: float, cancelled: bool) -> dict[str, Any]:
            end = robot.position()
            moving = math.dist(x, end) / speed if speed > 0 else 0.0
            self.record.planning_step(nodes, dur, min(moving, dur))
            fields = iteration_plan_fields(dec, iteration, nodes, dur)
            plan = self.emit("plan", t=t0, at=x, **fields)
            if cancelled:
                self.loop.stopped_move(x, t0, speed, planning=True, cancelled=True)
            elif end != x:
                self.record.move(t0, x, end, speed, moving, planning=True)
            return plan

        command = (lambda: robot.move_towards(to, dec.speed)) if moves else None
        if keep and not moves:
            command = robot.brake
        allowed = (x, origin, to) if keep else (x, to)
        step = Step("iteration", dec.case, iteration, x, t0, speed, allowed)
        self.loop.planning_step(step, command, planner.iterate, done, stop_at_end=not keep)

    def act(
        self, y: Point, state: Any, pwa: PwaRun | None
    ) -> tuple[Observation, dict[Key, AnytimePlanner]]:
        """Drive to ``y`` and observe while planning while acting runs, then stop it.

        It ends with the action (model §9): a step still running is abandoned to a
        worker of its own, and when the observation decides, the robot leaves at once.
        """
        self.agent.waited()
        t_act = self.robot.clock()
        try:
            obs = self.observe_at(y, state)
        except Cancelled:
            if pwa is not None:
                self._collect(pwa, t_act, wait=False)
            raise
        if pwa is None:
            return obs, {}
        return obs, self._collect(pwa, t_act, wait=obs.route is None)

    def _collect(self, pwa: PwaRun, t_act: float, wait: bool) -> dict[Key, AnytimePlanner]:
        """Stop planning while acting; record and return what it prepared."""
        try:
            res = self.worker.stop_pwa(pwa, wait)
        except PwaBroken as exc:  # strict: what finished is recorded, then the run falls back
            done = exc.result
            self.record.planned_while_acting(done, t_act, pwa.x, done.step_time, done.step_time)
            raise
        # Its steps ended within the action; the wait for the rest is the agent's (model §9).
        self.record.planned_while_acting(res, t_act, pwa.x, res.step_time, res.step_time)
        return res.planners

    def observe_at(self, y: Point, state: Any) -> Observation:
        """Drive to ``y`` (cm), observe there and record it; what the measurement means."""
        self.loop.action_started("observe")
        self.loop.drive(y, self.domain.body.speed)
        self.trial.observations.append(point_list(y))
        t_obs = self.robot.clock()
        m = self.robot.observe()
        self.agent.section_starts()  # interpreting it is waited for
        obs = self.domain.interpret(y, state, m)
        self.emit(
            "observe", t=t_obs, duration=self.robot.clock() - t_obs, measurement=m,
            outcome=obs.outcome, bin=obs.key,
        )  # fmt: skip
        return obs

    def fallback(self, reason: str, state: Any) -> None:
        """The planner failed: :func:`~pacs.core.fallback.tentative_plan`."""
        tentative_plan(self, reason, state)

    def finish(self, route: str) -> None:
        """Drive the decided ``route`` as the robot drives it (:meth:`Robot.route_drive`)."""
        self.agent.waited()
        self.loop.action_started("route")
        tr, robot, v = self.trial, self.robot, self.domain.body.speed
        tr.route = route
        tr.t_decide = robot.clock()
        self.emit("decide", route=route)
        legs = checked_legs(self.domain.route_legs(robot.position(), route))
        drive = robot.route_drive(route, legs)
        for end, length in drive.legs:
            self.loop.drive(end, v, length=length, route=route)
        if drive.rest > 0.0:  # what the robot does not drive of the route's charged length
            robot.sleep(drive.rest)
            self.checkpoint()
        tr.t_arrive = robot.clock()
        self.emit("arrive", route=route)


def _stop_reason(exc: BaseException) -> str | None:
    """Why a live run stopped the robot where it was (``None``: it was cancelled)."""
    if isinstance(exc, Cancelled | KeyboardInterrupt):
        return None
    return "MemoryError: out of memory" if isinstance(exc, MemoryError) else failure_reason(exc)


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
    (:mod:`pacs.core.strict`): one the planner breaks, in a planning step, in
    planning while acting or in a decision, makes the robot fall back to the
    tentative plan, the rule the trial's ``fallback``; one ``interpret()``
    breaks (the fallback needs it too) stops the robot there, the rule the
    ``reason`` of its ``cancel`` event. Either way the trace is complete and
    ``pacs live --strict`` exits 2 naming the rule.
    """
    robot = SimulatedRobot(domain, np.random.default_rng(seed), time_scale, truth)
    agent = strict_domain(domain) if strict else domain
    ex = LiveExecutor(agent, robot, mode, time_scale, cancel, planner_factory)
    trial = ex.run()
    trial.seed = seed
    return trial
