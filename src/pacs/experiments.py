"""Experiments at scale: the paper's Table 1 and sweeps, resumable and parallel (SPEC §9–10).

An experiment is a grid of planning speeds ``τ`` (``planner.node_time``) and
initial probabilities ``p0``; each cell runs trials with seeds ``s … s+n−1``
in the four modes on common random numbers. Work is split into tasks (a cell
and a block of seeds) that run in local processes or on a Dask distributed
cluster; each worker keeps one domain and one episode cache per cell.

Output directory layout::

    config.json   the experiment's arguments (a rerun must match them)
    trials.jsonl  one line per trial and mode, appended as each trial finishes
    table.csv, table.md, and a figure    written when every trial is done

Loss-free resumption: the four lines of a trial are appended with one
``write`` call on a file opened with ``O_APPEND``, so a killed run leaves whole
trials only; on restart any torn tail or incomplete trial is dropped (the file
is rewritten atomically) and only the missing trials run.
"""

from __future__ import annotations

import json
import logging
import math
import os
import sys
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from pacs.gate import GateDomain
from pacs.sim import MODES, TrialCache, reduction, run_trial
from pacs.world import Scenario, parse_scenario, scenario_to_toml

log = logging.getLogger(__name__)

#: The paper's Table 1 (100 trials each): p0 → (AWP %, PWA %, PWA maximum %).
PAPER_TABLE1: dict[float, tuple[float, float, float]] = {
    0.1: (13.46, 0.01, 1.07),
    0.3: (14.81, 0.16, 3.00),
    0.5: (16.01, 0.16, 3.29),
    0.7: (16.48, 0.20, 3.04),
    0.9: (10.87, 0.15, 2.58),
}
SEEDS_PER_TASK = 25
TRIALS_FILE = "trials.jsonl"
CONFIG_FILE = "config.json"


class ExperimentError(ValueError):
    """An experiment cannot run as asked (one-line message)."""


@dataclass(frozen=True, slots=True)
class ExperimentConfig:
    """What an experiment runs; stored as ``config.json`` in its directory.

    Attributes:
        kind: ``"table1"`` or ``"sweep"``.
        scenario: the scenario as TOML (so the directory is self-describing).
        p0s: initial probabilities.
        node_times: planning speeds ``τ`` (s/node).
        trials: trials per cell.
        seed: base seed.
        clock: ``"modelled"`` or ``"measured"``.
    """

    kind: str
    scenario: str
    p0s: tuple[float, ...]
    node_times: tuple[float, ...]
    trials: int
    seed: int
    clock: str = "modelled"

    def to_json(self) -> str:
        doc = asdict(self)
        doc["p0s"] = list(self.p0s)
        doc["node_times"] = list(self.node_times)
        return json.dumps(doc, indent=2, sort_keys=True) + "\n"

    @classmethod
    def from_json(cls, text: str) -> ExperimentConfig:
        doc = json.loads(text)
        doc["p0s"] = tuple(doc["p0s"])
        doc["node_times"] = tuple(doc["node_times"])
        return cls(**doc)

    def cells(self) -> list[tuple[float, float]]:
        return [(tau, p0) for tau in self.node_times for p0 in self.p0s]

    def seeds(self) -> range:
        return range(self.seed, self.seed + self.trials)


def make_config(
    kind: str,
    scenario: Scenario,
    p0s: Sequence[float],
    trials: int,
    seed: int,
    node_times: Sequence[float] | None = None,
    clock: str = "modelled",
) -> ExperimentConfig:
    """Validate arguments into an :class:`ExperimentConfig`."""
    if trials < 1:
        raise ExperimentError("--trials must be at least 1")
    if not p0s:
        raise ExperimentError("--p0 needs at least one value")
    for p0 in p0s:
        if not 0.0 < p0 < 1.0:
            raise ExperimentError(f"p0 must be in (0, 1), got {p0:g}")
    taus = tuple(node_times) if node_times else (scenario.planner.node_time,)
    for tau in taus:
        if not (tau >= 0.0 and math.isfinite(tau)):
            raise ExperimentError(f"node time must be non-negative, got {tau:g}")
    if clock not in ("modelled", "measured"):
        raise ExperimentError(f"unknown clock {clock!r}")
    if len(set(p0s)) != len(p0s) or len(set(taus)) != len(taus):
        raise ExperimentError("p0 and node-time values must be distinct")
    return ExperimentConfig(kind, scenario_to_toml(scenario), tuple(p0s), taus, trials, seed, clock)


# -- work done in workers ------------------------------------------------------------

_WORKER: dict[tuple[str, float, float], tuple[GateDomain, dict[str, TrialCache]]] = {}


