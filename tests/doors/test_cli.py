"""The doors world through the command line (in-process, ``pacs.cli.main``), small and fast."""

from __future__ import annotations

import csv
import itertools
import json
import math

import pytest

from pacs.cli import main
from pacs.core import resources
from pacs.core.sim import MODES
from pacs.domains import (
    builtin_text,
    load_scenario,
    parse_scenario,
    planning_defaults,
    scenario_to_toml,
)
from pacs.domains import load_scenario as load_any
from pacs.doors.domain import DoorsDomain
from pacs.doors.scenario import DoorsScenario
from pacs.experiments import run as experiments_run
from pacs.experiments.store import ExperimentConfig, check_record, load_trials


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_scenario_list_and_show_round_trip(capsys) -> None:
    code, out, _ = run(capsys, "scenario", "list")
    assert code == 0 and {"building-small", "building", "miura-shirai"} <= set(out.split())
    code, text, _ = run(capsys, "scenario", "show", "building-small")
    assert code == 0
    s = parse_scenario(text, "building-small")
    assert isinstance(s, DoorsScenario) and s == load_scenario("building-small")


def test_run_compare_json_and_trace(capsys, tmp_path) -> None:
    trace = tmp_path / "t.jsonl"
    code, out, err = run(
        capsys, "run", "--scenario", "building-small", "--compare", "--json", "--trace", str(trace)
    )
    assert code == 0, err
    doc = json.loads(out)
    assert doc["p0"] == [0.5, 0.5]
    trials = doc["trials"]
    assert [t["mode"] for t in trials] == list(MODES)
    assert len({json.dumps(t["widths"]) for t in trials}) == 1  # same draws in every mode
    assert all(t["route"] in {"fallback", "door 1", "door 2"} for t in trials)
    lines = trace.read_text().splitlines()
    assert json.loads(lines[-1])["event"] == "arrive"
    obs = [json.loads(x) for x in lines if json.loads(x)["event"] == "observe"]
    assert obs and all(len(o["measurement"]) == 2 for o in obs)
    # The same seed again: the same trace, byte for byte.
    again = tmp_path / "u.jsonl"
    assert main(["run", "--scenario", "building-small", "--compare", "--trace", str(again)]) == 0
    capsys.readouterr()
    assert again.read_bytes() == trace.read_bytes()


def test_run_text_p0_width_and_node_time(capsys) -> None:
    code, out, err = run(
        capsys, "run", "--scenario", "building-small", "--p0", "0.3", "--width", "40",
        "--mode", "sequential",
    )  # fmt: skip
    assert code == 0, err
    assert "widths 40.000, 40.000 cm" in out and "route fallback" in out
    slow = main(["run", "--scenario", "building-small", "--json", "--node-time", "0.01"])
    fast_out = capsys.readouterr().out
    assert slow == 0
    code, out, _ = run(capsys, "run", "--scenario", "building-small", "--json")
    assert json.loads(fast_out)["planning_time"] > json.loads(out)["planning_time"]


