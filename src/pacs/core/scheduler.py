"""Parallel scheduling of planning and action (model §6–7).

*Acting while planning* (AWP): at the end of each planning iteration the
scheduler decides between Case 1 (refine while moving at full speed inside the
consistent action space), Case 2a (refine while moving slower, or standing
still, because the consistent segment is short but refining is still worth the
loss) and Case 2b (stop refining and execute the best plan).

*Planning while acting* (PWA): while the robot moves to and observes at the
chosen point, plan ahead for the predicted undecided outcomes, choosing which
planning options to run by an exact 0-1 knapsack.

The scheduler sees planners and domains only through the protocols of
:mod:`pacs.core.protocols` (re-exported here), so another domain can plug in
without touching this module.
"""

from __future__ import annotations

import functools
import logging
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from pacs.core import cancel
from pacs.core.action_time import ActionDeadline, ActionTime, Countdown
from pacs.core.consistency import consistent_distance
from pacs.core.geometry import Point, Segment
from pacs.core.knapsack import BRUTE_FORCE_MAX, FIT_TOL, VALUE_TOL, knapsack
from pacs.core.protocols import (
    Action,
    ActionKind,
    Agent,
    AnytimePlanner,
    Body,
    Domain,
    Environment,
    Key,
    Measurement,
    Observation,
    Prediction,
)

log = logging.getLogger(__name__)


class Case(StrEnum):
    """The AWP decision's vocabulary (model §6); the values are the trace's strings."""

    PLAN = "1"  #: Case 1: keep planning, moving consistently at full speed
    SLOW = "2a"  #: Case 2a: keep planning, slowed to stay within ``D_a*``
    STOP = "stop"  #: Case 2a without consistent motion: plan standing still
    EXECUTE = "2b"  #: Case 2b: execute ``fp*`` now
    DONE = "done"  #: no open nodes: execute ``fp*``
    FALLBACK = "fallback"  #: live runs: the planner failed, the tentative plan runs


#: The cases a trial counts (``Trial.cases``), in report order.
CASES: tuple[Case, ...] = (Case.PLAN, Case.SLOW, Case.EXECUTE, Case.STOP)


class PlanningClock(Protocol):
    """How long planning takes: modelled (``τ·nodes``) or measured."""

    def predict(self, nodes: int) -> float:
        """Predicted duration (s) of work of ``nodes`` nodes: ``C_all^exp``."""
        ...

    def run(self, work: Callable[[], int]) -> tuple[int, float]:
        """Run planning ``work``; return (nodes searched, duration in s)."""
        ...


@dataclass(frozen=True, slots=True)
class Decision:
    """The AWP decision at the end of an iteration (model §6).

    Attributes:
        case: ``"1"``, ``"2a"``, ``"stop"`` (2a without consistent motion),
            ``"2b"`` (execute ``fp*``) or ``"done"`` (no open nodes: execute ``fp*``).
        target: ``y*``, the first subgoal of ``fp*`` (cm).
        d_a: ``D_a*`` (cm).
        d_all: ``D_all = v·C_all^exp`` (cm).
        t_exp: ``C_all^exp`` (s).
        speed: speed during the next iteration (cm/s).
        best_cost: ``C_fp*`` (s).
        min_new_cost: ``C_p*^new`` (s).
        fss: the FSS the decision is consistent with.
    """

    case: Case
    target: Point
    d_a: float
    d_all: float
    t_exp: float
    speed: float
    best_cost: float
    min_new_cost: float
    fss: NDArray[np.float64]

    @property
    def refines(self) -> bool:
        """Whether the planner runs another iteration."""
        return self.case in (Case.PLAN, Case.SLOW, Case.STOP)


def initial_step(planner: AnytimePlanner, near: Segment | None) -> Callable[[], int]:
    """The planner's initial FSS computation as a step, told ``near`` only when there is one.

    A planner written before ``near`` existed (``generate(self)``) still runs
    wherever the robot stands still.
    """
    if near is None:
        return planner.generate
    return functools.partial(planner.generate, near)


