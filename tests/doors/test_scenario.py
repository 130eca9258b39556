"""Doors scenario parsing and validation: every error class is one line naming the key."""

from __future__ import annotations

import copy
import math
import resource
import subprocess
import sys
import tomllib
from dataclasses import replace
from importlib import resources

import pytest

from pacs.core.estimators import Optimistic
from pacs.core.resources import ResourceLimitError, ScenarioError, set_memory_limit
from pacs.domains import load_scenario, parse_scenario
from pacs.doors import model, rules
from pacs.doors.model import normalise, prior_belief, undecided
from pacs.doors.planner import DoorsPlanner
from pacs.doors.scenario import TIME_TOL, estimate_memory, scenario_from_dict, scenario_to_dict


def base() -> dict:
    text = resources.files("pacs.doors.scenarios").joinpath("building-small.toml").read_text()
    return tomllib.loads(text)


def test_builtins_load_with_the_spec_values():
    s = load_scenario("building-small")
    assert s.k == 2 and s.start == (0.0, 0.0) and s.destination == (0.0, 1000.0)
    assert s.doors[0].position == (-200.0, 600.0) and s.doors[1].route_length == 480.0
    assert (s.max_speed, s.observation_time, s.error_coefficient) == (50.0, 1.0, 4e-5)
    assert (s.grid_spacing, s.granularity, s.reobserve_ratio) == (100.0, 10.0, 0.5)
    assert s.improvement == "learned" and s.share_searches is False
    b = load_scenario("building")
    assert b.k == 5 and (b.grid_spacing, b.granularity) == (50.0, 3.25)
    assert scenario_from_dict(scenario_to_dict(s), s.name) == s


def test_with_p0_sets_every_door_and_validates():
    s = load_scenario("building-small").with_p0(0.3)
    assert [d.p0 for d in s.doors] == [0.3, 0.3]
    assert s.prior(0) == pytest.approx((60 - 0.7 * 40, 60 + 0.3 * 40))
    with pytest.raises(ScenarioError, match="p0"):
        s.with_p0(1.0)


def edit(path, value):
    d = copy.deepcopy(base())
    cur = d
    for p in path[:-1]:
        cur = cur[p]
    if value is KeyError:
        del cur[path[-1]]
    else:
        cur[path[-1]] = value
    return d


CASES = [
    (("domain",), "gate", "domain"),
    (("colour",), 1, "unknown key 'colour'"),
    (("robot", "wheels"), 3, "unknown key 'wheels' in \\[robot\\]"),
    (("doors", 0, "colour"), 1, "unknown key 'colour' in doors\\[1\\]"),
    (("sensor", "observation_time"), KeyError, "observation_time"),
    (("robot", "width"), "wide", "robot.width must be a number"),
    (("robot", "width"), True, "robot.width must be a number"),
    (("robot", "max_speed"), float("nan"), "robot.max_speed must be finite"),
    (("fallback", "length"), float("inf"), "fallback.length must be finite"),
    (("doors", 0, "p0"), 1.0, "doors\\[1\\].p0 must be in"),
    (("doors", 1, "p0"), 0.0, "doors\\[2\\].p0 must be in"),
    (("start",), [0.0, 1e300], "start must be in"),
    (("start",), [0.0], "start must be a point"),
    (("planner", "reobserve_ratio"), 1.0, "reobserve_ratio"),
    (("planner", "improvement"), "magic", "planner.improvement"),
    (("planner", "share_searches"), 1, "share_searches"),
    (("planner", "workers"), 0, "planner.workers must be an integer 1 to 64"),
    (("planner", "workers"), 65, "planner.workers"),
    (("planner", "workers"), 2.0, "planner.workers"),
    (("planner", "workers"), True, "planner.workers"),
    (("doors", 1, "position"), [-200.0, 600.5], "doors coincide"),
    (("doors", 0, "position"), [0.0, 0.5], "doors coincide"),
    (("doors", 0, "position"), [600.0, 100.0], "doors coincide"),
    (("doors", 0, "route_length"), 100.0, "D unreachable: doors\\[1\\].route_length"),
    (("fallback", "length"), 500.0, "D unreachable: fallback.length"),
    (("doors", 1, "route_length"), 3000.0, "door no shorter than the fallback: doors\\[2\\]"),
    (("doors", 0, "prior_range"), 1e-7, "doors\\[1\\].prior_range must be in"),
    (("doors", 0, "prior_range"), 500.0, "negative widths"),
    (("doors",), [], "need 2 to 6 doors"),
    (("doors",), "many", "array of tables"),
    (("doors", 0), 3, "doors\\[1\\] must be a table"),
    (("planner", "grid_spacing"), 1e-3, "grid_spacing"),
]


@pytest.mark.parametrize(("path", "value", "message"), CASES)
def test_bad_values_give_one_line(path, value, message):
    with pytest.raises(ScenarioError, match=message) as err:
        scenario_from_dict(edit(path, value))
    assert "\n" not in str(err.value)


