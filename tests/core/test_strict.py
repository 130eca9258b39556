"""The strict run (pacs.core.strict): each rule alone, and each fault caught in one line."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from helpers import example
from pacs import MODES, PreFss, run_live, run_trial
from pacs.core.protocols import Action, ActionKind, Observation, Prediction
from pacs.core.strict import (
    RULES,
    RuleBroken,
    check_action,
    check_best,
    check_bounds,
    check_costs,
    check_fss,
    check_node_count,
    check_observation,
    check_predictions,
    check_step_count,
    check_trial,
    strict,
)

door = example("door")


def _made_by_hand(kind: ActionKind, target: tuple[float, float]) -> Action:
    """An Action past its own check (a plug-in could build one so): the rule still sees it."""
    a = object.__new__(Action)
    for k, v in (("kind", kind), ("target", target), ("route", None)):
        object.__setattr__(a, k, v)
    return a


def test_an_observation_target_that_is_not_finite_is_refused_when_built() -> None:
    with pytest.raises(ValueError, match="two finite numbers"):
        Action(ActionKind.OBSERVE, (0.0, math.nan))
    with pytest.raises(ValueError, match="two finite numbers"):
        Action(ActionKind.OBSERVE, (1.0,))  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("check", "args", "rule"),
    [
        (check_node_count, ("iterate()", -1), "node-count"),
        (check_node_count, ("iterate()", 2.0), "node-count"),
        (check_node_count, ("iterate()", True), "node-count"),
        (check_step_count, ("iterate()", 6, 1, None), "step-count"),
        (check_step_count, ("iterate()", 1, None, 2), "step-count"),
        (check_costs, ("costs(x)", [1.0, math.nan]), "cost"),
        (check_best, (4.0, (1.0, 1.0), [[0.0, 0.0], [1.0, 1.0]], [5.0, 6.0]), "cost"),
        (check_best, (5.0, (1.0, 1.0), [[0.0, 0.0], [1.0, 1.0]], [5.0, 6.0]), "cost"),
        (
            check_bounds,
            (PreFss(np.array([[0.0, 0.0]]), np.array([110.0])), [[0, 0]], [10]),
            "bound",
        ),
        (check_fss, (np.zeros((0, 2)),), "fss"),
        (check_fss, (np.array([[0.0, math.inf]]),), "fss"),
        (check_action, (Action(ActionKind.COMMIT, (0.0, 0.0)),), "action"),
        (check_action, ("observe",), "action"),
        (check_action, (_made_by_hand(ActionKind.OBSERVE, (0.0, math.nan)),), "action"),
        (check_predictions, ([Prediction(0, 0.8, 1), Prediction(1, 0.61, 2)],), "prediction"),
        (check_predictions, ([Prediction(0, -0.1, 1)],), "prediction"),
        (check_predictions, ([Prediction(0, 0.5, 1), Prediction(0, 0.5, 2)],), "prediction"),
        (check_observation, (None,), "interpretation"),
        (check_observation, (Observation(0.5, "unsure"),), "interpretation"),
        (check_trial, (10.0, 9.0, 1.0), "trial"),
        (check_trial, (10.0, 20.0, -1.0), "trial"),
    ],
)
def test_each_rule_alone_catches_its_fault(check, args, rule) -> None:
    with pytest.raises(RuleBroken) as info:
        check(*args)
    assert info.value.rule == rule and rule in RULES
    assert "\n" not in str(info.value)


def test_each_rule_alone_passes_the_good_values() -> None:
    check_node_count("iterate()", np.int64(3))
    check_step_count("iterate()", 3, 3, 2)
    check_costs("costs(x)", [1.0, math.inf])
    check_best(5.0, (0.0, 0.0), [[0.0, 0.0], [1.0, 1.0]], [5.0, 6.0])
    check_best(math.inf, (0.0, 0.0), [[0.0, 0.0]], [math.inf])
    check_best(1.0, (0.0, 0.0), [[0.0, 0.0]], [5.0, 1.0])  # pruned ones' costs too: not compared
    # A point listed twice bounds its candidates by the lesser bound; one not listed: not this rule.
    pre = PreFss(np.array([[0.0, 0.0], [0.0, 0.0]]), np.array([12.0, 10.0]))
    check_bounds(pre, [[0.0, 0.0], [3.0, 4.0]], [10.0 + 1e-10, 1.0])
    check_fss(np.array([[0.0, 1.0]]))
    check_action(Action(ActionKind.COMMIT, (0.0, 0.0), "detour"))
    check_predictions([Prediction(0, 0.5, 1), Prediction(1, 0.5 + 1e-12, 2)])
    check_observation(Observation(0.5, "unsure", key=0, state=0.5))
    check_trial(10.0, 10.0, 0.0)


class _Planner(door.DoorPlanner):  # type: ignore[misc]
    fault = ""

    def iterate(self) -> int:
        return super().iterate() + (5 if self.fault == "iterate" else 0)

    def generate(self, near=None) -> int:  # type: ignore[no-untyped-def]
        return super().generate(near) + (7 if self.fault == "generate" else 0)

    def best_cost(self, x) -> float:  # type: ignore[no-untyped-def]
        return math.nan if self.fault == "nan" else super().best_cost(x)

    def cost(self, y, x) -> float:  # type: ignore[no-untyped-def]
        # One candidate's cost NaN: best_cost's min() skips it, costs(x) shows it.
        return math.nan if self.fault == "nan-one" and y == self.points[1] else super().cost(y, x)

    def pre_fss(self):  # type: ignore[no-untyped-def]
        pre = super().pre_fss()
        if self.fault == "bound":  # bounds 100 s above the costs generate() makes
            return dataclasses.replace(pre, bounds=pre.bounds + 100.0)
        return pre


class _Faulty(door.DoorDomain):  # type: ignore[misc]
    def __init__(self, fault: str) -> None:
        super().__init__()
        self.fault = fault

    def planner(self, position, state):  # type: ignore[no-untyped-def]
        p = _Planner(position, state)
        # "pwa-generate": only the planners of planning while acting (made away from the start)
        pwa = position != self.start()
        p.fault = "generate" if self.fault == "pwa-generate" and pwa else self.fault
        return p

    def predictions(self, planner, x):  # type: ignore[no-untyped-def]
        preds = super().predictions(planner, x)
        if self.fault == "probabilities":
            return [dataclasses.replace(p, probability=1.41) for p in preds]
        return preds

    def interpret(self, at, state, measurement):  # type: ignore[no-untyped-def]
        return None if self.fault == "interpret" else super().interpret(at, state, measurement)


FAULTS = {
    "iterate": ("step-count", "pwa"),
    "generate": ("step-count", "pwa"),
    "nan": ("cost", "sequential"),
    "nan-one": ("cost", "sequential"),
    "bound": ("bound", "overlap"),
    "probabilities": ("prediction", "pwa"),
    "interpret": ("interpretation", "sequential"),
}


@pytest.mark.parametrize("fault", list(FAULTS))
def test_a_strict_trial_ends_at_the_first_rule_broken(fault: str) -> None:
    rule, mode = FAULTS[fault]
    d = _Faulty(fault)
    with pytest.raises(RuleBroken) as info:
        for seed in (1, 2, 3, 4):  # an unsure observation (PWA's resume) in one of them
            run_trial(d, mode, seed, strict=True)
    assert info.value.rule == rule


@pytest.mark.parametrize("mode", ["sequential", "awp", "pwa", "both"])
def test_generate_s_count_is_checked_in_every_mode(mode: str) -> None:
    """Asked just before it, by the scheduler (PWA) or else by the strict run itself."""
    with pytest.raises(RuleBroken, match=r"generate\(\) searched 9 nodes, 2 were counted"):
        run_trial(_Faulty("generate"), mode, 1, strict=True)
    assert run_trial(_Faulty("generate"), mode, 1).events[-1]["event"] == "arrive"


def test_a_sum_below_the_undecided_share_is_check_domain_s_not_the_strict_run_s() -> None:
    """A run cannot know the decided share: 0.71 of the right sum passes --strict."""
    for seed in (1, 2, 3, 4):
        run_trial(_Underconfident(), "pwa", seed, strict=True)


def test_strict_runs_of_a_good_domain_are_unchanged() -> None:
    d = door.DoorDomain()
    for mode in MODES:
        for seed in (1, 2):
            assert (
                run_trial(d, mode, seed).trace_lines()
                == run_trial(d, mode, seed, strict=True).trace_lines()
            )
    assert strict(strict(d)).inner is d


def test_a_strict_live_run_falls_back_naming_the_rule() -> None:
    trial = run_live(_Faulty("iterate"), "pwa", 2, time_scale=500.0, strict=True)
    assert trial.fallback.startswith("RuleBroken") and "step-count" in trial.fallback


def test_a_rule_broken_in_planning_while_acting_falls_back_too() -> None:
    """In the worker, while the robot acts: not a warning, the planner's failure."""
    assert not run_live(_Faulty("pwa-generate"), "pwa", 2, time_scale=500.0).fallback
    trial = run_live(_Faulty("pwa-generate"), "pwa", 2, time_scale=500.0, strict=True)
    assert trial.fallback == (
        "RuleBroken: rule 'step-count' broken: generate() searched 9 nodes, 2 were counted "
        "(planning while acting)"
    )
    assert trial.events[-1]["event"] == "arrive"
    assert [e["case"] for e in trial.events if e["event"] == "commit"][-1] == "fallback"


