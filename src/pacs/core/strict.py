"""The strict run: what the docs require of a domain, checked while it runs.

As Gymnasium's passive environment checker wraps an environment, :func:`strict`
wraps a :class:`~pacs.core.protocols.Domain` (and every planner it makes) so
that each rule below is checked where the scheduler meets it: a step's node
count against the count asked for just before it (the strict planner asks
``initial_nodes()`` or ``next_nodes()`` itself when the scheduler did not),
costs as they are read (each candidate's too, through the planner's optional
``costs(x)``), the pre-FSS's bounds against the costs ``generate()`` makes
(where the scheduler asked for the pre-FSS: mode overlap), predictions and
interpretations as they are made. The first rule broken ends the run with
:class:`RuleBroken`, one line naming the rule. Each rule is a function of its
own (``check_*``), testable alone and shared with
:func:`pacs.core.check.check_domain`.

What a run cannot see is left to :func:`~pacs.core.check.check_domain`: it
knows nothing of the outcomes an observation decides, so it checks only that
the predicted probabilities sum to at most 1 (a sum of 0.71 where every
outcome is undecided passes), nor does it compare traces or motions.
"""

from __future__ import annotations

import math
from collections.abc import Hashable, Sequence
from typing import Any

import numpy as np

from pacs.core.geometry import Point, Segment
from pacs.core.overlap import PreFss
from pacs.core.protocols import Action, ActionKind, AnytimePlanner, Domain, Observation, Prediction
from pacs.core.resources import is_number

#: How far above 1 the predicted probabilities of an action's outcomes may sum.
PROBABILITY_TOL = 1e-9
#: How far (s) a bound may exceed its candidate's cost, and ``best_cost(x)`` miss the least.
COST_TOL = 1e-9

#: The rules, by name: what each requires (docs/writing-a-domain.md).
RULES: dict[str, str] = {
    "node-count": "a planning step or a count returns an integer number of nodes >= 0",
    "step-count": (
        "generate() searches exactly initial_nodes() and iterate() exactly next_nodes() (at "
        "most, and no lower bound, where the planner's counts_exactly is false), "
        "each asked just before it (by the scheduler, else by the strict run); next_nodes() "
        "and iterate() at least min_next_nodes(); generate(near) (mode overlap) is not "
        "compared, a segment keeping what pruning anywhere in it keeps"
    ),
    "cost": (
        "best_cost(x) and min_new_cost(x) are numbers (inf allowed), never NaN; where the "
        "planner gives costs(x), no candidate's cost is NaN, and best_cost(x) is the least "
        f"of them and the cost of best_target(x)'s candidate (within {COST_TOL:g} s)"
    ),
    "bound": (
        "each pre_fss() bound is at most the cost, with the robot at the root, of every "
        f"candidate generate() makes at its point (+{COST_TOL:g} s); checked where the "
        "planner gives costs(x) and pre_fss() was asked (mode overlap, check_domain)"
    ),
    "fss": "fss() is a finite (n, 2) array with n >= 1, and best_target(x) a finite point",
    "action": "action() returns an Action of an ActionKind at a finite point; a commit a route",
    "prediction": (
        "predictions() are Predictions with distinct hashable keys and probabilities in "
        f"[0, 1] summing to at most 1 (+{PROBABILITY_TOL:g}), the undecided outcomes' share "
        "(whether it is the right share only check_domain sees)"
    ),
    "interpretation": (
        "interpret() returns an Observation: a decided one names a route, an undecided one "
        "has a hashable key and a state"
    ),
    "trial": "a trial's times are finite and >= 0, and it arrives no earlier than it decides",
}


class RuleBroken(ValueError):
    """A domain broke one of :data:`RULES` (one line: the rule and what happened).

    Attributes:
        rule: the rule's name, a key of :data:`RULES`.
    """

    def __init__(self, rule: str, message: str) -> None:
        super().__init__(f"rule {rule!r} broken: {message}")
        self.rule = rule


def check_node_count(what: str, n: Any) -> int:
    """Rule ``node-count``; returns ``n`` as an ``int``."""
    if not isinstance(n, int | np.integer) or isinstance(n, bool) or n < 0:
        raise RuleBroken("node-count", f"{what} returned {n!r}, not a node count >= 0")
    return int(n)


