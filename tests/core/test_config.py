"""The planning configuration (pacs.core.config) and how runners build it."""

from __future__ import annotations

import json
import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from pacs import Clock, PlanningConfig, load_scenario, make_domain, run_trial
from pacs.cli import main
from pacs.core.config import DEFAULT_NODE_TIME, MAX_NODE_TIME, MAX_WORKERS
from pacs.core.resources import ScenarioError
from pacs.domains import parse_scenario, planning_defaults
from pacs.experiments.store import ExperimentConfig


def test_the_defaults_are_the_paper_s_computer_and_the_paper_s_planner() -> None:
    c = PlanningConfig()
    assert (c.clock, c.node_time, c.workers, c.share_searches, c.prune_by_bound) == (
        Clock.MODELLED, DEFAULT_NODE_TIME, 1, False, False,
    )  # fmt: skip
    # Both worlds' files default to it (τ is not in a doors file at all).
    for name in ("miura-shirai", "building-small"):
        assert planning_defaults(load_scenario(name)) == c


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"clock": "wall"}, "unknown clock"),
        ({"node_time": -1e-300}, "non-negative"),
        ({"node_time": math.nan}, "finite"),
        ({"node_time": math.inf}, "finite"),
        ({"node_time": True}, "finite"),
        ({"node_time": MAX_NODE_TIME * 1.01}, "s/node"),
        ({"workers": 0}, "planner.workers"),
        ({"workers": MAX_WORKERS + 1}, "planner.workers"),
        ({"workers": 2.0}, "planner.workers"),
        ({"share_searches": 1}, "true or false"),
        ({"prune_by_bound": "yes"}, "true or false"),
    ],
)
def test_out_of_range_values_are_refused_in_one_line(options, message) -> None:
    with pytest.raises(ScenarioError, match=message) as info:
        PlanningConfig(**options)
    assert "\n" not in str(info.value)


@given(
    st.sampled_from(list(Clock)),
    st.floats(0.0, MAX_NODE_TIME),
    st.integers(1, MAX_WORKERS),
    st.booleans(),
    st.booleans(),
)
def test_with_options_sets_what_is_given_and_keeps_the_rest(clock, tau, workers, a, b) -> None:
    base = PlanningConfig(node_time=0.25, workers=3, share_searches=True)
    assert base.with_options() == base
    assert base.with_options(node_time=None, workers=None) == base
    got = base.with_options(
        clock=clock.value, node_time=tau, workers=workers, share_searches=a, prune_by_bound=b
    )
    assert got == PlanningConfig(clock, tau, workers, a, b)
    assert isinstance(got.clock, Clock) and hash(got) == hash(
        PlanningConfig(clock, tau, workers, a, b)
    )


def test_the_domain_plans_with_the_configuration_it_was_made_with() -> None:
    s = load_scenario("miura-shirai")
    slow = make_domain(s, PlanningConfig(node_time=10 * DEFAULT_NODE_TIME))
    assert slow.planning.node_time == 10 * DEFAULT_NODE_TIME
    t = run_trial(slow, "sequential", 1)
    first = next(e for e in t.events if e["event"] == "plan")
    assert first["duration"] == pytest.approx(10 * DEFAULT_NODE_TIME * first["nodes"], rel=1e-12)
    assert make_domain(s).planning == planning_defaults(s)


def test_a_campaign_keeps_its_planning_options_beside_the_scenario(capsys, tmp_path) -> None:
    """``--prune-by-bound`` goes into the experiment's ``planning``, never into its scenario."""
    argv = ["table1", "--scenario", "miura-shirai", "--trials", "1", "--p0", "0.5",
            "--prune-by-bound", "--jobs", "1", "--out", str(tmp_path)]  # fmt: skip
    assert main(argv) == 0
    doc = json.loads((tmp_path / "config.json").read_text())
    assert doc["planning"] == {"prune_by_bound": True}
    assert "prune_by_bound" not in doc["scenario"]
    config = ExperimentConfig.from_json((tmp_path / "config.json").read_text())
    planning = config.planning_config(5e-4)
    assert planning.prune_by_bound and planning == planning_defaults(
        parse_scenario(config.scenario)
    ).with_options(prune_by_bound=True)
    capsys.readouterr()
    # The same arguments resume it; without the option it is another experiment.
    assert main(argv) == 0
    out, err = capsys.readouterr()
    assert "1 resumed" in out + err and "0 computed" in out + err
    assert main([a for a in argv if a != "--prune-by-bound"]) == 2
    err = capsys.readouterr().err
    assert "planning differ" in err and err.count("\n") == 1


def test_an_experiment_without_options_writes_no_planning_key(tmp_path) -> None:
    argv = ["table1", "--scenario", "miura-shirai", "--trials", "1", "--p0", "0.5",
            "--jobs", "1", "--out", str(tmp_path)]  # fmt: skip
    assert main(argv) == 0
    assert "planning" not in json.loads((tmp_path / "config.json").read_text())


def test_a_directory_from_before_the_planning_configuration_resumes(capsys, tmp_path) -> None:
    """Its ``--prune-by-bound`` was written into the scenario's ``[planner]`` table."""
    argv = ["table1", "--scenario", "miura-shirai", "--trials", "2", "--p0", "0.5",
            "--prune-by-bound", "--jobs", "1", "--out", str(tmp_path)]  # fmt: skip
    assert main([*argv[:4], "1", *argv[5:]]) == 0  # one trial, in today's format
    doc = json.loads((tmp_path / "config.json").read_text())
    doc["scenario"] = doc["scenario"].replace("[planner]\n", "[planner]\nprune_by_bound = true\n")
    del doc["planning"]
    doc["trials"] = 2
    (tmp_path / "config.json").write_text(json.dumps(doc))
    old = ExperimentConfig.from_json((tmp_path / "config.json").read_text())
    assert old.planning == () and old.planning_config(5e-4).prune_by_bound
    capsys.readouterr()
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "1 resumed from" in out and ", 1 computed" in out
    # Unpruned it is another experiment, and says so.
    assert main([a for a in argv if a != "--prune-by-bound"]) == 2
    assert "differ" in capsys.readouterr().err