def test_k_bounds():
    d = base()
    d["doors"] = d["doors"][:1]
    with pytest.raises(ScenarioError, match="need 2 to 6 doors"):
        scenario_from_dict(d)
    d = base()
    d["doors"] = [dict(d["doors"][0], position=[-200.0 + 30 * i, 600.0]) for i in range(7)]
    with pytest.raises(ScenarioError, match="got 7"):
        scenario_from_dict(d)


def test_empty_lattice():
    d = base()
    d["start"] = [1.0, 1.0]
    d["planner"]["grid_spacing"] = 1e5
    with pytest.raises(ScenarioError, match=r"empty lattice: planner\.grid_spacing"):
        scenario_from_dict(d)


def test_memory_limit_is_checked_before_allocating():
    s = load_scenario("building-small")
    est = estimate_memory(s)
    assert est.points == 19 and est.total > 0
    set_memory_limit(int(est.total) - 1)
    try:
        with pytest.raises(ResourceLimitError, match="memory limit") as err:
            scenario_from_dict(scenario_to_dict(s))
        assert "\n" not in str(err.value)
    finally:
        set_memory_limit(None)
    d = base()
    d["planner"]["grid_spacing"] = 1e-6 * 1000  # a lattice box far beyond the cell bound
    with pytest.raises(ScenarioError, match="grid_spacing"):
        scenario_from_dict(d)


def test_malformed_and_missing_files(tmp_path):
    with pytest.raises(ScenarioError, match="malformed TOML"):
        parse_scenario("domain = ")
    with pytest.raises(ScenarioError, match="no built-in scenario or file"):
        load_scenario(str(tmp_path / "none.toml"))
    p = tmp_path / "x.toml"
    p.write_bytes(b"\xff\xfe")
    with pytest.raises(ScenarioError, match="not UTF-8"):
        load_scenario(str(p))


def test_workers_key_round_trips_and_defaults_to_one():
    assert scenario_from_dict(base()).workers == 1
    d = edit(("planner", "workers"), 2)
    s = scenario_from_dict(d)
    assert s.workers == 2
    assert scenario_from_dict(scenario_to_dict(s)).workers == 2
    assert "workers" not in scenario_to_dict(scenario_from_dict(base()))["planner"]


@pytest.mark.slow
def test_memory_estimate_bounds_the_peak_of_a_building_run():
    """A measured run with both AWP and PWA (PWA's planners for predicted states are the
    peak) stays within the estimate checked before anything is allocated."""
    est = estimate_memory(load_scenario("building"))
    cmd = [sys.executable, "-m", "pacs.cli", "run", "--scenario", "building"]
    cmd += ["--clock", "measured", "--mode", "both", "--seed", "1"]
    subprocess.run(cmd, check=True, capture_output=True, timeout=600)
    peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss * 1024  # KiB on Linux
    assert 0 < peak <= est.total


def band(margin: float) -> dict:
    """``building-small`` with both doors (mirrored) taking ``fallback(S) − margin`` (s) with
    one observation from the start: inside the 1e-9 s band of "worth trying" when
    ``margin < 1e-9``."""
    d = copy.deepcopy(base())
    d["doors"][0]["position"] = [-250.0, 600.0]  # door 2 mirrored: the same door_k(S)
    v, t_obs = d["robot"]["max_speed"], d["sensor"]["observation_time"]
    fb = (math.dist(d["start"], d["fallback"]["entrance"]) + d["fallback"]["length"]) / v
    length = (fb - margin - t_obs) * v - math.dist(d["start"], d["doors"][1]["position"])
    for door in d["doors"]:
        door["route_length"] = length
    return d


def test_validation_refuses_doors_the_root_normalisation_rules_out():
    """Validation tests "worth trying from the start" as normalisation does (one TIME_TOL):
    a door within 1e-9 s of the fallback passed validation, then the root belief was
    decided and ``pacs plan``/``run`` failed with a ValueError."""
    assert model.TIME_TOL is TIME_TOL and rules.TIME_TOL is TIME_TOL and TIME_TOL == 1e-9
    inside = band(0.5e-9)
    with pytest.raises(ScenarioError, match="door no shorter than the fallback: doors\\[1\\]"):
        scenario_from_dict(inside)
    ok = scenario_from_dict(band(1.5e-9))
    fb = ok.fallback_time(ok.start)
    times = [ok.door_time(k, ok.start) + ok.observation_time for k in range(ok.k)]
    assert all(fb - 2e-9 < x < fb - TIME_TOL for x in times)  # just outside the band
    root = normalise(ok, ok.start, prior_belief(ok))
    assert undecided(root) == [0, 1]
    planner = DoorsPlanner(ok, ok.start, root, Optimistic())
    assert planner.generate() > 0
    # the refused one really is inside the band, where normalisation rules every door out
    length = inside["doors"][0]["route_length"]
    s_in = replace(ok, doors=tuple(replace(d, route_length=length) for d in ok.doors))
    fb = s_in.fallback_time(s_in.start)
    times = [s_in.door_time(k, s_in.start) + s_in.observation_time for k in range(s_in.k)]
    assert all(fb - TIME_TOL <= x < fb for x in times)
    assert undecided(normalise(s_in, s_in.start, prior_belief(s_in))) == []
