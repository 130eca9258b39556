"""Discrete-event simulation of a trial: modes, episodes, replay cache, ``run_trial`` (§8–9).

The event loop is domain-agnostic: it drives an
:class:`~pacs.core.scheduler.AnytimePlanner` of a :class:`~pacs.core.scheduler.Domain`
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
from typing import Any, cast

import numpy as np

from pacs.core.clocks import CLOCKS, MeasuredClock
from pacs.core.config import Clock
from pacs.core.consistency import along
from pacs.core.episode import plan_episode, run_episodes
from pacs.core.geometry import Point, Segment
from pacs.core.overlap import OverlapMotion, PreFss
from pacs.core.scheduler import (
    CASES,
    Action,
    AnytimePlanner,
    Case,
    Decision,
    Domain,
    Key,
    Observation,
    PlanningClock,
    PwaResult,
    initial_step,
    plan_while_acting,
)
from pacs.core.trace import (
    Trial,
    initial_plan_fields,
    iteration_plan_fields,
    move_event,
    point_list,
    pwa_plan_events,
    trace_event,
)

log = logging.getLogger(__name__)


@dataclass(frozen=True, slots=True)
class Mode:
    """Which parallelism is on."""

    awp: bool  # acting while planning
    pwa: bool  # planning while acting
    overlap: bool = False  # acting during the initial FSS computations (model §6.1)


#: Modes of model §8, feeding the CLI: the paper's four, then ours.
MODES: dict[str, Mode] = {
    "sequential": Mode(awp=False, pwa=False),
    "awp": Mode(awp=True, pwa=False),
    "pwa": Mode(awp=False, pwa=True),
    "both": Mode(awp=True, pwa=True),
    "overlap": Mode(awp=True, pwa=True, overlap=True),
}
#: The paper's modes (model §8): what Table 1 reports by default.
PAPER_MODES: tuple[str, ...] = ("sequential", "awp", "pwa", "both")


@dataclass
class _Tally:
    """Metric increments of one episode."""

    nodes: int = 0
    planning_time: float = 0.0
    hidden: float = 0.0
    stopped: float = 0.0
    cases: dict[str, int] = field(default_factory=lambda: dict.fromkeys(CASES, 0))
    states_predicted: int = 0
    options_run: int = 0


@dataclass
class Episode:
    """Planning from one (position, state) until the best plan is executed.

    Deterministic under the modelled clock, so trials that reach the same
    planning problem by the same observations can replay it (see
    :class:`TrialCache`). Event times are relative to the episode's start.

    Attributes:
        events: the episode's trace events.
        duration: time from the start to the commit (s).
        end: robot position at the commit.
        action: what executing ``fp*`` means.
        tally: metric increments.
        prepared: planners prepared by planning while acting, by outcome key.
        overrun: measured planning while acting that outlasted the action (s).
    """

    events: list[dict[str, Any]]
    duration: float
    end: Point
    action: Action
    tally: _Tally
    prepared: dict[Key, AnytimePlanner]
    overrun: float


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


class _QueriesOnTheClock:
    """A planner on the measured clock: work done for a size query is charged where used.

    The scheduler asks for :meth:`~AnytimePlanner.next_nodes` (the AWP decision's
    ``C_all^exp``) and :meth:`~AnytimePlanner.initial_nodes` (PWA's knapsack)
    exactly, as the model defines them. A planner may answer by searching and
    keep the searches for the step that follows, which then runs in less time
    than its work, or by counting (work a real robot would do as well). Here
    the wall time of the queries since the last step is
    carried into the next step's measured duration (:meth:`MeasuredClock.carry`),
    so that a step's duration is all of its computation; the work of a query
    whose step never runs is the oracle's, as under the modelled clock, and is
    not charged.
    """

    __slots__ = ("clock", "inner", "queried")

    def __init__(self, inner: AnytimePlanner, clock: MeasuredClock) -> None:
        self.inner = inner
        self.clock = clock
        self.queried = 0.0  # wall seconds of queries since the last step

    def _query(self, query: Callable[[], int]) -> int:
        t0 = self.clock.timer()
        n = query()
        self.queried += self.clock.timer() - t0
        return n

    def initial_nodes(self) -> int:
        return self._query(self.inner.initial_nodes)

    def pre_fss(self) -> PreFss:
        t0 = self.clock.timer()
        pre = self.inner.pre_fss()
        self.queried += self.clock.timer() - t0
        return pre

    def next_nodes(self) -> int:
        return self._query(self.inner.next_nodes)

    def _step(self, step: Callable[[], int]) -> int:
        self.clock.carry(self.queried)
        self.queried = 0.0
        return step()

    def generate(self, near: Segment | None = None) -> int:
        return self._step(initial_step(self.inner, near))

    def iterate(self) -> int:
        return self._step(self.inner.iterate)

    def __getattr__(self, name: str) -> Any:
        return getattr(self.inner, name)


class _VirtualTimeline:
    """The simulation's timeline: modelled time, analytic motion, replayable episodes.

    The only stateful part of the simulation; the loop itself is
    :func:`pacs.core.episode.run_episodes`.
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
    ) -> None:
        self.domain = domain
        self.mode = mode
        self.clock = clock
        self.trial = trial
        self.rng = rng
        self.truth = truth
        self.cache = cache
        self.t = 0.0
        self.x = domain.start()
        self.path: tuple[Any, ...] = ()
        self.rec = _EpisodeRecorder(self.x)  # the episode being computed
        self.current: Episode | None = None  # the episode being executed

    @property
    def awp(self) -> bool:
        return self.mode.awp

    @property
    def pwa(self) -> bool:
        return self.mode.pwa

    @property
    def overlap(self) -> bool:
        return self.mode.overlap

    def _emit_trial(self, event: str, **fields: Any) -> None:
        self.trial.events.append(trace_event(self.t, event, self.x, **fields))

    def _move(self, to: Point, speed: float, duration: float, **extra: Any) -> None:
        self.trial.events.append(move_event(self.t, self.x, to, speed, duration, **extra))

    # -- one episode (relative time, recorded in self.rec) -------------------------
    def position(self) -> Point:
        return self.rec.x

    def checkpoint(self) -> None:
        pass

    def new_planner(self, x: Point, state: Any) -> AnytimePlanner:
        return self._on_the_clock(self.domain.planner(x, state))

    def _on_the_clock(self, planner: AnytimePlanner) -> AnytimePlanner:
        """Under the measured clock, a query's work is charged to the step using it."""
        if not isinstance(self.clock, MeasuredClock):
            return planner
        return cast(AnytimePlanner, _QueriesOnTheClock(planner, self.clock))

    def emit(self, event: str, **fields: Any) -> None:
        self.rec.emit(event, **fields)

    def count(self, case: Case) -> None:
        self.rec.tally.cases[case] += 1

    def generate(self, planner: AnytimePlanner, motion: OverlapMotion | None = None) -> None:
        ep = self.rec
        v = self.domain.speed
        near = None if motion is None else motion.segment(ep.x)
        nodes, dur = ep.plan_step(self.clock, initial_step(planner, near))
        if motion is None:
            end, moving = ep.x, 0.0
        else:  # driving towards the target, within the pre-FSS's segment (model §6.1)
            end, moving = self._motion(motion.target, v, dur, motion.distance)
        planner.prune(end)
        ep.emit("plan", **initial_plan_fields(planner, end, nodes, dur, motion))
        self._moved(end, v, moving, dur)

    def iterate(self, planner: AnytimePlanner, dec: Decision, iteration: int) -> None:
        ep = self.rec
        nodes, dur = ep.plan_step(self.clock, planner.iterate)
        ep.emit("plan", **iteration_plan_fields(dec, iteration, nodes, dur))
        end, moving = self._motion(dec.target, dec.speed, dur, dec.d_a)
        self._moved(end, dec.speed, moving, dur)

    def _motion(self, target: Point, speed: float, dur: float, limit: float) -> tuple[Point, float]:
        """Where a planning step of ``dur`` s towards ``target`` ends, and how long it moves.

        At ``speed`` (cm/s), never beyond ``limit`` (cm) along the segment, even if
        planning overruns.
        """
        moved = min(speed * dur, limit) if speed > 0.0 else 0.0
        if not moved > 0.0:
            return self.rec.x, 0.0
        moving = moved / speed
        if self.mode.overlap:  # never more hidden than the step (the paper's modes keep
            moving = min(moving, dur)  # their recorded rounding, which can be 1e-17 over)
        return along(self.rec.x, target, moved), moving

    def _moved(self, end: Point, speed: float, moving: float, dur: float) -> None:
        """Record a planning step of ``dur`` s that moved ``moving`` s of it, to ``end``."""
        ep = self.rec
        if moving > 0.0:
            ep.events.append(move_event(ep.t, ep.x, end, speed, moving, planning=True))
            ep.x = end
        ep.tally.hidden += moving
        ep.tally.stopped += dur - moving
        ep.t += dur

    def start_pwa(
        self,
        predictions: list[Any],
        make: Callable[[Any], AnytimePlanner],
        y: Point,
        budget: float,
    ) -> PwaResult:
        """Planning while acting, run now in modelled time (it overlaps the action)."""
        ep = self.rec
        res = plan_while_acting(
            predictions, lambda state: self._on_the_clock(make(state)), y, budget, self.clock
        )
        ep.events.extend(pwa_plan_events(res, ep.t, ep.x))
        tl = ep.tally
        tl.nodes += res.nodes
        tl.planning_time += res.time_used
        tl.hidden += min(res.time_used, budget)
        tl.stopped += max(0.0, res.time_used - budget)
        tl.states_predicted += res.states_predicted
        tl.options_run += res.options_run
        return res

    def episode(self, planner: AnytimePlanner | None, state: Any) -> tuple[Action, Any]:
        """Replay the episode of this observation path, or compute (and cache) it."""
        cache = self.cache
        ep = cache.episodes.get(self.path) if cache is not None else None
        if ep is None:
            self.rec = _EpisodeRecorder(self.x)
            action, res = plan_episode(self, planner, state)
            rec = self.rec
            overrun = 0.0
            prepared: dict[Any, AnytimePlanner] = {}
            if res is not None:
                y = action.target
                budget = math.dist(rec.x, y) / self.domain.speed + self.domain.observation_time
                overrun = max(0.0, res.time_used - budget)
                prepared = res.planners
            ep = Episode(rec.events, rec.t, rec.x, action, rec.tally, prepared, overrun)
            if cache is not None:
                cache.episodes[self.path] = ep
                cache.misses += 1
        elif cache is not None:
            cache.hits += 1
        self._apply(ep)
        self.current = ep
        return ep.action, ep

    def _apply(self, ep: Episode) -> None:
        """Append an episode (computed or replayed) at the current time."""
        tr = self.trial
        for ev in ep.events:
            shifted = dict(ev)
            shifted["t"] = self.t + ev["t"]
            tr.events.append(shifted)
        tl = ep.tally
        tr.nodes += tl.nodes
        tr.planning_time += tl.planning_time
        tr.hidden_planning_time += tl.hidden
        tr.stopped_planning_time += tl.stopped
        for k, n in tl.cases.items():
            tr.cases[k] += n
        tr.pwa["states_predicted"] += tl.states_predicted
        tr.pwa["options_run"] += tl.options_run
        self.t += ep.duration
        self.x = ep.end

    # -- acting (absolute time) ------------------------------------------------------
    def act(self, y: Point, state: Any, pwa: Any) -> tuple[Observation, dict[Key, AnytimePlanner]]:
        d = self.domain
        ep: Episode = pwa
        leg = math.dist(self.x, y) / d.speed
        if leg > 0.0:
            self._move(y, d.speed, leg)
            self.t += leg
            self.x = y
        self.trial.observations.append(point_list(y))
        obs = d.observe(y, state, self.truth, self.rng)
        self._emit_trial(
            "observe",
            duration=d.observation_time,
            measurement=obs.measurement,
            outcome=obs.outcome,
            bin=obs.key,
        )
        self.t += d.observation_time + ep.overrun
        return obs, ep.prepared

    def resumed(self, key: Key) -> None:
        self.trial.pwa["resumed"] += 1

    def observed(self, key: Key | None) -> None:
        self.path = (*self.path, key)

    def fallback(self, reason: str, state: Any) -> None:
        raise RuntimeError(f"the planner failed in a simulation: {reason}")

    def finish(self, route: str) -> None:
        """The route is decided: record it and drive to the destination."""
        tr = self.trial
        tr.route = route
        tr.t_decide = self.t
        self._emit_trial("decide", route=route)
        for end, length in self.domain.route_legs(self.x, route):
            dur = length / self.domain.speed
            self._move(end, self.domain.speed, dur, route=route)
            self.t += dur
            self.x = end
        tr.t_arrive = self.t
        self._emit_trial("arrive", route=route)


