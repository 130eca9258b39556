"""Discrete-event simulation of a trial: modes, episodes, replay cache, ``run_trial`` (§8–9).

The event loop is domain-agnostic: it drives an
:class:`~pacs.core.protocols.AnytimePlanner` of a :class:`~pacs.core.protocols.Domain`
with the AWP decision of :func:`~pacs.core.scheduler.decide` and the PWA schedule of
:func:`~pacs.core.scheduler.plan_while_acting`. Time is modelled (``τ·nodes``) by
default, so a seed fixes the whole trial: the same seed gives the same trace,
byte for byte.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pacs.core.action_time import ActionDeadline
from pacs.core.clocks import CLOCKS, AgentWait, MeasuredClock
from pacs.core.config import Clock
from pacs.core.consistency import along
from pacs.core.episode import plan_episode, run_episodes
from pacs.core.geometry import Point
from pacs.core.modes import MODES, PAPER_MODES, Mode
from pacs.core.motion import (
    Moving,
    Pose,
    Stop,
    heading_of,
    ride,
    route_time,
    stop_after,
    turn_angle,
)
from pacs.core.overlap import OverlapMotion
from pacs.core.protocols import checked_legs
from pacs.core.record import TrialRecorder
from pacs.core.scheduler import (
    Action,
    AnytimePlanner,
    Decision,
    Domain,
    Key,
    Observation,
    PlanningClock,
    PwaResult,
    initial_step,
    plan_while_acting,
)
from pacs.core.strict import check_trial
from pacs.core.strict import strict as strict_domain
from pacs.core.trace import (
    Trial,
    initial_plan_fields,
    iteration_plan_fields,
    point_list,
)

log = logging.getLogger(__name__)

__all__ = ["MODES", "PAPER_MODES", "Mode", "TrialCache", "run_trial"]


@dataclass
class Episode:
    """Planning from one (position, state) until the best plan is executed.

    Deterministic under the modelled clock, so trials that reach the same
    planning problem by the same observations can replay it (see
    :class:`TrialCache`). Event times are relative to the episode's start.

    Attributes:
        record: the episode's events and tallies (times from its start).
        duration: time from the start to the commit (s).
        end: robot position at the commit.
        heading: the robot's heading there (rad; a driving robot's, model §6.3).
        drive: the command a robot that keeps moving is still driving there.
        action: what executing ``fp*`` means.
        prepared: planners prepared by planning while acting, by outcome key.
        overrun: measured planning while acting that outlasted the action (s).
    """

    record: TrialRecorder
    duration: float
    end: Point
    action: Action
    prepared: dict[Key, AnytimePlanner]
    overrun: float
    heading: float = 0.0
    drive: _Drive | None = None


class TrialCache:
    """Episodes of trials of one domain and mode, keyed by the observed outcomes.

    Under the modelled clock an episode depends only on the outcomes observed
    before it (which fix the position, the planning state and the planner), so
    replaying it changes nothing in the results; a test checks traces with and
    without the cache byte for byte. Each cached planner is refined at most
    once: the episode that resumes it is cached as soon as it is computed.
    """

    def __init__(self) -> None:
        self.episodes: dict[tuple[Any, ...], Episode] = {}
        self.hits = 0
        self.misses = 0


@dataclass(frozen=True, slots=True)
class _Drive:
    """A command a robot that keeps moving is driving (model §6.3): its :func:`ride` and age."""

    start: Moving
    target: Point | None
    length: float
    cap: float
    elapsed: float
    now: Moving


@dataclass
class _Computing:
    """The episode being computed: its time from its start (s), the robot's place (cm)."""

    x: Point
    heading: float
    t: float = 0.0
    record: TrialRecorder = field(default_factory=TrialRecorder)
    drive: _Drive | None = None  # keep moving: the command being driven