def _cell(scenario: str, tau: float, p0: float) -> tuple[GateDomain, dict[str, TrialCache]]:
    key = (scenario, tau, p0)
    if key not in _WORKER:
        s = parse_scenario(scenario).replace(gate_width={"p0": p0}, planner={"node_time": tau})
        _WORKER[key] = (GateDomain(s), {m: TrialCache() for m in MODES})
    return _WORKER[key]


def run_task(
    scenario: str, tau: float, p0: float, seeds: Sequence[int], clock: str
) -> list[tuple[tuple[float, float, int], bytes]]:
    """Run the trials of one task; return, per seed, its four JSON lines as one block."""
    domain, caches = _cell(scenario, tau, p0)
    out = []
    for seed in seeds:
        lines = []
        for mode in MODES:
            cache = caches[mode] if clock == "modelled" else None
            t = run_trial(domain, mode, seed, clock=clock, cache=cache)
            rec = {"node_time": tau, "p0": p0, **t.summary()}
            lines.append(json.dumps(rec, sort_keys=True))
        out.append(((tau, p0, seed), ("\n".join(lines) + "\n").encode()))
    return out


# -- the store --------------------------------------------------------------------


def _group_key(rec: dict[str, Any]) -> tuple[float, float, int]:
    return (float(rec["node_time"]), float(rec["p0"]), int(rec["seed"]))


def load_trials(path: Path) -> tuple[list[dict[str, Any]], bool]:
    """Complete trials in ``path`` and whether the file needs repair.

    A torn last line, a malformed line, an incomplete trial (fewer than the four
    modes) or a duplicated trial means the file must be rewritten.
    """
    if not path.exists():
        return [], False
    raw = path.read_bytes()
    dirty = bool(raw) and not raw.endswith(b"\n")
    groups: dict[tuple[float, float, int], dict[str, dict[str, Any]]] = {}
    order: list[tuple[float, float, int]] = []
    for line in raw.split(b"\n"):
        if not line.strip():
            continue
        try:
            rec = json.loads(line)
            key = _group_key(rec)
            mode = rec["mode"]
        except (ValueError, KeyError, TypeError):
            dirty = True
            continue
        g = groups.setdefault(key, {})
        if key not in order:
            order.append(key)
        if mode in g:
            dirty = True
        g[mode] = rec
    records: list[dict[str, Any]] = []
    for key in order:
        g = groups[key]
        if set(g) != set(MODES):
            dirty = True
            continue
        records.extend(g[m] for m in MODES)
    return records, dirty