def decide(
    planner: AnytimePlanner,
    x: Point,
    clock: PlanningClock,
    *,
    awp: bool,
    speed: float,
    r_min: float,
) -> Decision:
    """Case 1 / 2a / 2b of model §6 (sequential mode: ``awp=False``, so ``D_a* = 0``).

    Args:
        planner: a pruned planner.
        x: robot position (cm).
        clock: the planning clock, asked for ``C_all^exp``, the predicted duration (s)
            of the next iteration (``planner.next_nodes()`` nodes; 0 if none is open).
        awp: whether motion consistent with the FSS is allowed.
        speed: maximum speed ``v`` (cm/s).
        r_min: minimum turning radius of the consistency criterion (cm).
    """
    dec = _decide(planner, x, clock, awp=awp, speed=speed, r_min=r_min)
    log.debug(
        "AWP decision at (%g, %g): case %s, target (%g, %g), D_a* %.6g cm, D_all %.6g cm, "
        "C_all^exp %.6g s, speed %.6g cm/s, C_fp* %.6g s, C_p*^new %.6g s, %d subgoals in FSS",
        x[0], x[1], dec.case, dec.target[0], dec.target[1], dec.d_a, dec.d_all, dec.t_exp,
        dec.speed, dec.best_cost, dec.min_new_cost, len(dec.fss),
    )  # fmt: skip
    return dec


def _finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


def _decide(
    planner: AnytimePlanner,
    x: Point,
    clock: PlanningClock,
    *,
    awp: bool,
    speed: float,
    r_min: float,
) -> Decision:
    fss = planner.fss()
    target = planner.best_target(x)
    c_fp = planner.best_cost(x)
    c_new = planner.min_new_cost(x)
    if not planner.has_open():
        return Decision(Case.DONE, target, 0.0, 0.0, 0.0, 0.0, c_fp, c_new, fss)
    d_a = consistent_distance(x, target, fss, r_min) if awp else 0.0
    if not _finite(d_a, *x, *target):
        log.warning("non-finite consistency input or result: the robot does not move")
        d_a = 0.0  # safety: a value that is not finite never moves the robot
    # Executing now is settled by a lower bound of C_all^exp (every case's test is
    # monotone in it), and then the exact count, which may take searching, is not needed.
    bound = clock.predict(planner.min_next_nodes())
    dec = _case(target, d_a, speed, bound, c_fp, c_new, fss)
    if dec.case is Case.EXECUTE:
        return dec
    return _case(target, d_a, speed, clock.predict(planner.next_nodes()), c_fp, c_new, fss)


def _case(
    target: Point,
    d_a: float,
    speed: float,
    t_exp: float,
    c_fp: float,
    c_new: float,
    fss: NDArray[np.float64],
) -> Decision:
    """Case 1 / 2a / 2b / stop for an open planner, given ``C_all^exp = t_exp`` (s)."""
    d_all = speed * t_exp
    if d_all <= d_a:
        if not _finite(speed, t_exp):
            return Decision(Case.STOP, target, 0.0, d_all, t_exp, 0.0, c_fp, c_new, fss)
        return Decision(Case.PLAN, target, d_a, d_all, t_exp, speed, c_fp, c_new, fss)
    loss = (d_all - d_a) / speed
    if c_new + loss <= c_fp:
        case = Case.SLOW if d_a > 0.0 else Case.STOP
        slow = d_a / t_exp if d_a > 0.0 else 0.0
        if not (_finite(slow) and 0.0 <= slow <= speed * (1.0 + 1e-9)):
            case, d_a, slow = Case.STOP, 0.0, 0.0
        return Decision(case, target, d_a, d_all, t_exp, slow, c_fp, c_new, fss)
    return Decision(Case.EXECUTE, target, d_a, d_all, t_exp, 0.0, c_fp, c_new, fss)


# -- planning while acting ---------------------------------------------------------


@dataclass(frozen=True, slots=True)
class PwaStep:
    """One piece of work done while acting (for the trace)."""

    offset: float  # start, seconds after the action began
    key: Key
    level: int  # 0: initial FSS computation, k: k-th iteration
    nodes: int
    duration: float