class _EpisodeRecorder:
    """Time, position, events and tally of an episode being computed."""

    def __init__(self, x: Point) -> None:
        self.t = 0.0
        self.x = x
        self.events: list[dict[str, Any]] = []
        self.tally = _Tally()

    def emit(self, event: str, **fields: Any) -> None:
        self.events.append(trace_event(self.t, event, self.x, **fields))

    def plan_step(self, clock: PlanningClock, work: Callable[[], int]) -> tuple[int, float]:
        nodes, dur = clock.run(work)
        self.tally.nodes += nodes
        self.tally.planning_time += dur
        return nodes, dur


def run_trial(
    domain: Domain[Any, Any, Any],
    mode: str = "both",
    seed: int = 1,
    truth: Any = None,
    cache: TrialCache | None = None,
) -> Trial:
    """Simulate one trial of ``domain`` in ``mode`` with ``rng = default_rng(seed)``.

    Args:
        domain: the world (e.g. :class:`pacs.gate.GateDomain`).
        mode: a key of :data:`MODES`.
        seed: trial seed; the same seed gives the same draws in every mode.
        truth: fix the hidden truth, e.g. the gate width (the draw is made and replaced).
        cache: episodes to replay (modelled clock only); one per domain and mode.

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
    timeline = _VirtualTimeline(domain, MODES[mode], CLOCKS[clock](tau), trial, rng, drawn, cache)
    run_episodes(timeline)
    # Planning-while-acting steps overlap the move they hide behind: order by time.
    trial.events.sort(key=lambda ev: ev["t"])
    return trial