def check_step_count(
    what: str, got: int, predicted: int | None, lower: int | None, exact: bool = True
) -> None:
    """Rule ``step-count``: ``got`` nodes against the count asked for before the step.

    ``exact`` false (a planner whose ``counts_exactly`` is false, as the doors
    world's under bound pruning): the counts are those of the step without
    pruning, of which only ``got ≤ predicted`` holds.
    """
    if predicted is not None and (got != predicted if exact else got > predicted):
        raise RuleBroken("step-count", f"{what} searched {got} nodes, {predicted} were counted")
    if exact and lower is not None and got < lower:
        raise RuleBroken("step-count", f"{what} searched {got} nodes, fewer than its bound {lower}")


def check_cost(what: str, v: Any) -> float:
    """Rule ``cost`` for one value (``inf`` allowed)."""
    if not is_number(v) or math.isnan(v):
        raise RuleBroken("cost", f"{what} is {v!r}")
    return float(v)


def check_costs(what: str, costs: Any) -> None:
    """Rule ``cost`` for the candidates' costs (an array, no NaN)."""
    arr = np.asarray(costs, dtype=float)
    if np.isnan(arr).any():
        bad = np.flatnonzero(np.isnan(arr)).tolist()
        raise RuleBroken("cost", f"{what}: candidates {bad[:5]} cost NaN")


def _aligned(fss: Any, costs: Any) -> tuple[np.ndarray, np.ndarray] | None:
    """``fss()`` and ``costs(x)`` as arrays when they list the same candidates, else ``None``.

    ``costs(x)`` lists the active candidates in the order of ``fss()``, or every
    candidate made, pruned ones included (the gate world's): the two are then
    compared only while none is pruned, when their lengths agree.
    """
    f = np.asarray(fss, dtype=float)
    c = np.asarray(costs, dtype=float)
    if f.ndim != 2 or f.shape[1:] != (2,) or c.shape != (len(f),) or len(f) == 0:
        return None
    return f, c


def _apart(a: float, b: float) -> bool:
    """Whether two costs (s) differ by more than :data:`COST_TOL` (equal infinities agree)."""
    return a != b and not abs(a - b) <= COST_TOL


def check_best(best: float, target: Any, fss: Any, costs: Any) -> None:
    """Rule ``cost``: ``best_cost(x)`` against the candidates' ``costs(x)``.

    ``fp*`` is the least costly candidate and ``best_target(x)`` its first
    subgoal: ``best_cost(x)`` is the least of the costs, and the least of the
    costs of the candidates at ``best_target(x)``.
    """
    both = _aligned(fss, costs)
    if both is None or np.isnan(both[1]).any():
        return
    f, c = both
    least = float(np.min(c))
    if _apart(best, least):
        raise RuleBroken(
            "cost", f"best_cost(x) is {best:.9g} s, the least of costs(x) is {least:.9g} s"
        )
    try:
        at = np.all(f == np.asarray(target, dtype=float), axis=1)
    except (TypeError, ValueError):
        return
    if at.any() and _apart(best, float(np.min(c[at]))):
        raise RuleBroken(
            "cost",
            f"best_cost(x) is {best:.9g} s, but best_target(x)'s candidate costs "
            f"{float(np.min(c[at])):.9g} s",
        )


def check_bounds(pre: Any, fss: Any, costs: Any) -> None:
    """Rule ``bound``: each pre-FSS bound against the costs of the candidates at its point.

    ``fss`` and ``costs`` are the planner's just after ``generate()``, the costs
    with the robot at the root. A point listed twice in the pre-FSS bounds its
    candidates by the lesser bound; a candidate at no pre-FSS point is the
    ``fss`` check's (:func:`pacs.core.check.check_domain`), not this rule's.
    """
    both = _aligned(fss, costs)
    pts = np.asarray(getattr(pre, "points", None), dtype=float)
    bounds = np.asarray(getattr(pre, "bounds", None), dtype=float)
    if both is None or pts.ndim != 2 or pts.shape[1:] != (2,) or bounds.shape != (len(pts),):
        return
    least: dict[tuple[float, float], float] = {}
    for (qx, qy), b in zip(pts.tolist(), bounds.tolist(), strict=True):
        least[(qx, qy)] = min(b, least.get((qx, qy), math.inf))
    for (qx, qy), cost in zip(both[0].tolist(), both[1].tolist(), strict=True):
        b = least.get((qx, qy))
        if b is not None and b > cost + COST_TOL:
            raise RuleBroken(
                "bound",
                f"pre_fss() bounds the candidate at ({qx:g}, {qy:g}) by {b:.9g} s, above its "
                f"cost {cost:.9g} s after generate()",
            )


