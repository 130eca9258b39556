"""SPEC §2: scenarios, route times, loading and validation."""

from __future__ import annotations

import math

import pytest

from pacs import ScenarioError, load_scenario, parse_scenario, scenario_to_toml
from pacs.world import BUILTIN_SCENARIOS, builtin_text


def test_builtins_have_spec_values() -> None:
    s = load_scenario("miura-shirai")
    assert s.start == (0.0, 0.0) and s.gate == (-150.0, 450.0)
    assert s.destination == (-150.0, 650.0) and s.detour_entrance == (200.0, 250.0)
    assert s.detour_length == 2500.0
    assert (s.robot.width, s.robot.max_speed, s.robot.min_turning_radius) == (60.0, 5.0, 100.0)
    assert (s.sensor.observation_time, s.sensor.error_coefficient) == (4.0, 1e-4)
    assert (s.gate_width.prior_range, s.gate_width.p0) == (40.0, 0.4)
    p = s.planner
    assert (p.grid_spacing, p.granularity, p.reobserve_ratio, p.node_time) == (25, 5, 0.5, 5e-4)
    assert p.improvement == "learned" and p.share_searches is False
    f = load_scenario("miura-shirai-fine")
    assert (f.planner.grid_spacing, f.planner.granularity) == (10.0, 2.0)
    assert f.replace(planner={"grid_spacing": 25.0, "granularity": 5.0}).planner == s.planner


def test_route_times_and_prior(base) -> None:
    assert base.gate_time(base.start) == pytest.approx((math.hypot(150, 450) + 200) / 5)
    assert base.detour_time(base.start) == pytest.approx((math.hypot(200, 250) + 2500) / 5)
    assert base.prior() == pytest.approx((36.0, 76.0))
    assert base.error(base.start) == pytest.approx(22.5)


@pytest.mark.parametrize("name", list(BUILTIN_SCENARIOS))
def test_toml_round_trip(name: str) -> None:
    s = load_scenario(name)
    assert parse_scenario(scenario_to_toml(s), name) == s
    assert parse_scenario(builtin_text(name), name) == s


def _text(**edits: str) -> str:
    text = builtin_text("miura-shirai")
    for old, new in edits.items():
        old_line = next(line for line in text.splitlines() if line.startswith(old + " "))
        text = text.replace(old_line, new)
    return text


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (_text(max_speed="max_speed = -5.0"), "max_speed must be positive"),
        (_text(max_speed="max_speed = 0"), "max_speed must be positive"),
        (_text(grid_spacing="grid_spacing = 0"), "grid_spacing must be positive"),
        (_text(grid_spacing="grid_spacing = 0.5"), "use a larger spacing"),
        (_text(p0="p0 = 1.0"), "p0 must be in (0, 1)"),
        (_text(p0="p0 = 0"), "p0 must be in (0, 1)"),
        (_text(p0='p0 = "high"'), "p0 must be a number"),
        (_text(start="start = [0.0]"), "must be a point"),
        (_text(start="start = [550.0, 50.0]"), "collinear"),
        (_text(detour_length="detour_length = 100.0"), "must be shorter than the detour"),
        (_text(width="wdth = 60.0"), "unknown key 'wdth' in [robot]"),
        (_text(width=""), "missing value [robot] width"),
        (_text(improvement='improvement = "magic"'), "improvement must be one of"),
        (_text(share_searches="share_searches = 1"), "must be true or false"),
        (builtin_text("miura-shirai") + "\n[extra]\nx = 1\n", "unknown section [extra]"),
        ("[world\nstart = 1", "malformed TOML"),
    ],
)
def test_invalid_scenarios_name_the_problem(text: str, message: str) -> None:
    with pytest.raises(ScenarioError) as info:
        parse_scenario(text)
    assert message in str(info.value)
    assert "\n" not in str(info.value)


def test_unknown_scenario_name() -> None:
    with pytest.raises(ScenarioError, match="no built-in scenario or file"):
        load_scenario("no-such-scenario")


def test_with_p0_validates(base) -> None:
    assert base.with_p0(0.7).prior() == pytest.approx((48.0, 88.0))
    with pytest.raises(ScenarioError):
        base.with_p0(1.5)
