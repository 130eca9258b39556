"""Experiments: tables, resumption (including a real kill), refusal, Dask."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from pacs import PlanningConfig, load_scenario
from pacs.cli import main
from pacs.core.sim import MODES
from pacs.domains import scenario_to_toml
from pacs.experiments import run as run_module
from pacs.experiments.run import (
    ExperimentError,
    load_trials,
    make_config,
    run_experiment,
    summarise,
    write_table1,
)

SCEN = load_scenario("miura-shirai")


def small_config(trials: int = 6, p0s=(0.3, 0.7)):
    return make_config("table1", SCEN, list(p0s), trials, 1)


def test_run_summarise_and_resume_without_rework(tmp_path: Path) -> None:
    cfg = small_config()
    recs = run_experiment(cfg, tmp_path, jobs=1, progress=False)
    assert len(recs) == 2 * 6 * len(MODES)
    lines = (tmp_path / "trials.jsonl").read_text().splitlines()
    assert len(lines) == 2 * 6 * len(MODES)
    rows = summarise(recs)
    assert [r["p0"] for r in rows] == [0.3, 0.7] and all(r["trials"] == 6 for r in rows)
    for r in rows:
        assert r["pwa_max"] >= r["pwa_mean"]
        assert r["paper_awp"] > 0
    # A rerun with the same arguments runs nothing and changes nothing.
    calls: list[int] = []
    again = run_experiment(cfg, tmp_path, jobs=1, progress=False, on_trial=calls.append)
    assert calls == [] and again == recs
    assert (tmp_path / "trials.jsonl").read_text().splitlines() == lines


def test_refuses_other_arguments(tmp_path: Path) -> None:
    run_experiment(small_config(3), tmp_path, jobs=1, progress=False)
    with pytest.raises(ExperimentError, match="trials differ"):
        run_experiment(small_config(4), tmp_path, jobs=1, progress=False)


def test_torn_tail_and_incomplete_trial_are_repaired(tmp_path: Path) -> None:
    cfg = small_config(5)
    full = run_experiment(cfg, tmp_path / "full", jobs=1, progress=False)
    part = tmp_path / "part"
    part.mkdir()
    (part / "config.json").write_text(cfg.to_json())
    lines = (tmp_path / "full" / "trials.jsonl").read_text().splitlines(keepends=True)
    # Keep 2 whole trials, then all but one line of the next, then a torn line.
    n = len(MODES)
    (part / "trials.jsonl").write_text("".join(lines[: 3 * n - 1]) + lines[3 * n - 1][:17])
    loaded = load_trials(part / "trials.jsonl", cfg)
    assert loaded.dirty and len(loaded.records) == 2 * len(MODES)
    resumed = run_experiment(cfg, part, jobs=1, progress=False)
    assert resumed == full
    got = load_trials(part / "trials.jsonl", cfg)
    assert not got.dirty and len(got.records) == len(full)


def test_killed_run_resumes_to_the_same_table(tmp_path: Path) -> None:
    """Kill a real run with SIGKILL mid-way, resume it, compare with an uninterrupted run."""
    args = [
        sys.executable, "-m", "pacs.cli", "sweep", "--scenario", "miura-shirai-fine",
        "--trials", "30", "--p0", "0.3,0.5,0.7", "--node-times", "1e-4,5e-4,2e-3,1e-2",
        "--jobs", "1",
    ]  # fmt: skip
    killed = tmp_path / "killed"
    proc = subprocess.Popen([*args, "--out", str(killed)], stdout=subprocess.DEVNULL)
    trials = killed / "trials.jsonl"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        if trials.exists() and trials.stat().st_size > 0:
            break
        time.sleep(0.005)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert proc.returncode == -signal.SIGKILL, "the run finished before it could be killed"
    cfg = make_config(
        "sweep",
        load_scenario("miura-shirai-fine"),
        [0.3, 0.5, 0.7],
        30,
        1,
        [1e-4, 5e-4, 2e-3, 1e-2],
    )
    loaded = load_trials(trials, cfg)
    assert not loaded.dirty, "a killed run leaves no partial or duplicated line"
    assert 0 < len(loaded.records) < 12 * 30 * len(MODES)
    assert not (killed / "sweep.csv").exists()
    subprocess.run([*args, "--out", str(killed)], check=True, stdout=subprocess.DEVNULL)
    clean = tmp_path / "clean"
    subprocess.run([*args, "--out", str(clean)], check=True, stdout=subprocess.DEVNULL)
    assert (killed / "sweep.csv").read_text() == (clean / "sweep.csv").read_text()
    assert (killed / "sweep.md").read_text() == (clean / "sweep.md").read_text()
    k_lines = sorted(trials.read_text().splitlines())
    c_lines = sorted((clean / "trials.jsonl").read_text().splitlines())
    assert k_lines == c_lines


def test_parallel_processes_match_serial(tmp_path: Path) -> None:
    cfg = small_config(8)
    serial = run_experiment(cfg, tmp_path / "a", jobs=1, progress=False)
    parallel = run_experiment(cfg, tmp_path / "b", jobs=2, progress=False)
    assert serial == parallel


def test_dask_local_cluster(tmp_path: Path) -> None:
    distributed = pytest.importorskip("distributed")
    cfg = small_config(4)
    serial = run_experiment(cfg, tmp_path / "serial", jobs=1, progress=False)
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster:
        assert cluster.scheduler_address.startswith("tcp://")
        got = run_experiment(cfg, tmp_path / "dask", scheduler=cluster.scheduler_address)
    assert got == serial


def _dask_doors_sweep(
    distributed: Any, workers: int, out: Path, trials: str, node_times: str, *extra: str
) -> int:
    """``pacs sweep --scenario building-small`` at p0 0.5 on a local Dask cluster."""
    with distributed.LocalCluster(
        n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster:
        return main(
            ["sweep", "--scenario", "building-small", "--trials", trials, "--p0", "0.5",
             "--node-times", node_times, "--out", str(out),
             "--scheduler", cluster.scheduler_address, *extra]
        )  # fmt: skip


def test_dask_sweep_of_the_doors_world_matches_serial(tmp_path: Path, capsys) -> None:
    """``pacs sweep --scenario building-small --scheduler …`` gives the serial records."""
    distributed = pytest.importorskip("distributed")
    cfg = make_config("sweep", load_scenario("building-small"), [0.5], 3, 1, [1e-4, 1e-3])
    serial = run_experiment(cfg, tmp_path / "serial", jobs=1, progress=False)
    code = _dask_doors_sweep(distributed, 2, tmp_path / "dask", "3", "1e-4,1e-3")
    assert code == 0 and "| 0.001 | 0.5 | 3 |" in capsys.readouterr().out

    def order(records: list[dict]) -> list[dict]:  # Dask returns tasks as they finish
        return sorted(records, key=lambda r: (r["node_time"], r["p0"], r["seed"], r["mode"]))

    got = load_trials(tmp_path / "dask" / "trials.jsonl", cfg).records
    assert order(got) == order(serial) and len(got) == 2 * 3 * len(MODES)
    assert {r["route"] for r in serial} <= {"fallback", "door 1", "door 2"}


def test_dask_workers_log_records_show_with_verbose(tmp_path: Path, capsys) -> None:
    """``-v`` shows the Dask workers' ``pacs`` records, as a local pool's (not this pid's)."""
    distributed = pytest.importorskip("distributed")
    code = _dask_doors_sweep(distributed, 1, tmp_path / "dask", "1", "1e-3", "-v")
    err = capsys.readouterr().err
    pids = {int(m) for m in re.findall(r"pid (\d+): preparing cell", err)}
    assert code == 0 and pids and os.getpid() not in pids


def test_speed_overrides_the_robot_and_is_part_of_the_experiment(tmp_path: Path) -> None:
    argv = ["table1", "--scenario", "building-small", "--trials", "2", "--p0", "0.5"]
    assert main([*argv, "--speed", "25", "--out", str(tmp_path / "a")]) == 0
    assert main([*argv, "--out", str(tmp_path / "b")]) == 0

    def arrivals(d: str) -> dict[tuple[int, str], float]:
        lines = (tmp_path / d / "trials.jsonl").read_text().splitlines()
        return {(r["seed"], r["mode"]): r["t_arrive"] for r in map(json.loads, lines)}

    slow, fast = arrivals("a"), arrivals("b")
    assert len(slow) == 2 * len(MODES) and slow.keys() == fast.keys()
    assert all(slow[k] > fast[k] for k in slow), "half the speed arrives later"
    # The same directory with another speed is another experiment: refused.
    assert main([*argv, "--speed", "50", "--out", str(tmp_path / "a")]) == 2


def test_unreachable_scheduler_is_a_clear_error(tmp_path: Path, capsys) -> None:
    code = main(
        ["table1", "--trials", "2", "--p0", "0.5", "--out", str(tmp_path),
         "--scheduler", "tcp://127.0.0.1:9", "--scheduler-timeout", "0.5"]
    )  # fmt: skip
    err = capsys.readouterr().err
    assert code == 2 and "Dask scheduler" in err and err.count("\n") == 1
    assert not (tmp_path / "config.json").exists(), "a failed start leaves no configuration"
    # The corrected rerun (other arguments, no scheduler) is not refused.
    assert (
        main(["table1", "--trials", "3", "--p0", "0.5", "--jobs", "1", "--out", str(tmp_path)]) == 0
    )


def test_table1_cli_writes_every_output(tmp_path: Path, capsys) -> None:
    code = main(
        ["table1", "--trials", "4", "--p0", "0.1,0.9", "--jobs", "2", "--out", str(tmp_path)]
    )
    out, err = capsys.readouterr()
    assert code == 0
    assert err == "", "no progress bar when stderr is not a terminal"
    for name in ("trials.jsonl", "table.csv", "table.md", "table1.png", "config.json"):
        assert (tmp_path / name).exists()
    assert "| 0.1 | 4 |" in out and "paper AWP" in out
    header = (tmp_path / "table.csv").read_text().splitlines()[0].split(",")
    assert header[:7] == ["p0", "trials", "awp_mean", "awp_ci95", "pwa_mean", "pwa_ci95", "pwa_max"]
    rows = summarise([json.loads(x) for x in (tmp_path / "trials.jsonl").read_text().splitlines()])
    write_table1(rows, tmp_path)


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["table1", "--p0", "0.1,x"], "comma-separated"),
        (["table1", "--p0", "1.5"], "p0 must be in (0, 1)"),
        (["table1", "--trials", "0"], "at least 1"),
        (["table1", "--jobs", "0"], "--jobs must be between 1 and"),
        (["table1", "--jobs", "99999999999999999999"], "--jobs must be between 1 and"),
        (["table1", "--trials", "1000000000"], "exceed the limit"),
        (["table1", "--scheduler", "foo"], "--scheduler must look like"),
        (["table1", "--scheduler", "tcp://localhost"], "--scheduler must look like"),
        (["table1", "--scheduler", "http://localhost:8787"], "web address"),
        (["table1", "--scheduler-timeout", "nan"], "--scheduler-timeout"),
        (["sweep", "--node-times", "1e308"], "at most"),
        (["sweep", "--node-times", "-1"], "non-negative"),
    ],
)
def test_experiment_bad_input(tmp_path: Path, capsys, argv, needle) -> None:
    code = main([*argv, "--out", str(tmp_path / "x")])
    err = capsys.readouterr().err
    assert code == 2 and needle in err and err.count("\n") == 1


