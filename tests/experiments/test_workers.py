"""Worker processes: no orphans after SIGKILL, prompt clean stops, logs, pool sizing, Dask."""

from __future__ import annotations

import json
import logging
import os
import signal
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import pytest

from pacs import load_scenario
from pacs.cli import main
from pacs.core.sim import MODES
from pacs.experiments import run as experiments
from pacs.experiments.run import (
    ExperimentError,
    Measured,
    _pays_for_a_pool,
    run_experiment,
    run_trials,
)
from pacs.experiments.store import load_trials, make_config
from pacs.experiments.workers import WorkerPool

SCEN = load_scenario("miura-shirai")
BIG = ["table1", "--trials", "4000", "--p0", "0.3,0.5,0.7"]


def small_config(trials: int = 4, p0s=(0.3, 0.7)):
    return make_config("table1", SCEN, list(p0s), trials, 1)


def children(pid: int) -> set[int]:
    """Every live descendant of ``pid`` (from /proc)."""
    kids: dict[int, list[int]] = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
            except OSError:
                continue
            ppid = int(stat.rsplit(")", 1)[1].split()[1])
            kids.setdefault(ppid, []).append(int(entry.name))
    found, todo = set(), [pid]
    while todo:
        for k in kids.get(todo.pop(), []):
            found.add(k)
            todo.append(k)
    return found


def alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def start(tmp_path: Path, argv: list[str], **kw) -> tuple[subprocess.Popen, Path]:
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "pacs.cli", *argv, "--out", str(out)]
    proc = subprocess.Popen(
        cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, **kw
    )  # fmt: skip
    trials = out / "trials.jsonl"
    deadline = time.monotonic() + 60
    while not (trials.exists() and trials.stat().st_size > 0):
        assert proc.poll() is None, proc.stderr.read() if proc.stderr else ""
        assert time.monotonic() < deadline, "no trial written within 60 s"
        time.sleep(0.01)
    return proc, out


pytestmark = pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc")


@pytest.mark.slow
def test_sigkill_of_the_parent_leaves_no_child(tmp_path: Path) -> None:
    proc, _ = start(tmp_path, [*BIG, "--jobs", "2"])
    kids = children(proc.pid)
    assert len(kids) >= 2, "two workers"
    proc.kill()
    proc.wait()
    deadline = time.monotonic() + 5
    while (left := {k for k in kids if alive(k)}) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not left, f"orphans survived their parent: {left}"


@pytest.mark.slow
@pytest.mark.parametrize(
    ("sig", "jobs"),
    [(signal.SIGINT, "2"), (signal.SIGTERM, "2"), (signal.SIGHUP, "1")],
)
def test_signal_stops_at_once_says_so_and_keeps_the_store(tmp_path: Path, sig, jobs) -> None:
    proc, out = start(tmp_path, [*BIG, "--jobs", jobs], start_new_session=True)
    kids = children(proc.pid)
    t0 = time.monotonic()
    if sig == signal.SIGINT:
        os.killpg(proc.pid, sig)  # Ctrl-C reaches the whole foreground group
    else:
        os.kill(proc.pid, sig)
    _, err = proc.communicate(timeout=30)
    elapsed = time.monotonic() - t0
    assert proc.returncode == 128 + sig
    assert err.count("\n") == 1 and f"stopped by {signal.Signals(sig).name}" in err, err
    assert elapsed < 1.5, f"took {elapsed:.2f} s to stop"
    cfg = make_config("table1", SCEN, [0.3, 0.5, 0.7], 4000, 1)
    loaded = load_trials(out / "trials.jsonl", cfg)
    assert not loaded.dirty and len(loaded.records) > 0
    time.sleep(0.2)
    assert not {k for k in kids if alive(k)}, "workers are gone"


@pytest.mark.slow
def test_worker_logs_reach_the_parent_at_its_level(tmp_path: Path, caplog) -> None:
    caplog.set_level(logging.DEBUG, logger="pacs")  # restored after the test
    argv = ["-v", "table1", "--trials", "2", "--p0", "0.3,0.7", "--jobs", "2"]
    assert main([*argv, "--out", str(tmp_path)]) == 0
    worker = [r for r in caplog.records if r.process != os.getpid()]
    assert any("preparing cell" in r.getMessage() for r in worker), "worker debug logs relayed"
    caplog.clear()
    logging.getLogger("pacs").setLevel(logging.WARNING)
    assert main([*argv[1:], "--out", str(tmp_path / "quiet")]) == 0
    assert not [r for r in caplog.records if r.process != os.getpid()]


