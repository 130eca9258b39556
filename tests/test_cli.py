"""The command line end to end (in-process, through ``pacs.cli.main``)."""

from __future__ import annotations

import itertools
import json

import pytest

from pacs.cli import main
from pacs.world import parse_scenario


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_plan_json(capsys) -> None:
    code, out, _ = run(capsys, "plan", "--iterations", "2", "--improvement", "exhaustive", "--json")
    assert code == 0
    doc = json.loads(out)
    assert doc["scenario"] == "miura-shirai" and doc["p0"] == 0.4
    assert doc["improvement"] == "exhaustive"
    steps = doc["steps"]
    assert [s["iteration"] for s in steps] == [0, 1, 2]
    keys = {
        "best_subgoal",
        "best_cost",
        "candidates",
        "open_nodes",
        "nodes",
        "next_nodes",
        "seconds",
    }
    assert keys <= set(steps[0])
    for prev, cur in itertools.pairwise(steps):
        assert cur["nodes"] == prev["next_nodes"]
        assert cur["best_cost"] <= prev["best_cost"] + 1e-9
    assert steps[0]["nodes"] == 388


def test_plan_table_and_p0(capsys) -> None:
    code, out, _ = run(capsys, "plan", "--p0", "0.9", "--iterations", "1")
    assert code == 0
    assert "p0 0.9" in out and "best subgoal" in out and "M nodes/s" in out


def test_plan_with_scenario_file(capsys, tmp_path) -> None:
    code, text, _ = run(capsys, "scenario", "show", "miura-shirai")
    assert code == 0
    parse_scenario(text)
    path = tmp_path / "s.toml"
    path.write_text(text.replace("p0 = 0.4", "p0 = 0.6"))
    code, out, _ = run(capsys, "plan", "--scenario", str(path), "--iterations", "0", "--json")
    assert code == 0 and json.loads(out)["p0"] == 0.6


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["plan", "--p0", "1.2"], "p0 must be in (0, 1)"),
        (["plan", "--improvement", "magic"], "invalid choice"),
        (["plan", "--scenario", "nowhere.toml"], "no built-in scenario or file"),
        (["plan", "--iterations", "-1"], "non-negative"),
        (["plan", "--bogus"], "unrecognized arguments"),
        (["scenario", "show", "nope"], "unknown built-in scenario"),
        (["plan", "--model", "missing.json", "--improvement", "learned"], "cannot read model"),
    ],
)
def test_bad_input_is_one_line_exit_2(capsys, argv: list[str], needle: str) -> None:
    code, _, err = run(capsys, *argv)
    assert code == 2
    assert needle in err
    assert err.count("\n") == 1 and "Traceback" not in err


def test_bad_scenario_file(capsys, tmp_path) -> None:
    path = tmp_path / "bad.toml"
    path.write_text("[robot]\nmax_speed = -1\n")
    code, _, err = run(capsys, "plan", "--scenario", str(path))
    assert code == 2 and "missing value" in err


def test_learn_command(capsys, tmp_path) -> None:
    out_file = tmp_path / "m.json"
    code, out, _ = run(capsys, "learn", "--cases", "600", "--seed", "3", "--out", str(out_file))
    assert code == 0 and "MAE" in out
    doc = json.loads(out_file.read_text())
    assert doc["training"]["seed"] == 3 and doc["training"]["cases"] == 600
    code, _, _ = run(capsys, "plan", "--model", str(out_file), "--iterations", "1")
    assert code == 0