def test_table1_records_valid_and_resumable(capsys, tmp_path) -> None:
    out_dir = tmp_path / "t1"
    argv = ["table1", "--scenario", "building-small", "--trials", "3", "--p0", "0.3,0.7"]
    code, _, err = run(capsys, *argv, "--out", str(out_dir))
    assert code == 0, err
    with (out_dir / "table.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert [float(r["p0"]) for r in rows] == [0.3, 0.7] and all(r["trials"] == "3" for r in rows)
    # The paper's columns stay (one reader serves both domains), empty: it measured the gate.
    assert all(r["paper_awp"] in {"", "nan"} for r in rows)
    recs = [json.loads(x) for x in (out_dir / "trials.jsonl").read_text().splitlines()]
    assert len(recs) == 2 * 3 * len(MODES) and all(len(r["widths"]) == 2 for r in recs)
    # Every record is valid for the store (its truth fields are the domain's):
    # the loader keeps them all, and a resume rejects and appends nothing.
    config = ExperimentConfig.from_json((out_dir / "config.json").read_text())
    assert config.truth_keys() == ("widths",)
    assert len(load_trials(out_dir / "trials.jsonl", config).records) == len(recs)
    before = (out_dir / "trials.jsonl").read_bytes()
    code, _out, err = run(capsys, *argv, "--out", str(out_dir))
    assert code == 0, err
    assert not (out_dir / "trials.rejected").exists()
    assert (out_dir / "trials.jsonl").read_bytes() == before
    # A doors record with a gate width (or a width missing) is refused.
    bad = {k: v for k, v in recs[0].items() if k != "widths"} | {"width": 60.0}
    cells, seeds = set(config.cells()), config.seeds()
    assert check_record(bad, cells, seeds, config.truth_keys()) == "wrong fields"
    assert check_record(recs[0] | {"widths": [1.0, float("nan")]}, cells, seeds, ("widths",))


def test_sweep(capsys, tmp_path) -> None:
    out_dir = tmp_path / "sw"
    code, out, err = run(
        capsys, "sweep", "--scenario", "building-small", "--trials", "2", "--p0", "0.5",
        "--node-times", "1e-4,1e-3", "--out", str(out_dir),
    )  # fmt: skip
    assert code == 0, err
    assert (out_dir / "sweep.csv").exists() and "| 0.001 | 0.5 | 2 |" in out


def test_live(capsys, tmp_path) -> None:
    pytest.importorskip("matplotlib")
    trace, png = tmp_path / "live.jsonl", tmp_path / "live.png"
    code, out, err = run(
        capsys, "live", "--scenario", "building-small", "--time-scale", "400", "--json",
        "--trace", str(trace), "--plot", str(png),
    )  # fmt: skip
    assert code == 0, err
    doc = json.loads(out)
    assert doc["route"] in {"fallback", "door 1", "door 2"} and len(doc["widths"]) == 2
    assert json.loads(trace.read_text().splitlines()[-1])["event"] == "arrive"
    assert png.stat().st_size > 10_000  # live measurements (tuples) are drawn too


@pytest.mark.parametrize(
    ("patch", "message"),
    [
        ({"doors.1.position": "[-200.0, 600.0]"}, "doors coincide"),
        ({"doors.0.route_length": "5000.0"}, "door no shorter than the fallback"),
        ({"doors.0.route_length": "10.0"}, "D unreachable"),
        ({"fallback.length": "10.0"}, "D unreachable"),
        ({"start": "[3.0, 7.0]", "planner.grid_spacing": "5000.0"}, "empty lattice"),
        ({"planner.grid_spacing": "0.01"}, "use a larger spacing"),
        ({"robot.max_speed": "nan"}, "max_speed"),
        ({"planner.improvement": '"psychic"'}, "improvement"),
    ],
)
def test_bad_doors_scenarios_one_line_exit_2(capsys, tmp_path, patch, message) -> None:
    text = _patched(patch)
    path = tmp_path / "bad.toml"
    path.write_text(text)
    code, out, err = run(capsys, "run", "--scenario", str(path))
    assert code == 2 and out == ""
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert message in err


def test_too_big_for_the_memory_limit_one_line_exit_2(capsys) -> None:
    try:
        for command in ("run", "plan", "live"):
            code, out, err = run(
                capsys, command, "--scenario", "building-small", "--memory-limit", "64KiB"
            )
            assert code == 2 and out == "" and len(err.strip().splitlines()) == 1
            assert "more than the memory limit" in err
    finally:
        resources.set_memory_limit(None)


def test_bad_doors_options_one_line_exit_2(capsys) -> None:
    for argv in (
        ["run", "--scenario", "building-small", "--p0", "1.5"],
        ["run", "--scenario", "building-small", "--speed", "-1"],
        ["table1", "--scenario", "building-small", "--p0", "0", "--trials", "1"],
    ):
        code, _out, err = run(capsys, *argv)
        assert code == 2 and len(err.strip().splitlines()) == 1, (argv, err)


def _patched(patch: dict[str, str]) -> str:
    """``building-small`` as TOML with the dotted keys replaced (``doors.<i>.key``)."""
    s = load_scenario("building-small")
    lines = scenario_to_toml(s).splitlines()
    out, section, door = [], "", -1
    for line in lines:
        if line.startswith("[["):
            door += 1
            section = f"doors.{door}"
        elif line.startswith("["):
            section = line.strip("[]")
        key = line.split(" = ")[0] if " = " in line else None
        full = (f"{section}.{key}" if section else key) if key else None
        if full in patch:
            line = f"{key} = {patch[full]}"
        out.append(line)
    return "\n".join(out) + "\n"


def test_plan_json_and_table(capsys) -> None:
    code, out, err = run(
        capsys, "plan", "--scenario", "building-small", "--iterations", "3", "--json"
    )
    assert code == 0, err
    doc = json.loads(out)
    assert doc["scenario"] == "building-small" and doc["p0"] == [0.5, 0.5]
    steps = doc["steps"]
    assert steps[0]["iteration"] == 0 and steps[0]["nodes"] > 0
    for prev, cur in itertools.pairwise(steps):
        assert cur["nodes"] == prev["next_nodes"]
        assert cur["best_cost"] <= prev["best_cost"] + 1e-9
    code, out, _ = run(capsys, "plan", "--scenario", "building-small", "--iterations", "1")
    assert code == 0 and "observation points" in out and "M nodes/s" in out


def test_learn_writes_a_model_the_doors_estimator_loads(capsys, tmp_path) -> None:
    model = tmp_path / "m.json"
    code, out, err = run(
        capsys, "learn", "--scenario", "building-small", "--cases", "300", "--out", str(model)
    )
    assert code == 0, err
    assert "held-out mean rho" in out
    doc = json.loads(model.read_text())
    assert doc["domain"] == "doors" and doc["training"]["cases"] == 300
    code, out, err = run(
        capsys, "run", "--scenario", "building-small", "--model", str(model), "--json"
    )
    assert code == 0, err
    assert DoorsDomain(load_scenario("building-small"), model=str(model)).estimator.prunes
    # A doors model is not a gate model (its features differ): one line, exit 2.
    code, out, err = run(capsys, "run", "--model", str(model))
    assert code == 2 and len(err.strip().splitlines()) == 1


def test_run_plot_draws_the_doors_map(capsys, tmp_path) -> None:
    pytest.importorskip("matplotlib")
    png, timing = tmp_path / "run.png", tmp_path / "timing.png"
    code, _, err = run(
        capsys, "run", "--scenario", "building-small", "--plot", str(png), "--timing", str(timing)
    )
    assert code == 0, err
    assert png.stat().st_size > 10_000 and timing.stat().st_size > 5_000


def test_planner_workers_changes_nothing_but_speed(capsys) -> None:
    args = ("run", "--scenario", "building-small", "--compare", "--json", "--seed", "3")
    code, one, err = run(capsys, *args)
    assert code == 0, err
    code, two, err = run(capsys, *args, "--planner-workers", "2")
    assert code == 0, err
    assert two == one
    code, plan, err = run(capsys, "plan", "--scenario", "building-small", "--json")
    assert code == 0, err
    code, plan2, err = run(
        capsys, "plan", "--scenario", "building-small", "--json", "--planner-workers", "3"
    )
    assert code == 0, err
    a, b = json.loads(plan), json.loads(plan2)
    for doc in (a, b):
        for step in doc["steps"]:
            del step["seconds"], step["count_seconds"]
    assert a == b


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (("--scenario", "building-small", "--planner-workers", "0"), "planner.workers"),
        (("--scenario", "building-small", "--planner-workers", "65"), "planner.workers"),
        (("--scenario", "building-small", "--planner-workers", "two"), "invalid int"),
        (("--planner-workers", "2"), "planner has none"),
    ],
)
def test_bad_planner_workers_give_one_line(capsys, argv, message) -> None:
    code, out, err = run(capsys, "run", *argv)
    assert code == 2 and out == ""
    assert message in err and err.count("\n") == 1