def test_pool_pays_only_for_enough_work_and_idle_cores() -> None:
    idle = Measured(wall=1.0, cpu=1.0, done=10, left=1000, cores=2, load=1.0)
    assert _pays_for_a_pool(idle) == 2  # 100 s left on an idle machine
    assert _pays_for_a_pool(replace(idle, left=40)) == 0  # 4 s left: a pool costs more
    assert _pays_for_a_pool(replace(idle, cores=1)) == 0
    assert _pays_for_a_pool(replace(idle, left=1)) == 0
    assert _pays_for_a_pool(replace(idle, load=12.0)) == 0  # the machine is busy
    assert _pays_for_a_pool(replace(idle, cpu=0.5)) == 0  # this process got half a core
    assert _pays_for_a_pool(replace(idle, cores=8, load=4.0)) == 5  # 5 cores idle


def test_default_jobs_runs_small_work_in_process(tmp_path: Path, monkeypatch) -> None:
    serial = run_experiment(small_config(), tmp_path / "a", jobs=1, progress=False)

    def no_pool(workers: int) -> None:
        raise AssertionError("a pool was started for a small run")

    monkeypatch.setattr(experiments, "WorkerPool", no_pool)
    assert run_experiment(small_config(), tmp_path / "b", jobs=None, progress=False) == serial


def test_default_jobs_moves_large_work_to_a_pool(tmp_path: Path, monkeypatch) -> None:
    serial = run_experiment(small_config(12), tmp_path / "a", jobs=1, progress=False)
    monkeypatch.setattr(experiments, "usable_cores", lambda: 2)
    monkeypatch.setattr(experiments, "MEASURE_WINDOW", 0.0)
    monkeypatch.setattr(experiments, "POOL_STARTUP", 0.0)  # any work pays for a pool
    monkeypatch.setattr(experiments, "MIN_CPU_SHARE", 0.0)  # even on a busy machine
    monkeypatch.setattr(experiments, "_load", lambda: 0.0)
    monkeypatch.setattr(experiments, "SEEDS_PER_TASK", 2)
    sizes: list[int] = []
    real = experiments.WorkerPool

    def spy(workers: int):
        sizes.append(workers)
        return real(workers)

    monkeypatch.setattr(experiments, "WorkerPool", spy)
    assert run_experiment(small_config(12), tmp_path / "b", jobs=None, progress=False) == serial
    assert sizes == [2]


def test_dask_scheduler_without_workers_is_a_bounded_wait(tmp_path: Path) -> None:
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=0, processes=False, dashboard_address=None) as c:
        t0 = time.monotonic()
        with pytest.raises(ExperimentError, match="has no workers"):
            run_experiment(small_config(), tmp_path, scheduler=c.scheduler_address,
                           scheduler_timeout=0.5)  # fmt: skip
        assert time.monotonic() - t0 < 5
    assert not (tmp_path / "config.json").exists()


def test_dask_scheduler_dying_mid_run_is_one_error_store_consistent(tmp_path: Path) -> None:
    distributed = pytest.importorskip("distributed")
    cluster = distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None
    )
    cfg = make_config("table1", SCEN, [0.3, 0.5, 0.7], 100, 1)
    experiments.SEEDS_PER_TASK, old = 5, experiments.SEEDS_PER_TASK
    try:
        with pytest.raises(ExperimentError, match="Dask") as info:
            run_experiment(
                cfg, tmp_path, scheduler=cluster.scheduler_address, scheduler_timeout=1.0,
                on_trial=lambda n: cluster.close() if n == 5 else None,
            )  # fmt: skip
    finally:
        experiments.SEEDS_PER_TASK = old
        cluster.close()
    assert "\n" not in str(info.value)
    loaded = load_trials(tmp_path / "trials.jsonl", cfg)
    assert not loaded.dirty and 5 <= len(loaded.records) // 4 < 300


@pytest.mark.slow
def test_killing_the_pool_returns_the_trials_sent_but_not_read() -> None:
    cfg = small_config(40, (0.5,))
    task = (cfg.scenario, cfg.planning_config(cfg.node_times[0]), 0.5, list(cfg.seeds()))
    with WorkerPool(1) as pool:
        items = pool.run(run_trials, [task])
        first = next(items)
        time.sleep(1.0)  # the worker goes on sending into the pipe
        rest = pool.kill()
        items.close()
    keys = [first[0], *(key for key, _ in rest)]
    assert rest and len(set(keys)) == len(keys)
    for _, block in rest:  # whole trials only
        lines = block.decode().splitlines()
        assert sorted(json.loads(x)["mode"] for x in lines) == sorted(MODES)
