"""``table1``/``sweep --keep-moving``: a driving robot kept moving, end to end (model §6.3).

The experiment's configuration carries ``keep_moving``; it enters ``config.json``
and the records' digest only when on, so every existing results directory (and
the digests of its records) is unchanged; a robot without limits is refused in
one line.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

import pytest

from pacs.cli import main
from pacs.domains import load_scenario, override
from pacs.experiments.config import KEEP_MOVING_NEEDS_LIMITS, cell_digest
from pacs.experiments.run import ExperimentConfig, ExperimentError, make_config, run_experiment

ROOT = Path(__file__).resolve().parents[2]
WORLDS = ("miura-shirai", "building-small")


def _dynamic(name: str) -> Any:
    return override(load_scenario(name), robot="dynamic")


def _config(name: str, keep_moving: bool, trials: int = 3, kind: str = "table1"):
    """A small experiment of the driving robot: one cell, the paper's four modes."""
    taus = [5e-4] if kind == "sweep" else None
    return make_config(
        kind, _dynamic(name), [0.3], trials, 1, taus, modes=("sequential", "awp", "pwa", "both"),
        keep_moving=keep_moving,
    )  # fmt: skip


def _run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


# -- the configuration --------------------------------------------------------------


@pytest.mark.parametrize("kind", ["table1", "sweep"])
def test_the_configuration_round_trips_and_says_keep_moving_only_when_on(kind: str) -> None:
    on, off = _config("miura-shirai", True, kind=kind), _config("miura-shirai", False, kind=kind)
    assert on.keep_moving and not off.keep_moving
    assert json.loads(on.to_json())["keep_moving"] is True
    assert "keep_moving" not in json.loads(off.to_json())  # the file of every other experiment
    for cfg in (on, off):
        assert ExperimentConfig.from_json(cfg.to_json()) == cfg
        assert cfg.normalised() == cfg
    assert on == dataclasses.replace(off, keep_moving=True)
    assert not on.same_experiment(off) and not off.same_experiment(on)


@pytest.mark.parametrize("value", [1, 0, "true", None, []])
def test_a_keep_moving_that_is_not_a_boolean_is_not_a_configuration(value: object) -> None:
    doc = json.loads(_config("miura-shirai", False).to_json())
    doc["keep_moving"] = value
    with pytest.raises(ExperimentError, match="not an experiment configuration"):
        ExperimentConfig.from_json(json.dumps(doc))


#: Digests of cells written before ``keep_moving`` existed (``make_config("table1",
#: scenario, [0.3], 2, 1)``, τ = 5e-4): they must not change.
KNOWN_DIGESTS = {
    ("miura-shirai", None): "1a43b2d940f2fcf2",
    ("miura-shirai", "dynamic"): "bbff463720d06fe5",
    ("building-small", "dynamic"): "65226c0e8df8449f",
}


@pytest.mark.parametrize(("name", "robot"), list(KNOWN_DIGESTS))
def test_the_digest_changes_only_when_keeping_moving(name: str, robot: str | None) -> None:
    s = load_scenario(name) if robot is None else override(load_scenario(name), robot=robot)
    off = make_config("table1", s, [0.3], 2, 1)
    tau = off.node_times[0]
    assert off.digest(tau) == KNOWN_DIGESTS[name, robot]
    assert cell_digest(off.scenario, off.planning_config(tau), off.model) == off.digest(tau)
    if robot is not None:
        on = make_config("table1", s, [0.3], 2, 1, keep_moving=True)
        assert on.digest(tau) != off.digest(tau) and len(on.digest(tau)) == len(off.digest(tau))


def test_the_committed_results_read_back_byte_for_byte() -> None:
    configs = sorted((ROOT / "results").glob("*/config.json"))
    assert configs
    for path in configs:
        text = path.read_text("utf-8")
        cfg = ExperimentConfig.from_json(text)
        assert not cfg.keep_moving and cfg.to_json() == text, path


def test_the_robot_a_configuration_names() -> None:
    assert make_config("table1", load_scenario(), [0.3], 1, 1).robot() == "ideal"
    assert _config("building-small", False).robot() == "dynamic"
    assert _config("building-small", True).robot() == "dynamic, keeping moving"


# -- refusals -----------------------------------------------------------------------


@pytest.mark.parametrize("name", WORLDS)
def test_keeping_the_papers_robot_moving_is_refused(name: str) -> None:
    for s in (load_scenario(name), override(_dynamic(name), robot="ideal")):
        with pytest.raises(ExperimentError) as info:
            make_config("table1", s, [0.3], 1, 1, keep_moving=True)
        assert str(info.value) == KEEP_MOVING_NEEDS_LIMITS