def test_a_rule_interpret_breaks_live_stops_the_robot_with_the_trace_kept() -> None:
    trial = run_live(_Faulty("interpret"), "sequential", 2, time_scale=500.0, strict=True)
    assert trial.cancelled and trial.events[-1]["event"] == "cancel"
    assert trial.events[-1]["reason"].startswith("RuleBroken: rule 'interpretation' broken")


class _Underconfident(door.DoorDomain):  # type: ignore[misc]
    """Predictions scaled to 0.71 of what interpretations show."""

    def predictions(self, planner, x):  # type: ignore[no-untyped-def]
        return [
            dataclasses.replace(p, probability=0.71 * p.probability)
            for p in super().predictions(planner, x)
        ]


@pytest.mark.parametrize(
    ("domain", "message"),
    [
        (_Faulty("iterate"), "rule 'step-count' broken: iterate() searched 6 nodes, 1 were"),
        (_Faulty("generate"), "rule 'step-count' broken: generate() searched 9 nodes, 2 were"),
        (_Faulty("nan"), "rule 'cost' broken: best_cost(x) is nan"),
        (_Faulty("nan-one"), "rule 'cost' broken: costs(x): candidates [1] cost NaN"),
        (_Faulty("bound"), "rule 'bound' broken: pre_fss() bounds the candidate at (0, 0) by"),
        (_Faulty("interpret"), "rule 'interpretation' broken"),
        (_Underconfident(), "predicted probabilities of the first observation sum to"),
    ],
)
def test_check_domain_catches_each_fault_in_one_line(domain, message) -> None:
    from pacs import DomainCheckError, check_domain

    with pytest.raises(DomainCheckError) as info:
        check_domain(domain)
    assert any(line.startswith(message) or message in line for line in str(info.value).splitlines())


def test_check_domain_reports_a_rule_broken_in_every_run_once() -> None:
    from pacs import DomainCheckError, check_domain

    with pytest.raises(DomainCheckError) as info:
        check_domain(_Faulty("generate"))
    lines = str(info.value).splitlines()
    assert lines == [
        "the first planner: rule 'step-count' broken: generate() searched 9 nodes, 2 were "
        f"counted (in {1 + 3 * len(MODES)} runs)"
    ]


class _NoCosts(door.DoorDomain):  # type: ignore[misc]
    def planner(self, position, state):  # type: ignore[no-untyped-def]
        p = door.DoorPlanner(position, state)
        p.costs = None  # the optional member left out
        return p


def test_check_domain_warns_of_a_planner_without_costs() -> None:
    from pacs import check_domain
    from pacs.core.check import NO_COSTS

    assert check_domain(_NoCosts(), seeds=(1,)) == [NO_COSTS]
    assert check_domain(door.DoorDomain(), seeds=(1,)) == []


def test_the_docs_list_every_rule_as_the_code_states_it() -> None:
    from helpers import ROOT

    text = (ROOT / "docs" / "writing-a-domain.md").read_text("utf-8")
    for name, requirement in RULES.items():
        assert f"| `{name}` | {requirement} |" in text