def _rewrite(path: Path, records: Iterable[dict[str, Any]]) -> None:
    tmp = path.with_suffix(".tmp")
    with open(tmp, "w", encoding="utf-8") as f:
        for rec in records:
            f.write(json.dumps(rec, sort_keys=True) + "\n")
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def prepare_dir(out: Path, config: ExperimentConfig) -> list[dict[str, Any]]:
    """Create or reopen an experiment directory; return the trials already done."""
    out.mkdir(parents=True, exist_ok=True)
    cfg_path = out / CONFIG_FILE
    if cfg_path.exists():
        try:
            old = ExperimentConfig.from_json(cfg_path.read_text("utf-8"))
        except (ValueError, KeyError, TypeError):
            raise ExperimentError(f"{cfg_path} is not an experiment configuration") from None
        if old != config:
            diff = [k for k in asdict(config) if getattr(old, k) != getattr(config, k)]
            raise ExperimentError(
                f"{out} holds an experiment with other arguments ({', '.join(diff)} differ); "
                "use another --out or the same arguments"
            )
    else:
        tmp = cfg_path.with_suffix(".tmp")
        tmp.write_text(config.to_json(), "utf-8")
        os.replace(tmp, cfg_path)
    path = out / TRIALS_FILE
    records, dirty = load_trials(path)
    wanted = {(tau, p0, s) for tau, p0 in config.cells() for s in config.seeds()}
    kept = [r for r in records if _group_key(r) in wanted]
    if dirty or len(kept) != len(records):
        log.info("repairing %s: keeping %d complete trials", path, len(kept) // len(MODES))
        _rewrite(path, kept)
    return kept


# -- running -------------------------------------------------------------------------


def _tasks(config: ExperimentConfig, done: set[tuple[float, float, int]]) -> list[tuple[Any, ...]]:
    tasks = []
    for tau, p0 in config.cells():
        todo = [s for s in config.seeds() if (tau, p0, s) not in done]
        for i in range(0, len(todo), SEEDS_PER_TASK):
            tasks.append((config.scenario, tau, p0, todo[i : i + SEEDS_PER_TASK], config.clock))
    return tasks


def _local(tasks: list[tuple[Any, ...]], jobs: int) -> Iterator[list[Any]]:
    if jobs <= 1:
        for task in tasks:
            yield run_task(*task)
        return
    import multiprocessing as mp

    with ProcessPoolExecutor(max_workers=jobs, mp_context=mp.get_context("spawn")) as pool:
        pending = {pool.submit(run_task, *task) for task in tasks}
        while pending:
            finished, pending = wait(pending, return_when=FIRST_COMPLETED)
            for fut in finished:
                yield fut.result()


def _dask(tasks: list[tuple[Any, ...]], address: str) -> Iterator[list[Any]]:
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise ExperimentError(
            "--scheduler needs Dask distributed (pip install 'pacs[distributed]')"
        ) from None
    try:
        client = Client(address, timeout="10s")
    except (OSError, TimeoutError) as exc:
        raise ExperimentError(f"cannot reach the Dask scheduler at {address}: {exc}") from None
    try:
        futures = [client.submit(run_task, *task, pure=False) for task in tasks]
        for fut in as_completed(futures):
            yield fut.result()
    finally:
        client.close()


def run_experiment(
    config: ExperimentConfig,
    out: str | Path,
    jobs: int = 1,
    scheduler: str | None = None,
    progress: bool | None = None,
    on_trial: Callable[[int], None] | None = None,
) -> list[dict[str, Any]]:
    """Run every missing trial of ``config`` into ``out``; return all records.

    Args:
        config: the experiment.
        out: its directory (created, or resumed if it holds the same experiment).
        jobs: local worker processes (ignored with ``scheduler``).
        scheduler: a Dask scheduler address such as ``tcp://host:8786``.
        progress: show a progress bar (default: when stderr is a terminal).
        on_trial: called with the number of trials written so far (for tests).
    """
    out = Path(out)
    records = prepare_dir(out, config)
    done = {_group_key(r) for r in records}
    total = len(config.cells()) * config.trials
    tasks = _tasks(config, done)
    path = out / TRIALS_FILE
    if progress is None:
        progress = sys.stderr.isatty()
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=total, initial=len(done), unit="trial", desc=config.kind)
    results = _dask(tasks, scheduler) if scheduler else _local(tasks, jobs)
    fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
    try:
        for chunk in results:
            for _, block in chunk:
                os.write(fd, block)  # one trial, four lines, one write
                records.extend(json.loads(line) for line in block.decode().splitlines())
                done_n = len(records) // len(MODES)
                if bar is not None:
                    bar.update(1)
                if on_trial is not None:
                    on_trial(done_n)
    finally:
        os.close(fd)
        if bar is not None:
            bar.close()
    return sorted(records, key=lambda r: (*_group_key(r), list(MODES).index(r["mode"])))


# -- summaries -----------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class Stat:
    """Mean, 95 % confidence half-width (t distribution) and maximum."""

    mean: float
    ci95: float
    max: float
    n: int


def stat(values: Sequence[float]) -> Stat:
    from scipy.special import stdtrit  # Student t quantile; lighter than scipy.stats

    x = np.asarray(values, dtype=float)
    n = len(x)
    if n == 0:
        return Stat(math.nan, math.nan, math.nan, 0)
    mean = float(np.mean(x))
    half = float(stdtrit(n - 1, 0.975) * np.std(x, ddof=1) / math.sqrt(n)) if n > 1 else math.nan
    return Stat(mean, half, float(np.max(x)), n)


