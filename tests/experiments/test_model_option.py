"""``--model`` for experiments and live runs: learn an estimator, then measure it.

The model written by ``pacs learn`` must reach the trials wherever they run:
this process, local worker processes (``--jobs 2``) or Dask workers; it is part
of the experiment's arguments, so another model is another experiment.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from pacs.cli import main
from pacs.core.config import PlanningConfig
from pacs.domains import load_scenario, scenario_to_toml
from pacs.experiments.run import make_config, run_task
from pacs.experiments.store import ExperimentConfig


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def model(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A small model of ``pacs learn`` (another estimate than the shipped one)."""
    path = tmp_path_factory.mktemp("model") / "m.json"
    assert main(["learn", "--cases", "200", "--seed", "5", "--out", str(path)]) == 0
    return path


def _records(out: Path) -> list[dict]:
    lines = (out / "trials.jsonl").read_text().splitlines()
    recs = [json.loads(line) for line in lines]
    return sorted(recs, key=lambda r: (r["node_time"], r["p0"], r["seed"], r["mode"]))


def test_table1_with_a_learned_model_end_to_end(capsys, tmp_path: Path, model: Path) -> None:
    argv = ["table1", "--trials", "2", "--p0", "0.3,0.7"]
    code, _, _ = run(capsys, *argv, "--model", str(model), "--out", str(tmp_path / "mine"))
    assert code == 0
    config = json.loads((tmp_path / "mine" / "config.json").read_text())
    assert config["model"] == model.read_text()  # the directory says which model
    code, _, _ = run(capsys, *argv, "--out", str(tmp_path / "shipped"))
    assert code == 0
    assert "model" not in json.loads((tmp_path / "shipped" / "config.json").read_text())
    mine, shipped = _records(tmp_path / "mine"), _records(tmp_path / "shipped")
    assert [r["nodes"] for r in mine] != [r["nodes"] for r in shipped]  # the model was used
    # The same experiment in two worker processes: the model reached them.
    code, _, _ = run(
        capsys, *argv, "--model", str(model), "--jobs", "2", "--out", str(tmp_path / "pool")
    )
    assert code == 0
    assert _records(tmp_path / "pool") == mine
    # Another model on the same directory is another experiment: refused in one line.
    code, _, err = run(capsys, *argv, "--out", str(tmp_path / "mine"))
    assert code == 2 and "model differ" in err and err.count("\n") == 1


def test_sweep_with_a_learned_model(capsys, tmp_path: Path, model: Path) -> None:
    argv = ["sweep", "--trials", "2", "--p0", "0.5", "--node-times", "1e-3"]
    code, out, _ = run(capsys, *argv, "--model", str(model), "--out", str(tmp_path / "s"))
    assert code == 0 and "| 0.001 | 0.5 | 2 |" in out
    assert json.loads((tmp_path / "s" / "config.json").read_text())["model"] == model.read_text()


def test_a_task_runs_with_the_model_text(model: Path) -> None:
    """What a Dask worker runs: the task carries the model's text, not a path."""
    text = scenario_to_toml(load_scenario("miura-shirai"))
    planning = PlanningConfig(node_time=5e-4)
    mine = run_task(text, planning, 0.3, [1], model.read_text())
    shipped = run_task(text, planning, 0.3, [1])
    assert mine[0][0] == shipped[0][0] == (5e-4, 0.3, 1)
    assert mine[0][1] != shipped[0][1]


def test_live_with_a_learned_model(capsys, model: Path) -> None:
    code, out, _ = run(capsys, "live", "--time-scale", "2000", "--model", str(model))
    assert code == 0 and out.startswith("scenario miura-shirai")
    code, _, err = run(capsys, "live", "--model", "nowhere.json")
    assert code == 2 and err.startswith("pacs live: cannot read model nowhere.json")


@pytest.mark.parametrize("command", ["table1", "sweep", "live", "run", "plan"])
def test_a_model_needs_the_learned_estimator(
    capsys, monkeypatch, tmp_path: Path, model: Path, command: str
) -> None:
    monkeypatch.chdir(tmp_path)  # refused before anything is written, out/ included
    code, _, err = run(capsys, command, "--improvement", "optimistic", "--model", str(model))
    assert code == 2 and err.count("\n") == 1
    assert err.startswith(f"pacs {command}: --model is for the learned estimator")
    assert not any(tmp_path.iterdir())


def test_a_bad_model_is_refused_before_any_trial(capsys, tmp_path: Path) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text('{"format": "pacs-learned-improvement/1"}')
    code, _, err = run(capsys, "table1", "--model", str(bad), "--out", str(tmp_path / "o"))
    assert code == 2 and err.startswith("pacs table1: ") and "features must be" in err
    assert not (tmp_path / "o").exists()


def test_config_with_a_model_round_trips_and_old_ones_still_load() -> None:
    s = load_scenario("miura-shirai")
    with_model = make_config("table1", s, [0.3], 2, 1, model='{"m": 1}')
    assert ExperimentConfig.from_json(with_model.to_json()) == with_model
    without = make_config("table1", s, [0.3], 2, 1)
    assert "model" not in json.loads(without.to_json())  # unchanged file for old experiments
    assert ExperimentConfig.from_json(without.to_json()) == without
    doc = json.loads(with_model.to_json())
    doc["model"] = 3
    with pytest.raises(ValueError, match="not an experiment configuration"):
        ExperimentConfig.from_json(json.dumps(doc))