class _VirtualTimeline:
    """The simulation's timeline: modelled time, analytic motion, replayable episodes.

    The only stateful part of the simulation; the loop itself is
    :func:`pacs.core.episode.run_episodes`.

    On the measured clock, everything the agent computes between two robot
    events is on the robot's clock, as it is live (model §9): the wall time
    since the last robot event ended (a planning step, the observation, planning
    while acting) is charged, the robot standing, when the next one begins
    (:meth:`_wait_for_agent`). The environment's work (drawing a measurement)
    is not the robot's and is left out.
    """

    def __init__(
        self,
        domain: Domain[Any, Any, Any],
        mode: Mode,
        clock: PlanningClock,
        trial: Trial,
        rng: np.random.Generator,
        truth: Any,
        cache: TrialCache | None,
        keep_moving: bool = False,
    ) -> None:
        self.domain = domain
        self.mode = mode
        self.clock = clock
        self.trial = trial
        self.trial_record = TrialRecorder(trial.events)
        self.rng = rng
        self.truth = truth
        self.cache = cache
        self.t = 0.0
        self.x = domain.start()
        self.dynamics = domain.body.dynamics
        #: Keep moving between refinement iterations (model §6.3): a driving robot only.
        self.keep_moving = keep_moving and not self.dynamics.ideal
        self.drive: _Drive | None = None  # the command still driven after an episode
        #: The robot's heading (rad): a driving robot's turns depend on it (model §6.3).
        self.heading = domain.body.heading
        self.path: tuple[Any, ...] = ()  # the outcomes observed so far (the replay key)
        self.ep = _Computing(self.x, self.heading)  # the episode being computed
        self.measured = clock if isinstance(clock, MeasuredClock) else None
        self.in_episode = False
        # On the measured clock, the robot waits for the agent's work between its events.
        self.agent = None if self.measured is None else AgentWait(self._now)

    @property
    def record(self) -> TrialRecorder:
        """What is being recorded: the episode being computed, or else the trial."""
        return self.ep.record if self.in_episode else self.trial_record

    def _now(self) -> float:
        """The measured clock's wall time, in robot seconds."""
        assert self.measured is not None
        return self.measured.timer() * self.measured.scale

    def _section_starts(self) -> None:
        """A robot event ended: the agent's work from now on is waited for."""
        if self.agent is not None:
            self.agent.section_starts()

    def _wait_for_agent(self) -> None:
        """A robot event begins: the robot stood while the agent computed since the mark."""
        if self.agent is None:
            return
        waited = self.agent.waited()
        if waited > 0.0:
            self._drive_on(waited)  # a robot that keeps moving drives on meanwhile
        if self.in_episode:
            self.ep.t += waited
        else:
            self.t += waited
        self.record.waited(waited)

    def _emit_trial(self, event: str, **fields: Any) -> None:
        self.trial_record.emit(self.t, event, self.x, **fields)

    def _move(self, to: Point, speed: float, duration: float, **extra: Any) -> None:
        self.trial_record.move(self.t, self.x, to, speed, duration, **extra)

    # -- one episode (relative time, recorded in self.ep) -------------------------
    def position(self) -> Point:
        """Where decisions are taken: a robot that keeps moving decides from its stopping point.

        It is committed to it at once (it brakes towards it while the decision is
        made, and so never passes it), as the IR-SIM robot is (model §6.2).
        """
        drive = self.ep.drive
        if drive is None:
            return self.ep.x
        if drive.target is not None:
            self.ep.drive = _Drive(drive.now, None, 0.0, 0.0, 0.0, drive.now)
        return drive.now.stopping_point(self.dynamics.accel)

    def travel_time(self, y: Point) -> float:
        x, v = self.ep.x, self.domain.body.speed
        if self.dynamics.ideal:
            return math.dist(x, y) / v
        drive = self.ep.drive
        if drive is not None:
            z0 = drive.now.stopping_point(self.dynamics.accel)
            return ride(drive.now, y, math.dist(z0, y), v, self.dynamics, math.inf).total
        return route_time(Pose(*x, self.ep.heading), [y], v, self.dynamics)[0]

    def checkpoint(self) -> None:
        pass

    def new_planner(self, x: Point, state: Any) -> AnytimePlanner:
        return self.domain.planner(x, state)

    def emit(self, event: str, **fields: Any) -> None:
        self._wait_for_agent()
        self.ep.record.emit(self.ep.t, event, self.ep.x, **fields)

    def generate(self, planner: AnytimePlanner, motion: OverlapMotion | None = None) -> None:
        ep = self.ep
        v = self.domain.body.speed
        near = None if motion is None else motion.segment(ep.x)
        self._wait_for_agent()
        nodes, dur = self.clock.run(initial_step(planner, near))
        self._section_starts()
        if motion is None:
            end, moving, after = ep.x, 0.0, None
        else:  # driving towards the target, within the pre-FSS's segment (model §6.1)
            end, moving, after = self._motion(motion.target, v, dur, motion.distance)
        planner.prune(end)
        ep.record.emit(ep.t, "plan", ep.x, **initial_plan_fields(planner, end, nodes, dur, motion))
        self._moved(end, v, nodes, moving, dur, after)

    def iterate(self, planner: AnytimePlanner, dec: Decision, iteration: int) -> None:
        ep = self.ep
        self._wait_for_agent()
        nodes, dur = self.clock.run(planner.iterate)
        self._section_starts()
        fields = iteration_plan_fields(dec, iteration, nodes, dur)
        if ep.drive is not None:  # keeps moving: decided from its stopping point, not from x
            fields["decided_at"] = point_list(ep.drive.now.stopping_point(self.dynamics.accel))
        ep.record.emit(ep.t, "plan", ep.x, **fields)
        if self.keep_moving:
            self._ride_step(dec, nodes, dur)
            return
        end, moving, after = self._motion(dec.target, dec.speed, dur, dec.d_a)
        self._moved(end, dec.speed, nodes, moving, dur, after)

    def _ride_step(self, dec: Decision, nodes: int, dur: float) -> None:
        """An iteration of a robot that keeps moving: its command stands until the next one.

        The command (model §6.3): from the stopping point the decision was taken
        at, ``D_a*`` towards ``y*`` at the decision's speed (or braking, when the
        iteration does not move); the robot is not braked when the step ends.
        """
        ep = self.ep
        moves = dec.speed > 0.0 and dec.d_a > 0.0
        now = Moving(Pose(*ep.x, ep.heading)) if ep.drive is None else ep.drive.now
        ep.drive = _Drive(now, dec.target if moves else None, dec.d_a, dec.speed, 0.0, now)
        moving = self._drive_on(dur, planning=True)
        ep.record.planning_step(nodes, dur, moving)
        ep.t += dur

    def _drive_on(self, seconds: float, planning: bool = False) -> float:
        """Advance the command a robot that keeps moving drives by ``seconds``.

        Returns:
            How long of it the robot turned or drove (s); 0 without a command.
        """
        drive = self.ep.drive if self.in_episode else self.drive
        if drive is None:
            return 0.0
        r = ride(drive.start, drive.target, drive.length, drive.cap, self.dynamics,
                 drive.elapsed + seconds)  # fmt: skip
        moving = max(0.0, r.moving - drive.elapsed)
        after = _Drive(drive.start, drive.target, drive.length, drive.cap,
                       drive.elapsed + seconds, r.state)  # fmt: skip
        left = after if r.state.speed > 0.0 or r.state.facing is not None else None
        end = r.state.pose
        if self.in_episode:
            ep = self.ep
            if moving > 0.0:
                ep.record.move(ep.t, ep.x, end.point, drive.cap or self.domain.body.speed,
                               moving, planning=planning)  # fmt: skip
            ep.x, ep.heading, ep.drive = end.point, end.heading, left
        else:
            if moving > 0.0:
                self._move(end.point, drive.cap or self.domain.body.speed, moving)
            self.x, self.heading, self.drive = end.point, end.heading, left
        return moving

    def _motion(
        self, target: Point, speed: float, dur: float, limit: float
    ) -> tuple[Point, float, Stop | None]:
        """Where a planning step of ``dur`` s towards ``target`` ends, and how long it moves.

        At ``speed`` (cm/s), never beyond ``limit`` (cm) along the segment, even if
        planning overruns. A driving robot (model §6.3) turns, ramps and brakes to
        rest when the step ends: its :class:`~pacs.core.motion.Stop` is returned too.
        """
        if not self.dynamics.ideal:
            if not (speed > 0.0 and limit > 0.0):
                return self.ep.x, 0.0, None
            cut = stop_after(
                Pose(*self.ep.x, self.ep.heading), target, limit, speed, self.dynamics, dur
            )
            return cut.pose.point, cut.moving, cut
        moved = min(speed * dur, limit) if speed > 0.0 else 0.0
        if not moved > 0.0:
            return self.ep.x, 0.0, None
        moving = moved / speed
        if self.mode.overlap:  # never more hidden than the step (the paper's modes keep
            moving = min(moving, dur)  # their recorded rounding, which can be 1e-17 over)
        return along(self.ep.x, target, moved), moving, None

    def _moved(
        self, end: Point, speed: float, nodes: int, moving: float, dur: float, cut: Stop | None
    ) -> None:
        """Record a planning step of ``dur`` s that moved ``moving`` s of it, to ``end``.

        A driving robot's step ends when the robot is at rest, ``cut.braking`` later.
        """
        ep = self.ep
        braking = 0.0 if cut is None else cut.braking
        if moving > 0.0:
            ep.record.move(ep.t, ep.x, end, speed, moving + braking, planning=True)
            ep.x = end
        if cut is not None:
            ep.heading = cut.pose.heading
        ep.record.planning_step(nodes, dur, moving)
        ep.t += dur + braking

    def start_pwa(
        self,
        predictions: list[Any],
        make: Callable[[Any], AnytimePlanner],
        y: Point,
        budget: float,
    ) -> PwaResult:
        """Planning while acting, run now (it overlaps the action that follows).

        On the measured clock its budget is the action's time, everything included
        (:class:`~pacs.core.action_time.ActionDeadline`).
        """
        ep = self.ep
        self._wait_for_agent()  # the predictions: the robot waits for them to start
        deadline = None if self.measured is None else ActionDeadline(budget, self._now)
        res = plan_while_acting(predictions, make, y, budget, self.clock, deadline)
        self._section_starts()  # its time is the action's
        if self.measured is None:  # the paper's countdown: its steps' time, all of it
            used, hidden = res.time_used, min(res.time_used, budget)
        else:  # its kept steps, ended within the action; waiting past it is the agent's
            used = hidden = res.step_time
        ep.record.planned_while_acting(res, ep.t, ep.x, used, hidden)
        return res

    def episode(self, planner: AnytimePlanner | None, state: Any) -> tuple[Action, Any]:
        """Replay the episode of this observation path, or compute (and cache) it."""
        cache = self.cache
        ep = cache.episodes.get(self.path) if cache is not None else None
        if ep is None:
            self.ep = _Computing(self.x, self.heading, drive=self.drive)
            self.in_episode = True
            try:
                action, res = plan_episode(self, planner, state)
            finally:
                self.in_episode = False
            done = self.ep
            overrun = 0.0
            prepared: dict[Any, AnytimePlanner] = {}
            if res is not None:
                y = action.target
                budget = self.travel_time(y) + self.domain.body.observation_time
                overrun = max(0.0, res.time_used - budget)
                prepared = res.planners
            ep = Episode(
                done.record, done.t, done.x, action, prepared, overrun, done.heading, done.drive
            )
            if cache is not None:
                cache.episodes[self.path] = ep
                cache.misses += 1
        elif cache is not None:
            cache.hits += 1
        self.trial_record.add(ep.record, self.t)  # computed or replayed, at the current time
        self.t += ep.duration
        self.x = ep.end
        self.heading = ep.heading
        self.drive = ep.drive
        return ep.action, ep

    # -- acting (absolute time) ------------------------------------------------------
    def act(self, y: Point, state: Any, pwa: Any) -> tuple[Observation, dict[Key, AnytimePlanner]]:
        """Drive to ``y``, observe, and extend the replay path with the outcome."""
        d = self.domain
        ep: Episode = pwa
        self._wait_for_agent()
        if self.drive is not None:  # keeps moving: drives on to y, or brakes, turns and goes
            self._ride_to(y)
        elif math.dist(self.x, y) > 0.0:
            self._drive(y, math.dist(self.x, y))
        self.trial.observations.append(point_list(y))
        m = d.measure(y, self.truth, self.rng)
        self._section_starts()  # the observation ended: interpreting it is waited for
        obs = d.interpret(y, state, m)
        self._emit_trial(
            "observe",
            duration=d.body.observation_time,
            measurement=obs.measurement,
            outcome=obs.outcome,
            bin=obs.key,
        )
        # Planning while acting that outlasted the action is waited for, unless the
        # observation decided the route (measured clock: the robot leaves at once).
        overrun = ep.overrun if self.measured is None or obs.route is None else 0.0
        self.t += d.body.observation_time + overrun
        if self.measured is not None:
            self.trial_record.waited(overrun)
        self.path = (*self.path, obs.key)
        return obs, ep.prepared

    def _ride_to(self, y: Point | None) -> None:
        """A robot that keeps moving drives on to ``y`` and stops there (``None``: brakes)."""
        assert self.drive is not None
        now, v = self.drive.now, self.domain.body.speed
        z0 = now.stopping_point(self.dynamics.accel)
        ahead = 0.0 if y is None else math.dist(z0, y)
        r = ride(now, y, ahead, v, self.dynamics, math.inf)
        end = r.state.pose.point if y is None else y
        self._move(end, v, r.total)
        self.t += r.total
        self.x, self.heading, self.drive = end, r.state.pose.heading, None

    def _drive(self, end: Point, length: float, **extra: Any) -> None:
        """Drive ``length`` (cm) to ``end`` at full speed (model §6.3 for a driving robot).

        The paper's robot takes ``length / v``; a driving robot first turns to face
        ``end`` (when it is not there), then drives ``length`` from rest to rest.
        """
        v = self.domain.body.speed
        if self.dynamics.ideal:
            dur = length / v
        else:
            dur = self.dynamics.straight(length, v)
            if math.dist(self.x, end) > 0.0:
                direction = heading_of(self.x, end)
                dur += self.dynamics.turn(turn_angle(self.heading, direction))
                self.heading = direction
        self._move(end, v, dur, **extra)
        self.t += dur
        self.x = end

    def fallback(self, reason: str, state: Any) -> None:
        raise RuntimeError(f"the planner failed in a simulation: {reason}")

    def finish(self, route: str) -> None:
        """The route is decided: record it and drive to the destination."""
        tr = self.trial
        self._wait_for_agent()
        tr.route = route
        tr.t_decide = self.t
        self._emit_trial("decide", route=route)
        if self.drive is not None:  # keeps moving: the route starts from rest, where it stops
            self._ride_to(None)
        legs = checked_legs(self.domain.route_legs(self.x, route))
        self._wait_for_agent()
        for end, length in legs:
            self._drive(end, length, route=route)
        tr.t_arrive = self.t
        self._emit_trial("arrive", route=route)


