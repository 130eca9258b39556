"""model §2: scenarios, route times, loading and validation."""

from __future__ import annotations

import math

import pytest

from pacs import ScenarioError, load_scenario, parse_scenario, scenario_to_toml
from pacs.core import resources
from pacs.core.legs import LegTime
from pacs.domains import builtin_text
from pacs.gate.scenario import BUILTIN_SCENARIOS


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
        ("p_open = 0.3\n" + builtin_text("miura-shirai"), "unknown key 'p_open' (a file"),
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


# -- every number bounded; the planner's memory estimated before anything is built ------

from pacs.core.resources import parse_bytes, set_memory_limit  # noqa: E402
from pacs.gate.scenario import RANGES, estimate_memory  # noqa: E402


def _set(section: str, key: str, value: str) -> str:
    text = builtin_text("miura-shirai")
    lines = text.splitlines()
    sec = lines.index(f"[{section}]")
    i = next(j for j in range(sec, len(lines)) if lines[j].startswith(key + " "))
    lines[i] = f"{key} = {value}"
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize(("section", "key"), list(RANGES))
@pytest.mark.parametrize(
    "value", ["1e308", "-1e308", "1e-300", "nan", "inf", "-inf", "1" + "0" * 400]
)
def test_every_number_is_bounded_and_named(section: str, key: str, value: str) -> None:
    lo, hi, _, _ = RANGES[(section, key)]
    text_value = f"[{value}, 0.0]" if lo < 0 else value
    x = float(value) if len(value) < 400 else math.inf
    if lo <= x <= hi:  # inside the range (e.g. 1e-300 for reobserve_ratio): must still validate
        try:
            parse_scenario(_set(section, key, text_value))
        except ScenarioError as exc:
            assert "\n" not in str(exc)
        return
    with pytest.raises(ScenarioError) as info:
        parse_scenario(_set(section, key, text_value))
    msg = str(info.value)
    assert f"[{section}] {key}" in msg and "\n" not in msg


@pytest.mark.parametrize(
    ("section", "key", "value", "message"),
    [
        ("robot", "min_turning_radius", "1e308", "min_turning_radius must be in"),
        ("robot", "width", "1e20", "width must be in"),
        ("gate_width", "prior_range", "1e-300", "prior_range must be in"),
        ("gate_width", "prior_range", "1000.0", "negative widths"),
        ("gate_width", "p0", "1e-300", "too small to resolve"),
        ("sensor", "error_coefficient", "1e-30", "too small to resolve"),
        ("sensor", "error_coefficient", "1000.0", "too large against"),
        ("planner", "granularity", "1e-5", "granularity 1e-05 with [sensor] error_coefficient"),
        ("planner", "grid_spacing", "1.79", "grid_spacing 1.79"),
        ("world", "detour_length", "1e308", "detour_length must be in"),
    ],
)
def test_values_whose_arithmetic_breaks_are_refused(section, key, value, message) -> None:
    with pytest.raises(ScenarioError) as info:
        parse_scenario(_set(section, key, value))
    assert message in str(info.value) and "\n" not in str(info.value)


def test_memory_refusal_names_the_limit_and_can_be_raised(monkeypatch) -> None:
    text = _set("planner", "grid_spacing", "1.79")
    with pytest.raises(resources.ResourceLimitError, match=r"memory limit 4 GiB.*--memory-limit"):
        parse_scenario(text)
    monkeypatch.setenv(resources.MEMORY_LIMIT_ENV, "64GiB")
    assert parse_scenario(text).planner.grid_spacing == 1.79  # validated, nothing allocated
    monkeypatch.setenv(resources.MEMORY_LIMIT_ENV, "1MiB")
    with pytest.raises(resources.ResourceLimitError, match="1 MiB"):
        load_scenario("miura-shirai")
    try:
        set_memory_limit(32 << 30)
        assert parse_scenario(text).planner.grid_spacing == 1.79
    finally:
        set_memory_limit(None)
    monkeypatch.setenv(resources.MEMORY_LIMIT_ENV, "lots")
    with pytest.raises(ScenarioError, match="PACS_MEMORY_LIMIT"):
        load_scenario("miura-shirai")


