"""``check_domain``: a conformance suite for any :class:`~pacs.core.protocols.Domain`.

Modelled on Gymnasium's environment checker: it runs the domain through the
protocol and the simulation and reports every rule broken, in one
:class:`DomainCheckError`. What it checks:

* protocol types: finite speeds and times, a finite start point, a hashable
  state, planners that count nodes in non-negative integers, actions of an
  :class:`~pacs.core.protocols.ActionKind`, JSON truth fields;
* predicted outcome probabilities are finite, in ``[0, 1]``, sum to at most 1,
  with distinct hashable keys;
* an observation's interpretation lands in a predicted state, or is reported
  (as a warning) as unpredicted; a decided one names a route;
* every rule of the strict run (:mod:`pacs.core.strict`: each step's node count
  against the count asked for just before it, costs never NaN, the pre-FSS's
  bounds at most the costs, predictions and interpretations at every step), on
  the first planner and in trials of every mode;
* the predicted probabilities of the first observation against the frequency
  of undecided outcomes among ``draws`` simulated ones (a sum of 0.71 where
  every outcome is undecided is caught; the strict run, which knows nothing of
  the decided outcomes, checks only that it is at most 1);
* determinism: the same seed gives the same trace, byte for byte, in every mode;
* motion while planning never leaves the consistent segment ``z(D_a*)`` and
  every commit's subgoal is in its FSS.

A rule broken in many trials is reported once, where it was first broken, with
the number of runs that broke it. A planner without the optional ``costs(x)``
is reported as a warning: a NaN in one candidate's cost (that ``best_cost``
skips, as Python's ``min`` does) and bounds above costs cannot be checked.
"""

from __future__ import annotations

import json
import logging
import math
from collections.abc import Hashable, Sequence
from typing import Any

import numpy as np

from pacs.core.config import PlanningConfig
from pacs.core.consistency import is_consistent
from pacs.core.modes import MODES
from pacs.core.scheduler import Action, ActionKind, Body, Domain
from pacs.core.sim import run_trial
from pacs.core.strict import RuleBroken, StrictPlanner, check_observation

#: The warning for a planner without ``costs(x)`` (optional; what it leaves unchecked).
NO_COSTS = (
    "the planner has no costs(x): a NaN in one candidate's cost and pre-FSS bounds above "
    "costs cannot be checked (AnytimePlanner's optional costs)"
)

log = logging.getLogger(__name__)


class DomainCheckError(AssertionError):
    """A domain breaks the protocol's rules (every problem, one per line)."""