def run_trial(
    domain: Domain[Any, Any, Any],
    mode: str = "both",
    seed: int = 1,
    truth: Any = None,
    cache: TrialCache | None = None,
    strict: bool = False,
    time_scale: float = 1.0,
    keep_moving: bool = False,
) -> Trial:
    """Simulate one trial of ``domain`` in ``mode`` with ``rng = default_rng(seed)``.

    Args:
        domain: the world (e.g. :class:`pacs.gate.GateDomain`).
        mode: a key of :data:`MODES`.
        seed: trial seed; the same seed gives the same draws in every mode.
        truth: fix the hidden truth, e.g. the gate width (the draw is made and replaced).
        cache: episodes to replay (modelled clock only); one per domain and mode.
        strict: check the rules the docs require of the domain as it runs
            (:mod:`pacs.core.strict`): the first broken ends the trial with
            :class:`~pacs.core.strict.RuleBroken`.
        time_scale: on the measured clock, robot seconds per wall second of
            computation (as in a live run at ``--time-scale``; 1 otherwise).
        keep_moving: a driving robot (model §6.3) is not braked between refinement
            iterations; each decision is taken from its stopping point (no effect on
            the paper's robot).

    The planning clock is ``domain.planning``'s: its ``clock`` with ``τ = node_time``.
    """
    if mode not in MODES:
        raise ValueError(f"unknown mode {mode!r} (choose from {', '.join(MODES)})")
    rng = np.random.default_rng(seed)
    trial = Trial(mode=mode, seed=seed, truth=domain.truth_fields(None))
    clock, tau = domain.planning.clock, domain.planning.node_time
    if cache is not None and clock != Clock.MODELLED:
        raise ValueError("episodes can be replayed only under the modelled clock")
    drawn = domain.draw_truth(rng, truth)
    trial.truth = domain.truth_fields(drawn)
    if not (math.isfinite(time_scale) and time_scale > 0):
        raise ValueError(f"time scale must be positive and finite, got {time_scale!r}")
    agent = strict_domain(domain) if strict else domain
    planning = CLOCKS[clock](tau)
    if time_scale != 1.0:
        if not isinstance(planning, MeasuredClock):
            raise ValueError("a time scale applies to the measured clock only")
        planning.scale = time_scale
    timeline = _VirtualTimeline(
        agent, MODES[mode], planning, trial, rng, drawn, cache, keep_moving=keep_moving
    )
    run_episodes(timeline)
    timeline.trial_record.fill(trial)
    # Planning-while-acting steps overlap the move they hide behind: order by time.
    trial.events.sort(key=lambda ev: ev["t"])
    if strict:
        check_trial(trial.t_decide, trial.t_arrive, trial.planning_time)
    return trial