def summarise(records: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per (node_time, p0): reductions of each mode over sequential on ``t_decide``."""
    cells: dict[tuple[float, float], dict[int, dict[str, dict[str, Any]]]] = {}
    for r in records:
        cells.setdefault((r["node_time"], r["p0"]), {}).setdefault(r["seed"], {})[r["mode"]] = r
    rows = []
    for (tau, p0), by_seed in sorted(cells.items()):
        seeds = sorted(by_seed)
        row: dict[str, Any] = {"node_time": tau, "p0": p0, "trials": len(seeds)}
        seq = [by_seed[s]["sequential"] for s in seeds]
        row["t_decide_sequential"] = stat([r["t_decide"] for r in seq]).mean
        for mode in ("awp", "pwa", "both"):
            red = [
                reduction(by_seed[s]["sequential"]["t_decide"], by_seed[s][mode]["t_decide"])
                for s in seeds
            ]
            st = stat(red)
            row[f"{mode}_mean"] = st.mean
            row[f"{mode}_ci95"] = st.ci95
            row[f"{mode}_max"] = st.max
            runs = [by_seed[s][mode] for s in seeds]
            plan = sum(r["planning_time"] for r in runs)
            hidden = sum(r["hidden_planning_time"] for r in runs)
            row[f"{mode}_hidden_share"] = hidden / plan if plan > 0 else math.nan
        row["planning_time_sequential"] = stat([r["planning_time"] for r in seq]).mean
        row["planning_share_sequential"] = stat(
            [r["planning_time"] / r["t_decide"] for r in seq]
        ).mean
        paper = PAPER_TABLE1.get(round(p0, 6))
        row["paper_awp"], row["paper_pwa"], row["paper_pwa_max"] = (
            paper if paper else (math.nan,) * 3
        )
        rows.append(row)
    return rows


def _fmt(x: float, digits: int = 2) -> str:
    return "–" if x != x else f"{x:.{digits}f}"


TABLE1_COLUMNS = [
    "p0", "trials", "awp_mean", "awp_ci95", "pwa_mean", "pwa_ci95", "pwa_max", "both_mean",
    "both_ci95", "both_max", "t_decide_sequential", "planning_time_sequential",
    "planning_share_sequential", "awp_hidden_share", "paper_awp", "paper_pwa", "paper_pwa_max",
]  # fmt: skip


def _write_csv(path: Path, rows: Sequence[dict[str, Any]], columns: Sequence[str]) -> None:
    """Rows as CSV, floats at full precision (``repr``)."""
    import csv

    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(columns)
        for r in rows:
            w.writerow([repr(r[c]) if isinstance(r[c], float) else r[c] for c in columns])


def write_table1(rows: Sequence[dict[str, Any]], out: Path) -> None:
    """``table.csv`` and ``table.md`` with the paper's columns, ours beside theirs."""
    _write_csv(out / "table.csv", rows, TABLE1_COLUMNS)
    lines = [
        "| p0 | trials | by AWP (%) | by PWA (%) | PWA max (%) | both (%) | both max (%) "
        "| sequential t_decide (s) | sequential planning (s) | planning share "
        "| paper AWP | paper PWA | paper PWA max |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['p0']:g} | {r['trials']} | {_fmt(r['awp_mean'])} ± {_fmt(r['awp_ci95'])} "
            f"| {_fmt(r['pwa_mean'])} ± {_fmt(r['pwa_ci95'])} | {_fmt(r['pwa_max'])} "
            f"| {_fmt(r['both_mean'])} ± {_fmt(r['both_ci95'])} | {_fmt(r['both_max'])} "
            f"| {_fmt(r['t_decide_sequential'])} | {r['planning_time_sequential']:.3g} "
            f"| {100 * r['planning_share_sequential']:.3g} % "
            f"| {_fmt(r['paper_awp'])} | {_fmt(r['paper_pwa'])} | {_fmt(r['paper_pwa_max'])} |"
        )
    (out / "table.md").write_text("\n".join(lines) + "\n", "utf-8")


SWEEP_COLUMNS = [
    "node_time", "p0", "trials", "awp_mean", "awp_ci95", "pwa_mean", "pwa_max", "both_mean",
    "both_ci95", "both_max", "t_decide_sequential", "planning_time_sequential",
    "planning_share_sequential", "awp_hidden_share", "pwa_hidden_share", "both_hidden_share",
]  # fmt: skip


def write_sweep(rows: Sequence[dict[str, Any]], out: Path) -> None:
    """``sweep.csv`` and ``sweep.md``: gains and hidden planning against ``τ`` and p0."""
    _write_csv(out / "sweep.csv", rows, SWEEP_COLUMNS)
    lines = [
        "| τ (s/node) | p0 | trials | sequential planning (s) | planning share "
        "| AWP (%) | PWA (%) | PWA max (%) | both (%) | hidden by both |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['node_time']:g} | {r['p0']:g} | {r['trials']} "
            f"| {_fmt(r['planning_time_sequential'], 3)} "
            f"| {_fmt(100 * r['planning_share_sequential'])} % "
            f"| {_fmt(r['awp_mean'])} ± {_fmt(r['awp_ci95'])} | {_fmt(r['pwa_mean'])} "
            f"| {_fmt(r['pwa_max'])} | {_fmt(r['both_mean'])} ± {_fmt(r['both_ci95'])} "
            f"| {_fmt(100 * r['both_hidden_share'], 1)} % |"
        )
    (out / "sweep.md").write_text("\n".join(lines) + "\n", "utf-8")


def parse_floats(text: str, what: str) -> list[float]:
    """``"0.1,0.3"`` → ``[0.1, 0.3]`` with a one-line error naming ``what``."""
    try:
        vals = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise ExperimentError(f"{what} must be a comma-separated list of numbers") from None
    if not vals:
        raise ExperimentError(f"{what} needs at least one value")
    return vals