@pytest.mark.slow
def test_full_table1_runs(tmp_path: Path) -> None:
    cfg = make_config("table1", SCEN, [0.1, 0.3, 0.5, 0.7, 0.9], 100, 1)
    recs = run_experiment(cfg, tmp_path, jobs=2, progress=False)
    assert len(recs) == 500 * len(MODES)


def test_a_process_keeps_its_two_most_recent_cells_only(monkeypatch) -> None:
    """Cells' domains and caches are dropped least recently used first (memory stays bounded)."""
    monkeypatch.setattr(run_module, "_WORKER", {})
    text = scenario_to_toml(load_scenario("building-small"))
    planning = PlanningConfig(node_time=1e-3)
    first = run_module._cell(text, planning, 0.5)
    run_module._cell(text, planning, 0.7)
    assert run_module._cell(text, planning, 0.5) is first  # kept, now the most recent
    run_module._cell(text, planning, 0.3)
    kept = [(text, planning, 0.5, None, False), (text, planning, 0.3, None, False)]
    assert list(run_module._WORKER) == kept
    moving = run_module._cell(text, planning, 0.3, keep_moving=True)  # another cache
    assert moving is not run_module._cell(text, planning, 0.3)


def test_table_csv_leaves_undefined_cells_empty(tmp_path) -> None:
    """The doors world has no paper figures: empty cells, never ``nan``."""
    import csv as csv_module
    import math as m

    from pacs.experiments.run import TABLE1_COLUMNS, write_table1

    row = {c: 1.5 for c in TABLE1_COLUMNS}
    row.update(trials=3, paper_awp=m.nan, paper_pwa=m.nan, paper_pwa_max=m.nan)
    write_table1([row], tmp_path)
    text = (tmp_path / "table.csv").read_text()
    assert "nan" not in text
    (cells,) = list(csv_module.DictReader(text.splitlines()))
    assert cells["paper_awp"] == cells["paper_pwa"] == cells["paper_pwa_max"] == ""
    assert cells["awp_mean"] == "1.5" and cells["trials"] == "3"