def _band_file(tmp_path, margin: float) -> str:
    """``building-small`` with both doors ``margin`` (s) short of the fallback from ``S``."""
    s = load_scenario("building-small")
    v, t_obs = s.max_speed, s.observation_time
    fb = s.fallback_time(s.start)
    length = (fb - margin - t_obs) * v - math.dist(s.start, s.doors[1].position)
    text = _patched(
        {
            "doors.0.position": "[-250.0, 600.0]",
            "doors.0.route_length": repr(length),
            "doors.1.route_length": repr(length),
        }
    )
    path = tmp_path / f"band-{margin:g}.toml"
    path.write_text(text)
    return str(path)


def test_doors_in_the_worth_trying_band_are_refused_cleanly(capsys, tmp_path) -> None:
    """Within 1e-9 s of the fallback a door passed validation and then ``plan`` and ``run``
    failed (exit 1, "the root belief is decided"); validation now uses normalisation's test."""
    inside = _band_file(tmp_path, 0.5e-9)
    for command in ("plan", "run"):
        code, out, err = run(capsys, command, "--scenario", inside)
        assert code == 2 and out == "", (command, err)
        assert err.count("\n") == 1 and "door no shorter than the fallback" in err
        assert "Traceback" not in err
    outside = _band_file(tmp_path, 1.5e-9)
    code, out, err = run(capsys, "plan", "--scenario", outside, "--iterations", "1", "--json")
    assert code == 0, err
    assert json.loads(out)["steps"][0]["nodes"] > 0