@dataclass
class PwaResult:
    """What planning while acting prepared."""

    planners: dict[Key, AnytimePlanner] = field(default_factory=dict)
    steps: list[PwaStep] = field(default_factory=list)
    nodes: int = 0
    time_used: float = 0.0
    options_run: int = 0
    states_predicted: int = 0
    #: The key whose step was running when the action ended (live and measured only).
    abandoned: Key | None = None
    #: The kept steps' durations, summed (s); ``time_used`` also counts the work between.
    step_time: float = 0.0


def plan_while_acting(
    predictions: Sequence[Prediction],
    make_planner: Callable[[Any], AnytimePlanner],
    position: Point,
    budget: float,
    clock: PlanningClock,
    time: ActionTime | None = None,
    result: PwaResult | None = None,
) -> PwaResult:
    """Plan ahead for predicted outcomes within ``budget`` seconds (model §7).

    1. Generate the initial candidates of each predicted state in decreasing
       probability (rounded to 12 decimals; ties by key), stopping at the first
       that does not fit; prune each with the robot at ``position``.
    2. Repeat: the planning options are one iteration of each generated planner
       that still has open nodes, option ``j`` taking ``t_j = C_all^exp`` and
       worth ``P_j·t_j``; drop those that do not fit; run all if they fit
       together, else the exact knapsack's choice; subtract the time used.

    Args:
        predictions: the predicted undecided outcomes.
        make_planner: builds the planner of a predicted state.
        position: where the robot will be when the outcome is known (``y*``).
        budget: ``T_pwa`` (s).
        clock: the planning clock.
        time: how the budget is counted: by default a :class:`Countdown` of the
            steps' durations (the modelled clock); an :class:`ActionDeadline`
            puts everything on the action's clock and stops when it ends,
            abandoning a step still running then (model §9).
        result: filled in place and returned (live, the control thread reads what
            finished once it has stopped ``time``).
    """
    res = PwaResult() if result is None else result
    res.states_predicted = len(predictions)
    left = Countdown(budget) if time is None else time
    prob = {p.key: p.probability for p in predictions}
    order = sorted(predictions, key=lambda p: (-round(p.probability, 12), p.key))
    for pred in order:
        if left.expired():
            break
        planner = make_planner(pred.state)
        if clock.predict(planner.initial_nodes()) > left.left() + FIT_TOL:
            break
        if _run_step(res, left, clock, pred.key, planner, 0, position) is None:
            break
    levels = dict.fromkeys(res.planners, 0)
    while not left.expired():
        opts = _options(res.planners, clock, left)
        if opts is None or not opts:
            break
        remaining = left.left()
        if sum(o[2] for o in opts) <= remaining + FIT_TOL:
            chosen = opts
            log.debug("PWA: all %d planning options fit in %.6g s", len(opts), remaining)
        else:
            pick = knapsack(
                [prob[k] * t for k, _, t in opts],
                [t for _, _, t in opts],
                [n for _, n, _ in opts],
                [k for k, _, _ in opts],
                remaining,
                left.expired,
            )
            chosen = [opts[i] for i in pick]
            log.debug(
                "PWA knapsack: %.6g s left; options (bin, nodes, s) %s; chose bins %s",
                remaining,
                [(k, n, round(t, 9)) for k, n, t in opts],
                [opts[i][0] for i in pick],
            )
            if not chosen:
                # Every option is worth ≤ VALUE_TOL: the empty set ties with the best and
                # has fewer nodes. Nothing would change by looping: stop (model §7.2).
                log.debug("PWA: no option is worth running; stop")
                break
        chosen.sort(key=lambda o: (-round(prob[o[0]], 12), o[0]))
        searched = 0
        for key, _, _ in chosen:
            nodes = _run_step(res, left, clock, key, res.planners[key], levels[key] + 1, position)
            if nodes is None:
                break
            levels[key] += 1
            searched += nodes
        if left.left() < -FIT_TOL:  # a measured run overran its prediction
            break
        if searched == 0:
            # A round that searched no node made no progress: stop (model §7.2). So every
            # round that continues searches a node, and the loop ends.
            log.debug("PWA: the options run searched no node; stop")
            break
    abandoned = left.abandoned
    if abandoned is not None:  # its planner is half-way through a step: not prepared
        res.planners.pop(abandoned, None)
        res.abandoned = abandoned
    res.time_used = left.elapsed() if abandoned is None else min(left.elapsed(), budget)
    log.debug(
        "PWA: %d of %d predicted states planned, %d options run, %d nodes, %.6g of %.6g s used",
        len(res.planners), res.states_predicted, res.options_run, res.nodes, res.time_used, budget,
    )  # fmt: skip
    return res


