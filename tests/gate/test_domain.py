"""The gate world's Domain adapter: draw order, interpretation, truth fields, registry."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pacs import GateDomain, PlanningConfig, ScenarioError, load_scenario, parse_scenario, run_trial
from pacs.domains import builtin_text, make_domain, registered, scenario_to_toml
from pacs.sensing import Belief


@pytest.fixture(scope="module")
def domain() -> GateDomain:
    return GateDomain(load_scenario("miura-shirai"))


def test_draws_width_first_then_one_uniform_per_observation(domain) -> None:
    s = domain.scenario
    a0, b0 = s.prior()
    rng, mirror = np.random.default_rng(7), np.random.default_rng(7)
    w = domain.draw_truth(rng, None)
    assert w == mirror.uniform(a0, b0)
    m = domain.measure(s.start, w, rng)
    e = domain.space.error_at(s.start)
    assert m == w + e * (2.0 * mirror.uniform() - 1.0)
    assert domain.draw_truth(rng, 42.0) == 42.0
    mirror.uniform(a0, b0)  # the fixed width still consumes its draw
    assert rng.uniform() == mirror.uniform()


def test_interpretation_decides_or_continues_from_a_kept_bin(domain) -> None:
    s = domain.scenario
    state = Belief(*s.prior())
    assert domain.interpret(s.gate, state, s.robot.width + 1.0).route == "gate"
    assert domain.interpret(s.gate, state, s.robot.width - 1.0).route == "detour"
    obs = domain.interpret(s.start, state, s.robot.width)
    assert obs.route is None and obs.key is not None and isinstance(obs.state, Belief)
    assert domain.truth_fields(None)["width"] != domain.truth_fields(None)["width"]  # NaN
    assert domain.truth_fields(61.5) == {"width": 61.5} and domain.fallback_route() == "detour"


def test_registry_loads_gate_by_default_and_by_name() -> None:
    assert "gate" in registered()
    text = builtin_text("miura-shirai")
    named = parse_scenario('domain = "gate"\n' + text)
    assert named == parse_scenario(text) == load_scenario("miura-shirai")
    assert scenario_to_toml(named) == scenario_to_toml(parse_scenario(text))
    assert "domain" not in scenario_to_toml(named)  # existing files and hashes stay the same
    assert isinstance(make_domain(named), GateDomain)
    with pytest.raises(ScenarioError, match="unknown domain 'doorz'"):
        parse_scenario('domain = "doorz"\n' + text)
    with pytest.raises(ScenarioError, match="domain must be a string"):
        parse_scenario("domain = 3\n" + text)


def test_node_time_is_the_runner_s_planning_configuration(domain) -> None:
    default = run_trial(domain, "both", 3)
    assert domain.planning == domain.scenario.planning_defaults()
    same = run_trial(GateDomain(domain.scenario, domain.planning), "both", 3)
    tau = 10 * domain.planning.node_time
    slower = run_trial(GateDomain(domain.scenario, PlanningConfig(node_time=tau)), "both", 3)
    assert default.trace_lines() == same.trace_lines()
    assert slower.trace_lines() != default.trace_lines()
    first = next(e for e in slower.events if e["event"] == "plan")
    assert first["duration"] == pytest.approx(tau * first["nodes"], rel=1e-12)
    assert math.isfinite(slower.t_arrive)