def test_parse_bytes() -> None:
    assert parse_bytes("4GiB") == 4 << 30
    assert parse_bytes("512 MiB") == 512 << 20
    assert parse_bytes("2e9") == 2_000_000_000
    for bad in ("", "nan", "inf", "-1", "0", "1e300", "4GB!", "1" + "0" * 400):
        with pytest.raises(ValueError):
            parse_bytes(bad)


@pytest.mark.parametrize("name", ["miura-shirai", "miura-shirai-fine"])
def test_memory_estimate_bounds_the_real_tables(name: str) -> None:
    from pacs import Belief, Planner, SearchSpace, make_estimator

    s = load_scenario(name)
    est = estimate_memory(s)
    space = SearchSpace(s)
    assert est.points >= space.n_points
    assert est.edge_elements >= len(space._tab_t)
    p = Planner(space, s.start, Belief(*s.prior()), make_estimator("exhaustive"))
    p.generate()
    p.iterate()
    assert 0 < len(p.nodes) <= est.tree_nodes  # the tree after one iteration, nothing pruned
    for _ in range(2 if name == "miura-shirai" else 0):
        if p.has_open():
            p.iterate()
    built = sum(lay.n_elements for lay in space._registry)
    assert 0 < built <= est.layout_elements
    assert est.total < resources.DEFAULT_MEMORY_LIMIT


def test_integer_too_large_for_a_float() -> None:
    with pytest.raises(ScenarioError, match=r"\[robot\] width is too large"):
        parse_scenario(_set("robot", "width", "1" + "0" * 400))


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (b"\0" * (resources.MAX_FILE_BYTES + 10), "larger than"),
        (b"\xff\xfe[world]", "not UTF-8"),
        (b"a = " + b"[" * 100_000, "longer than 1000 characters"),  # bounded before parsing
        (b"a = " + b"{b = " * 50_000, "longer than 1000 characters"),
        (b"a = " + b"[\n" * 100_000, "nested too deeply"),  # an array may span lines
    ],
)
def test_scenario_files_are_bounded(tmp_path, content: bytes, message: str) -> None:
    path = tmp_path / "s.toml"
    path.write_bytes(content)
    with pytest.raises(ScenarioError, match=message) as info:
        load_scenario(path)
    assert "\n" not in str(info.value)


def test_dev_zero_is_refused() -> None:
    with pytest.raises(ScenarioError, match="larger than"):
        load_scenario("/dev/zero")


@pytest.mark.parametrize("name", ['"a\\nb"', '""', '"' + "x" * 300 + '"', "3"])
def test_scenario_names_stay_one_printable_line(name: str) -> None:
    with pytest.raises(ScenarioError, match="name must be"):
        parse_scenario(
            builtin_text("miura-shirai").replace('name = "miura-shirai"', f"name = {name}")
        )


def test_file_name_fallback_is_printable(tmp_path) -> None:
    path = tmp_path / "odd\tname.toml"
    path.write_text(builtin_text("miura-shirai").replace('name = "miura-shirai"', ""))
    assert load_scenario(path).name == "odd?name"


def test_route_times_charge_the_robot_that_drives() -> None:
    """model §6.4: ``gate(p)`` and ``detour(p)`` (and so validation) leg by leg, ``T(d)`` each."""
    s = load_scenario("miura-shirai")
    d = s.replace(robot={"accel": 10.0})
    leg = LegTime(s.robot.max_speed, 10.0)
    sg, gd = math.dist(s.start, s.gate), math.dist(s.gate, s.destination)
    assert s.gate_time(s.start) == (sg + gd) / s.robot.max_speed
    assert d.gate_time(s.start) == leg(sg) + leg(gd) > s.gate_time(s.start)
    se = math.dist(s.start, s.detour_entrance)
    assert d.detour_time(s.start) == leg(se) + leg(s.detour_length)
