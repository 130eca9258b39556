"""The two-passages domain: the protocol's checker, its TOML, and ``pacs`` commands on it.

Run after ``pip install -e .`` (the commands find the domain by its entry point):
``python -m pytest``.
"""

from __future__ import annotations

import dataclasses
import json
import math
import subprocess
import sys
from importlib.metadata import entry_points
from pathlib import Path
from typing import Any

import pytest
from pacs import (
    IDEAL,
    MODES,
    DomainCheckError,
    Point,
    PreFss,
    ScenarioError,
    Segment,
    check_domain,
    robot_dynamics,
    run_trial,
)

from pacs_passages.domain import PassagesDomain
from pacs_passages.planner import PassagesPlanner
from pacs_passages.scenario import PassagesScenario, from_dict, to_toml
from pacs_passages.spec import SPEC
from pacs_passages.world import POINTS, READINGS, ROUTES, Belief, joint_likelihood

SCENARIO = SPEC.codec.builtin("two-passages")


def pacs(*argv: str, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    """The ``pacs`` command in a fresh process, as a user runs it."""
    return subprocess.run(
        [sys.executable, "-m", "pacs.cli", *argv],
        capture_output=True, text=True, cwd=cwd, timeout=600, check=False,
    )  # fmt: skip


def test_check_domain_passes() -> None:
    """Every rule of the protocol and the strict run holds, and no outcome is unpredicted."""
    assert check_domain(SPEC.make(SCENARIO, SPEC.codec.planning(SCENARIO))) == []


class Miscounting(PassagesPlanner):
    """A planner that says its initial computation searches 1 node (it searches 8)."""

    def initial_nodes(self) -> int:
        return 1


class MiscountingDomain(PassagesDomain):
    def planner(self, position: Point, state: Belief) -> PassagesPlanner:
        return Miscounting(self.scenario, position, state)


def test_check_domain_catches_a_wrong_node_count() -> None:
    """The checker is not a formality: a planner that miscounts its work fails it."""
    with pytest.raises(DomainCheckError, match="step-count"):
        check_domain(MiscountingDomain(SCENARIO))


class OverCounting(PassagesPlanner):
    """A planner whose initial computation says it searched 7 nodes more than it counted."""

    def generate(self, near: Segment | None = None) -> int:
        return super().generate(near) + 7


class NanCandidate(PassagesPlanner):
    """One candidate's cost NaN: ``best_cost``'s ``min()`` skips it, ``costs(x)`` shows it."""

    def generate(self, near: Segment | None = None) -> int:
        n = super().generate(near)
        self.after[next(reversed(self.after))] = math.nan
        return n


class LooseBounds(PassagesPlanner):
    """Pre-FSS bounds 100 s above the costs :meth:`generate` then finds."""

    def pre_fss(self) -> PreFss:
        pre = super().pre_fss()
        return dataclasses.replace(pre, bounds=pre.bounds + 100.0)


def with_planner(cls: type[PassagesPlanner]) -> PassagesDomain:
    """The domain, its planners of class ``cls``."""

    class Faulty(PassagesDomain):
        def planner(self, position: Point, state: Belief) -> PassagesPlanner:
            return cls(self.scenario, position, state)

    return Faulty(SCENARIO)


@pytest.mark.parametrize(
    ("cls", "rule"), [(OverCounting, "step-count"), (NanCandidate, "cost"), (LooseBounds, "bound")]
)
def test_check_domain_catches_each_mistake_once(cls: type[PassagesPlanner], rule: str) -> None:
    with pytest.raises(DomainCheckError) as info:
        check_domain(with_planner(cls))
    said = [line for line in str(info.value).splitlines() if f"rule '{rule}' broken" in line]
    assert len(said) == 1, str(info.value)


def test_a_strict_run_checks_the_initial_count_in_every_mode() -> None:
    """Not only where planning while acting asks for it: ``sequential`` too."""
    for mode in MODES:
        run_trial(with_planner(OverCounting), mode, seed=1)  # without --strict: unseen
    for mode in ("sequential", "awp", "pwa", "both"):
        with pytest.raises(ValueError, match="rule 'step-count' broken: generate"):
            run_trial(with_planner(OverCounting), mode, seed=1, strict=True)


def test_readings_probabilities_sum_to_one_everywhere() -> None:
    domain = PassagesDomain(SCENARIO)
    belief = domain.initial_state()
    for _, at in POINTS:
        qs = SCENARIO.false_reading_at(at)
        assert math.fsum(joint_likelihood(belief, r, qs) for r in READINGS) == pytest.approx(1.0)


def test_every_mode_arrives_by_a_route() -> None:
    domain = PassagesDomain(SCENARIO)
    for seed in (1, 2, 3):
        for mode in MODES:
            trial = run_trial(domain, mode, seed=seed)
            assert trial.route in ROUTES and math.isfinite(trial.t_arrive)


def test_the_builtin_scenario_round_trips_through_toml() -> None:
    assert SPEC.codec.parse(SPEC.codec.to_toml(SCENARIO)) == SCENARIO
    other = PassagesScenario("mine", p_open=0.3, false_reading=0.1, speed=40.0)
    assert SPEC.codec.parse(SPEC.codec.to_toml(other)) == other


@pytest.mark.parametrize(
    ("data", "said"),
    [({"p_open": 1.5}, "p_open must be in (0, 1)"), ({"colour": 1}, "unknown key 'colour'")],
)
def test_a_bad_file_is_refused_in_one_line(data: dict[str, object], said: str) -> None:
    with pytest.raises(ScenarioError, match=said.replace("(", r"\(").replace(")", r"\)")):
        from_dict(data, "bad")


def test_the_belief_hook_follows_the_planner_s_belief() -> None:
    """What figures and recordings show (the ``belief`` hook) is the planner's state."""
    domain = PassagesDomain(SCENARIO)
    trial = run_trial(domain, "both", seed=1)
    state = domain.initial_state()
    seen: list[tuple[Point, Any]] = []
    for ev in (e for e in trial.events if e["event"] == "observe"):
        at = (ev["position"][0], ev["position"][1])
        seen.append((at, ev["measurement"]))
        obs = domain.interpret(at, state, ev["measurement"])
        shown = SPEC.presentation.beliefs(SCENARIO, seen)
        assert shown is not None
        if obs.state is not None:
            assert [b.value for b in shown.values()] == list(obs.state)
            state = obs.state


def test_pacs_runs_the_installed_plug_in(tmp_path: Path) -> None:
    names = {ep.name for ep in entry_points(group="pacs.domains")}
    assert "passages" in names, "install the package first: pip install -e ."
    out = pacs("run", "--scenario", "two-passages", "--json", "--trace", str(tmp_path / "t.jsonl"))
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout)["route"] in ROUTES


def test_the_robot_that_drives_takes_longer_and_its_limits_round_trip() -> None:
    """``--robot dynamic`` (model §6.3): ramps and turns make every trial longer."""
    s = SPEC.codec.builtin("two-passages")
    assert SPEC.override is not None
    driving = SPEC.override(s, robot="dynamic")
    assert driving.dynamics == robot_dynamics("dynamic", IDEAL, s.speed)
    assert SPEC.codec.parse(to_toml(driving), driving.name) == driving
    assert "accel" not in to_toml(s)  # the ideal robot writes no limits
    ideal = run_trial(PassagesDomain(s), "both", 1)
    dynamic = run_trial(PassagesDomain(driving), "both", 1)
    assert dynamic.truth == ideal.truth and dynamic.t_arrive > ideal.t_arrive