def _finite(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def check_domain(
    domain: Domain[Any, Any, Any], seeds: Sequence[int] = (1, 2, 3), draws: int = 400
) -> list[str]:
    """Check ``domain`` against the protocol; return the warnings.

    The warnings are the unpredicted outcomes, and :data:`NO_COSTS` for a
    planner without ``costs(x)``.

    Args:
        domain: the domain to check.
        seeds: trial seeds run in every mode (each twice, for determinism).
        draws: simulated observations drawn at the first action to check interpretation.

    Raises:
        DomainCheckError: listing every rule broken, each once (a rule broken in
            several runs says in how many: ``(in 16 runs)``).
    """
    problems: list[str] = []
    warnings: list[str] = []
    if not isinstance(getattr(domain, "planning", None), PlanningConfig):
        problems.append("planning must be a PlanningConfig (the domain's make takes planning=)")
    body = getattr(domain, "body", None)
    if not isinstance(body, Body):
        problems.append(f"body must be a Body (speed, turning radius, observation time): {body!r}")
    else:
        for name in ("speed", "observation_time", "min_turning_radius"):
            v = getattr(body, name)
            if not (_finite(v) and v >= 0) or (name == "speed" and v <= 0):
                problems.append(
                    f"body.{name} must be a finite non-negative number (speed positive): {v!r}"
                )
    if problems:  # no trial can run without them
        raise DomainCheckError("\n".join(problems))
    x = domain.start()
    if not (len(x) == 2 and all(_finite(c) for c in x)):
        problems.append(f"start() must be a finite point (x, y), got {x!r}")
        raise DomainCheckError("\n".join(problems))
    state = domain.initial_state()
    if not isinstance(state, Hashable):
        problems.append(f"initial_state() must be hashable, got {type(state).__name__}")
    try:
        json.dumps(domain.truth_fields(None), allow_nan=True)
    except (TypeError, ValueError) as exc:
        problems.append(f"truth_fields() must be JSON fields: {exc}")
    runs = _Runs()
    try:
        _check_planner(domain, x, state, draws, problems, warnings)
    except RuleBroken as exc:
        runs.broke("the first planner", exc)
    for seed in seeds:
        for mode in MODES:
            where = f"seed {seed} mode {mode}"
            try:
                a = run_trial(domain, mode, seed, strict=True)
            except RuleBroken as exc:
                runs.broke(where, exc)
                continue
            b = run_trial(domain, mode, seed)
            found: list[str] = []
            if a.trace_lines() != b.trace_lines():
                found.append("the same seed gives another trace")
            _check_trace(domain, a.events, found)
            try:
                json.dumps(a.summary(), allow_nan=True)
            except (TypeError, ValueError) as exc:
                found.append(f"summary is not JSON: {exc}")
            for text in found:
                runs.add(where, text)
    problems.extend(runs.lines())
    if problems:
        raise DomainCheckError("\n".join(problems))
    for w in warnings:
        log.warning("%s", w)
    return warnings


class _Runs:
    """The problems found in runs, each once: where it was first found, and in how many runs.

    A broken rule is one problem whatever its message (the counts it names differ
    from run to run); any other problem is one by its text.
    """

    def __init__(self) -> None:
        self._found: dict[str, tuple[str, set[str]]] = {}

    def add(self, where: str, text: str, key: str | None = None) -> None:
        self._found.setdefault(key or text, (f"{where}: {text}", set()))[1].add(where)

    def broke(self, where: str, exc: RuleBroken) -> None:
        self.add(where, str(exc), f"rule {exc.rule}")

    def lines(self) -> list[str]:
        return [
            first if len(wheres) == 1 else f"{first} (in {len(wheres)} runs)"
            for first, wheres in self._found.values()
        ]


def _check_pre_fss(pre: Any, fss: Any, problems: list[str]) -> None:
    """The FSS of an initial computation, pruned at the root, lies in its pre-FSS (§6.1)."""
    pts = np.asarray(getattr(pre, "points", None), dtype=float)
    bounds = np.asarray(getattr(pre, "bounds", None), dtype=float)
    if pts.ndim != 2 or pts.shape[1:] != (2,) or bounds.shape != (len(pts),):
        problems.append("planner.pre_fss() must give (n, 2) points and n bounds")
        return
    known = {tuple(q) for q in pts.tolist()}
    outside = [q for q in np.asarray(fss, dtype=float).tolist() if tuple(q) not in known]
    if outside:
        problems.append(f"the FSS after generate() has subgoals outside pre_fss(): {outside[:3]}")


def _check_planner(
    domain: Domain[Any, Any, Any],
    x: Any,
    state: Any,
    draws: int,
    problems: list[str],
    warnings: list[str],
) -> None:
    planner = StrictPlanner(domain.planner(x, state), x)
    if not callable(getattr(planner.inner, "costs", None)):
        warnings.append(NO_COSTS)
    pre = planner.pre_fss()
    for step, count in (("generate", "initial_nodes"), ("iterate", "next_nodes")):
        if step == "iterate" and not planner.has_open():
            break
        if step == "iterate":
            planner.min_next_nodes()
        getattr(planner, count)()
        getattr(planner, step)()
        planner.prune(x)
        if step == "generate":
            _check_pre_fss(pre, planner.fss(), problems)
    fss = np.asarray(planner.fss(), dtype=float)
    if fss.ndim != 2 or fss.shape[1] != 2 or not np.isfinite(fss).all():
        problems.append(f"planner.fss() must be a finite (n, 2) array, got shape {fss.shape}")
    for name in ("best_cost", "min_new_cost"):
        v = getattr(planner, name)(x)
        if not (_finite(v) or v == math.inf):
            problems.append(f"planner.{name}() must be a number (inf allowed), got {v!r}")
    action = domain.action(planner, x)
    if not isinstance(action, Action) or not isinstance(action.kind, ActionKind):
        problems.append(f"action() must be an Action with an ActionKind, got {action!r}")
        return
    if action.kind is ActionKind.COMMIT:
        if action.route is None:
            problems.append("a commit action must name its route")
        return
    preds = domain.predictions(planner, x)
    probs = [p.probability for p in preds]
    keys = [p.key for p in preds]
    if not all(_finite(p) and 0.0 <= p <= 1.0 for p in probs) or sum(probs) > 1.0 + 1e-9:
        problems.append(f"predicted probabilities must be in [0, 1] and sum to <= 1: {probs}")
    if len(set(keys)) != len(keys) or not all(isinstance(k, Hashable) for k in keys):
        problems.append(f"predicted keys must be distinct and hashable: {keys}")
    by_key = {p.key: p.state for p in preds}
    rng = np.random.default_rng(0)
    undecided = 0
    for _ in range(draws):
        truth = domain.draw_truth(rng, None)
        obs = domain.interpret(action.target, state, domain.measure(action.target, truth, rng))
        check_observation(obs)
        if obs.route is not None:
            continue
        undecided += 1
        if obs.key is None or obs.state is None:
            problems.append(f"an undecided observation needs a key and a state: {obs!r}")
        elif obs.key not in by_key:
            warnings.append(f"unpredicted outcome {obs.key!r} at {action.target}")
        elif by_key[obs.key] != obs.state:
            problems.append(
                f"outcome {obs.key!r} lands in {obs.state!r}, predicted {by_key[obs.key]!r}"
            )
    _check_frequency(sum(probs), undecided, draws, problems)


def _check_frequency(predicted: float, undecided: int, draws: int, problems: list[str]) -> None:
    """The undecided outcomes' predicted probability against their frequency in ``draws``.

    The first observation's truths are drawn from the prior, as its predictions
    assume: the frequency misses the sum by more than 3 standard deviations
    (binomial) plus 0.02 only when the predictions are wrong (the draws are
    seeded: a domain passes or fails the same way every time).
    """
    if draws == 0:
        return
    freq = undecided / draws
    sd = math.sqrt(max(predicted * (1.0 - predicted), 0.0) / draws)
    if abs(freq - predicted) > 3.0 * sd + 0.02:
        problems.append(
            f"predicted probabilities of the first observation sum to {predicted:.3g}, but "
            f"{undecided} of {draws} simulated observations were undecided ({freq:.3g})"
        )


def _check_trace(
    domain: Domain[Any, Any, Any], events: list[dict[str, Any]], problems: list[str]
) -> None:
    plans = [e for e in events if e["event"] == "plan" and "d_a" in e]
    for mv in (e for e in events if e["event"] == "move" and e.get("planning")):
        plan = next((p for p in reversed(plans) if p["t"] == mv["t"]), None)
        if plan is None:
            problems.append("a move while planning without its plan step")
            continue
        if math.dist(mv["position"], mv["to"]) > plan["d_a"] + 1e-9:
            problems.append("a move while planning goes beyond D_a*")
        u = np.subtract(plan["best_subgoal"], mv["position"])
        heading = tuple(u / np.linalg.norm(u))
        if not is_consistent(
            tuple(mv["to"]), heading, plan["fss"], domain.body.min_turning_radius, 1e-4
        ):
            problems.append("a move while planning leaves the consistent segment")
    for c in (e for e in events if e["event"] == "commit"):
        if "fss" in c and c["subgoal"] not in c["fss"]:
            problems.append("the committed subgoal is not in the FSS")
    if not events or events[-1]["event"] != "arrive":
        problems.append("a trial must end with an arrive event")
