"""check_domain: the gate world and the example domain pass; broken domains do not."""

from __future__ import annotations

import dataclasses
import math
import subprocess
import sys

import numpy as np
import pytest

from helpers import ROOT, example
from pacs import (
    MODES,
    DomainCheckError,
    GateDomain,
    Prediction,
    check_domain,
    load_scenario,
    run_live,
    run_trial,
)

door = example("door")


def test_gate_domain_passes() -> None:
    assert check_domain(GateDomain(load_scenario("miura-shirai")), seeds=(1,)) == []


def test_example_domain_passes_and_runs_in_every_mode() -> None:
    d = door.DoorDomain()
    check_domain(d)
    routes = {}
    for mode in MODES:
        t = run_trial(d, mode, 2)
        assert t.events[-1]["event"] == "arrive" and t.route in ("door", "detour")
        assert t.route == ("door" if t.truth["door_open"] else "detour")
        routes[mode] = t.t_arrive
    assert routes["both"] < routes["sequential"], "planning while acting saves time here"
    live = run_live(d, "both", 2, time_scale=500.0)
    assert live.route == run_trial(d, "both", 2).route and not live.fallback


def test_example_script_runs() -> None:
    out = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "door.py")],
        capture_output=True, text=True, timeout=120, check=True,
    ).stdout  # fmt: skip
    assert out.count("route") == len(MODES) and "check_domain: passed" in out


class _Unseeded(door.DoorDomain):  # type: ignore[misc]
    """Draws the truth from a generator of its own: not reproducible from the seed."""

    _own = np.random.default_rng()

    def draw_truth(self, rng, fixed):  # type: ignore[no-untyped-def]
        rng.uniform()
        return bool(self._own.uniform() < 0.5)


class _Overconfident(door.DoorDomain):  # type: ignore[misc]
    def predictions(self, planner, x):  # type: ignore[no-untyped-def]
        return [dataclasses.replace(p, probability=1.5) for p in super().predictions(planner, x)]


class _Misplaced(door.DoorDomain):  # type: ignore[misc]
    def predictions(self, planner, x):  # type: ignore[no-untyped-def]
        return [Prediction(0, 0.5, 0.25)]  # the observation continues from 0.5, not 0.25


@pytest.mark.parametrize(
    ("domain", "message"),
    [
        (_Unseeded(), "the same seed gives another trace"),
        (_Overconfident(), "probabilities must be in"),
        (_Misplaced(), "lands in 0.5, predicted 0.25"),
    ],
)
def test_broken_domains_are_reported(domain, message) -> None:
    with pytest.raises(DomainCheckError, match=message):
        check_domain(domain, seeds=tuple(range(1, 9)))


class _NoBody(door.DoorDomain):
    body = (20.0, 50.0, 1.0)  # the three numbers, not a Body


def _made_by_hand(**fields: float) -> door.Body:
    """A Body past its own check (a plug-in could build one so): the checker still sees it."""
    body = object.__new__(door.Body)
    for k, v in fields.items():
        object.__setattr__(body, k, v)
    return body


class _BadBody(door.DoorDomain):
    body = _made_by_hand(speed=0.0, min_turning_radius=50.0, observation_time=1.0)


@pytest.mark.parametrize(
    "fields",
    [
        {"speed": 0.0, "min_turning_radius": 50.0, "observation_time": 1.0},
        {"speed": math.nan, "min_turning_radius": 50.0, "observation_time": 1.0},
        {"speed": 20.0, "min_turning_radius": -1.0, "observation_time": 1.0},
        {"speed": 20.0, "min_turning_radius": 50.0, "observation_time": math.inf},
    ],
)
def test_a_body_no_robot_has_is_refused_when_built(fields) -> None:
    with pytest.raises(ValueError, match="Body"):
        door.Body(**fields)


class _NoPlanning(door.DoorDomain):
    @property
    def planning(self):  # a bare τ, not a PlanningConfig
        return 0.05

    @planning.setter
    def planning(self, value) -> None:
        pass


@pytest.mark.parametrize(
    ("cls", "message"),
    [(_NoBody, "body must be a Body"), (_BadBody, "speed"), (_NoPlanning, "PlanningConfig")],
)
def test_the_body_and_the_planning_configuration_are_values_of_their_types(cls, message) -> None:
    with pytest.raises(DomainCheckError, match=message):
        check_domain(cls())


def test_agent_and_environment_split_the_domain() -> None:
    """The loop's agent side and the simulation's truth side: 11 + 3 members, no overlap."""
    from pacs.core import protocols

    def members(proto: type) -> set[str]:
        return {n for n in vars(proto) if not n.startswith("_")}

    agent, env = members(protocols.Agent), members(protocols.Environment)
    assert agent == {
        "body", "planning", "start", "initial_state", "planner", "action", "predictions",
        "interpret", "fallback_target", "fallback_route", "route_legs",
    }  # fmt: skip
    assert env == {"draw_truth", "truth_fields", "measure"}
    assert not members(protocols.Domain) - agent - env