@pytest.mark.parametrize(
    ("value", "message"),
    [
        ("-1", "node_time must be non-negative"),
        ("-1e-300", "node_time must be non-negative"),
        ("nan", "node_time must be finite"),
        ("inf", "node_time must be finite"),
        ("1001", "node_time must be in [0, 1000] s/node"),
    ],
)
def test_bad_doors_node_time_one_line_exit_2(capsys, value, message) -> None:
    """``--node-time -1`` ran (decided at −1242 s) and ``nan`` wrote a bare NaN into the
    trace; the doors node time is validated as the gate world's ``[planner] node_time``."""
    code, out, err = run(capsys, "run", "--scenario", "building-small", f"--node-time={value}")
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and message in err, err


def test_doors_node_time_bounds_are_the_gate_worlds() -> None:
    """τ is the planning configuration's in both worlds, never written into a scenario."""
    gate = load_any("miura-shirai")
    doors = load_scenario("building-small")
    for s in (gate, doors):
        for tau in (0.0, 5e-4, 1000.0):
            assert planning_defaults(s).with_options(node_time=tau).node_time == tau
        for tau in (-1.0, math.nan, math.inf, 1000.5):
            with pytest.raises(resources.ScenarioError, match="node_time"):
                planning_defaults(s).with_options(node_time=tau)
    assert planning_defaults(doors).node_time == planning_defaults(gate).node_time


def test_table1_takes_workers_and_a_non_ascii_name(capsys, tmp_path) -> None:
    """``[planner] workers = 2`` came back ``2.0`` and an emoji name as a surrogate pair in
    the text the experiments hand their workers, and both were refused there."""
    text = builtin_text("building-small").replace("[planner]", "[planner]\nworkers = 2")
    text = text.replace('name = "building-small"', 'name = "Gebäude \\"Ost\\" 😀"')
    path = tmp_path / "custom.toml"
    path.write_text(text, encoding="utf-8")
    code, _, err = run(capsys, "run", "--scenario", str(path), "--mode", "sequential")
    assert code == 0, err
    out_dir = tmp_path / "t1"
    argv = ["--scenario", str(path), "--trials", "1", "--p0", "0.5", "--out", str(out_dir)]
    try:
        code, _out, err = run(capsys, "table1", *argv)
    finally:  # the cells this process kept hold searchers with 2 threads each: end them
        for domain, _ in experiments_run._WORKER.values():
            if hasattr(domain, "searcher"):  # a doors cell (the gate world's have none)
                domain.searcher.close()
        experiments_run._WORKER.clear()
    assert code == 0, err
    config = ExperimentConfig.from_json((out_dir / "config.json").read_text())
    s = parse_scenario(config.scenario)
    assert s.name == 'Gebäude "Ost" 😀' and s.workers == 2