def _run_step(
    res: PwaResult,
    left: ActionTime,
    clock: PlanningClock,
    key: Key,
    planner: AnytimePlanner,
    level: int,
    position: Point,
) -> int | None:
    """Run ``key``'s step ``level`` (0: its initial FSS computation) and keep it in ``res``.

    Returns:
        The nodes searched, or ``None`` if the action ended before or during it.
    """
    offset = left.elapsed()
    if not left.begin_step(key):
        return None
    try:
        with cancel.scope(left.cancelled):
            nodes, dur = clock.run(planner.generate if level == 0 else planner.iterate)
    except cancel.StepCancelled:
        left.end_step(None)
        return None

    def keep() -> None:
        left.spend(dur)
        planner.prune(position)
        res.steps.append(PwaStep(offset, key, level, nodes, dur))
        res.planners[key] = planner
        res.nodes += nodes
        res.options_run += level > 0
        res.step_time += dur

    return nodes if left.end_step(keep) else None


def _options(
    planners: dict[Key, AnytimePlanner], clock: PlanningClock, left: ActionTime
) -> list[tuple[Key, int, float]] | None:
    """The options that fit alone: (key, ``N_next``, ``C_all^exp``); ``None`` once expired."""
    todo = []
    for key, planner in planners.items():
        if left.expired():
            return None
        if not planner.has_open():
            continue
        if clock.predict(planner.min_next_nodes()) > left.left() + FIT_TOL:
            continue  # even its lower bound does not fit: no exact count needed
        todo.append((key, planner))
    opts = []
    for lo in range(0, len(todo), COUNT_CHUNK):
        if left.expired():
            return None
        chunk = todo[lo : lo + COUNT_CHUNK]
        counts = next_nodes_of([p for _, p in chunk])
        for (key, _), n in zip(chunk, counts, strict=True):
            t = clock.predict(n)
            if t <= left.left() + FIT_TOL:
                opts.append((key, n, t))
    return opts


#: Planners whose next iterations are counted in one call (planning while acting asks
#: whether its action has ended between two such calls).
COUNT_CHUNK = 64


def next_nodes_of(planners: Sequence[AnytimePlanner]) -> list[int]:
    """``next_nodes()`` of each planner, counted together where their class can.

    A planner class may offer ``next_nodes_many(planners) -> list[int]``, a class
    method giving the same counts for many of its planners in one call (the
    doors world counts their open nodes in one pass); otherwise each is asked.
    """
    if not planners:
        return []
    many = getattr(type(planners[0]), "next_nodes_many", None)
    if many is not None and all(type(p) is type(planners[0]) for p in planners):
        return [int(n) for n in many(list(planners))]
    return [p.next_nodes() for p in planners]


__all__ = [
    "BRUTE_FORCE_MAX",
    "CASES",
    "COUNT_CHUNK",
    "FIT_TOL",
    "VALUE_TOL",
    "Action",
    "ActionDeadline",
    "ActionKind",
    "ActionTime",
    "Agent",
    "AnytimePlanner",
    "Body",
    "Case",
    "Countdown",
    "Decision",
    "Domain",
    "Environment",
    "Key",
    "Measurement",
    "Observation",
    "PlanningClock",
    "Prediction",
    "PwaResult",
    "PwaStep",
    "decide",
    "knapsack",
    "next_nodes_of",
    "plan_while_acting",
]