def check_fss(fss: Any) -> None:
    """Rule ``fss``."""
    arr = np.asarray(fss, dtype=float)
    if arr.ndim != 2 or arr.shape[1:] != (2,) or len(arr) == 0 or not np.isfinite(arr).all():
        raise RuleBroken("fss", f"fss() gave an array of shape {arr.shape} (finite (n, 2))")


def check_point(rule: str, what: str, p: Any) -> None:
    """Rule ``rule`` (``fss`` or ``action``) for a point: two finite numbers."""
    try:
        ok = len(p) == 2 and all(is_number(c) and math.isfinite(c) for c in p)
    except TypeError:
        ok = False
    if not ok:
        raise RuleBroken(rule, f"{what} is {p!r}")


def check_action(a: Any) -> None:
    """Rule ``action``."""
    if not isinstance(a, Action) or not isinstance(a.kind, ActionKind):
        raise RuleBroken("action", f"action() returned {a!r}")
    check_point("action", "action().target", a.target)
    if a.kind is ActionKind.COMMIT and not a.route:
        raise RuleBroken("action", "a commit action names no route")


def check_predictions(preds: Any) -> None:
    """Rule ``prediction``."""
    if not isinstance(preds, Sequence) or not all(isinstance(p, Prediction) for p in preds):
        raise RuleBroken("prediction", f"predictions() returned {preds!r}")
    probs = [p.probability for p in preds]
    if not all(is_number(q) and 0.0 <= q <= 1.0 for q in probs):
        raise RuleBroken("prediction", f"probabilities outside [0, 1]: {probs[:5]}")
    if sum(probs) > 1.0 + PROBABILITY_TOL:
        raise RuleBroken("prediction", f"probabilities sum to {sum(probs):.6g} > 1")
    keys = [p.key for p in preds]
    if not all(isinstance(k, Hashable) for k in keys) or len(set(keys)) != len(keys):
        raise RuleBroken("prediction", "keys are not distinct and hashable")


def check_observation(obs: Any) -> None:
    """Rule ``interpretation``."""
    if not isinstance(obs, Observation):
        raise RuleBroken("interpretation", f"interpret() returned {obs!r}")
    if obs.route is None and (obs.key is None or obs.state is None):
        raise RuleBroken("interpretation", "an undecided observation needs a key and a state")
    if obs.key is not None and not isinstance(obs.key, Hashable):
        raise RuleBroken("interpretation", f"its key {obs.key!r} is not hashable")


def check_trial(t_decide: Any, t_arrive: Any, planning_time: Any) -> None:
    """Rule ``trial``, on a finished trial's metrics."""
    times = (t_decide, t_arrive, planning_time)
    if not all(is_number(v) and math.isfinite(v) and v >= 0 for v in times):
        raise RuleBroken("trial", f"times not finite and >= 0: {times}")
    if t_arrive < t_decide:
        raise RuleBroken("trial", f"arrives at {t_arrive:g} s, before it decides at {t_decide:g} s")