def test_a_scenario_that_gives_limits_keeps_moving_without_robot_dynamic() -> None:
    s = load_scenario().replace(robot={"accel": 10.0})
    assert make_config("table1", s, [0.3], 1, 1, keep_moving=True).robot() == (
        "dynamic, keeping moving"
    )


@pytest.mark.parametrize("command", ["table1", "sweep"])
@pytest.mark.parametrize("name", WORLDS)
@pytest.mark.parametrize("robot", [(), ("--robot", "ideal")])
def test_the_cli_refuses_keeping_the_papers_robot_moving_in_one_line(
    capsys, tmp_path: Path, command: str, name: str, robot: tuple[str, ...]
) -> None:
    out = tmp_path / "out"
    argv = [command, "--scenario", name, *robot, "--keep-moving", "--trials", "1", "--out"]
    code, stdout, err = _run(capsys, *argv, str(out))
    assert code == 2 and stdout == ""
    assert err == f"pacs {command}: {KEEP_MOVING_NEEDS_LIMITS}\n"
    assert not out.exists()  # refused before anything is written


# -- running --------------------------------------------------------------------------


def _by_trial(records: list[dict[str, Any]]) -> dict[tuple[Any, ...], dict[str, Any]]:
    return {(r["node_time"], r["p0"], r["seed"], r["mode"]): r for r in records}


@pytest.mark.parametrize("name", WORLDS)
def test_a_table1_that_keeps_moving_decides_no_later_on_the_same_seeds(
    tmp_path: Path, name: str
) -> None:
    """Sequential and PWA are unchanged; AWP and both decide no later, here earlier.

    Keeping moving changes only planning steps that move (AWP's cases 1 and 2a),
    which sequential and PWA do not take: their records are the same trials,
    by construction. Model §6.3 guarantees no time for the others; on these seeds
    AWP and both decide no later than braking after every step and, summed,
    earlier (measured, as tests/core/test_dynamic_sim.py does on 8 seeds). The
    braking run goes first in this process, so a cache shared with it would replay
    its episodes and the keep-moving run would not be earlier.
    """
    rest_cfg, keep_cfg = _config(name, False), _config(name, True)
    rest = _by_trial(run_experiment(rest_cfg, tmp_path / "rest", jobs=1, progress=False))
    keep = _by_trial(run_experiment(keep_cfg, tmp_path / "keep", jobs=1, progress=False))
    assert rest.keys() == keep.keys()
    tau = keep_cfg.node_times[0]
    assert {r["experiment"] for r in keep.values()} == {keep_cfg.digest(tau)}
    assert {r["experiment"] for r in rest.values()} == {rest_cfg.digest(tau)}
    earlier = {"awp": 0.0, "both": 0.0}
    for key, r in rest.items():
        k, mode = keep[key], key[3]
        if mode in ("sequential", "pwa"):
            assert {**k, "experiment": ""} == {**r, "experiment": ""}
        elif mode in earlier:
            assert k["t_decide"] <= r["t_decide"] + 1e-9, key
            earlier[mode] += r["t_decide"] - k["t_decide"]
    assert all(v > 0 for v in earlier.values()), earlier


def test_the_cli_keeps_moving_says_so_and_keeps_the_two_apart(capsys, tmp_path: Path) -> None:
    out = str(tmp_path / "keep")
    argv = ["table1", "--robot", "dynamic", "--trials", "2", "--p0", "0.3", "--out", out]
    code, stdout, err = _run(capsys, *argv, "--keep-moving")
    assert code == 0, err
    assert stdout.splitlines()[-1].endswith(" (robot dynamic, keeping moving)")
    assert json.loads((tmp_path / "keep" / "config.json").read_text())["keep_moving"] is True
    code, stdout, err = _run(capsys, *argv)  # braking after every step: another experiment
    assert code == 2 and stdout == "" and err.count("\n") == 1
    assert "keep_moving differ" in err
    code, stdout, _ = _run(capsys, *argv[:-1], str(tmp_path / "rest"))
    assert code == 0 and stdout.splitlines()[-1].endswith(" (robot dynamic)")


def test_worker_processes_keep_moving_too(tmp_path: Path) -> None:
    """Two cells: two tasks, one per worker process (one task would run here)."""
    cfg = make_config("table1", _dynamic("miura-shirai"), [0.3, 0.7], 2, 1, keep_moving=True)
    here = run_experiment(cfg, tmp_path / "here", jobs=1, progress=False)
    pool = run_experiment(cfg, tmp_path / "pool", jobs=2, progress=False)
    assert pool == here