class StrictPlanner:
    """A planner whose answers are checked (see the module); counts asked are remembered.

    Args:
        inner: the domain's planner.
        root: where it was made (cm): the costs the pre-FSS bounds are read there.
    """

    def __init__(self, inner: AnytimePlanner, root: Point | None = None) -> None:
        self.inner = inner
        self.root = root
        self._counted: int | None = None  # the last count asked for the next step
        self._lower: int | None = None
        self._pre: PreFss | None = None  # the pre-FSS asked before generate()

    def initial_nodes(self) -> int:
        self._counted = check_node_count("initial_nodes()", self.inner.initial_nodes())
        return self._counted

    def min_next_nodes(self) -> int:
        self._lower = check_node_count("min_next_nodes()", self.inner.min_next_nodes())
        return self._lower

    def next_nodes(self) -> int:
        n = check_node_count("next_nodes()", self.inner.next_nodes())
        if self._lower is not None and n < self._lower:
            raise RuleBroken("step-count", f"next_nodes() {n} < min_next_nodes() {self._lower}")
        self._counted = n
        return n

    def _step(self, what: str, got: Any) -> int:
        n = check_node_count(what, got)
        exact = bool(getattr(self.inner, "counts_exactly", True))
        check_step_count(what, n, self._counted, self._lower, exact)
        self._counted = self._lower = None
        return n

    def generate(self, near: Segment | None = None) -> int:
        if near is None:
            if self._counted is None:  # the scheduler did not ask (no PWA): ask just before
                self.initial_nodes()
            n = self._step("generate()", self.inner.generate())
        else:
            # Pruned for a segment (mode overlap), the root searches what the segment keeps.
            self._counted = None
            n = self._step("generate(near)", self.inner.generate(near))
        pre, self._pre = self._pre, None
        costs = getattr(self.inner, "costs", None)
        if pre is not None and self.root is not None and callable(costs):
            check_bounds(pre, self.inner.fss(), costs(self.root))
        return n

    def iterate(self) -> int:
        if self._counted is None:  # the scheduler always asks; a caller of its own may not
            self.next_nodes()
        return self._step("iterate()", self.inner.iterate())

    def prune(self, x: Point) -> int:
        self._counted = self._lower = None  # pruning changes what the next step searches
        return self.inner.prune(x)

    def fss(self) -> Any:
        fss = self.inner.fss()
        check_fss(fss)
        return fss

    def best_target(self, x: Point) -> Point:
        p = self.inner.best_target(x)
        check_point("fss", "best_target(x)", p)
        return p

    def best_cost(self, x: Point) -> float:
        v = check_cost("best_cost(x)", self.inner.best_cost(x))
        costs = getattr(self.inner, "costs", None)
        if callable(costs):
            c = costs(x)
            check_costs("costs(x)", c)
            check_best(v, self.inner.best_target(x), self.inner.fss(), c)
        return v

    def min_new_cost(self, x: Point) -> float:
        return check_cost("min_new_cost(x)", self.inner.min_new_cost(x))

    def has_open(self) -> bool:
        return bool(self.inner.has_open())

    def pre_fss(self) -> PreFss:
        self._pre = self.inner.pre_fss()
        return self._pre

    def __getattr__(self, name: str) -> Any:
        return getattr(self.inner, name)


def _unwrap(p: Any) -> Any:
    return p.inner if isinstance(p, StrictPlanner) else p


class StrictDomain:
    """A domain whose agent answers are checked (see the module); the rest passes through."""

    def __init__(self, inner: Domain[Any, Any, Any]) -> None:
        self.inner = inner

    def planner(self, position: Point, state: Any) -> StrictPlanner:
        return StrictPlanner(self.inner.planner(position, state), position)

    def action(self, planner: Any, x: Point) -> Action:
        a = self.inner.action(_unwrap(planner), x)
        check_action(a)
        return a

    def predictions(self, planner: Any, x: Point) -> list[Prediction[Any]]:
        preds = self.inner.predictions(_unwrap(planner), x)
        check_predictions(preds)
        return preds

    def interpret(self, at: Point, state: Any, measurement: Any) -> Observation[Any, Any]:
        obs = self.inner.interpret(at, state, measurement)
        check_observation(obs)
        return obs

    def __getattr__(self, name: str) -> Any:
        return getattr(self.inner, name)


def strict(domain: Domain[Any, Any, Any]) -> Domain[Any, Any, Any]:
    """``domain`` with the rules checked while it runs (idempotent)."""
    if isinstance(domain, StrictDomain):
        return domain
    return StrictDomain(domain)
