"""Experiments at scale: the paper's Table 1 and sweeps, resumable and parallel (model §9–10).

An experiment is a grid of planning speeds ``τ`` (``planner.node_time``) and
initial probabilities ``p0``; each cell runs trials with seeds ``s … s+n−1``
in the four modes on common random numbers (a driving robot braked after every
planning step, or kept moving: ``ExperimentConfig.keep_moving``, model §6.3).
Work is split into tasks (a cell and a block of seeds) that run in this
process, in local worker processes (:mod:`pacs.experiments.workers`) or on a
Dask distributed cluster; each worker keeps one domain and one episode cache
per cell. The results directory and its guarantees are
:mod:`pacs.experiments.store`'s.

By default (``jobs=None``) a run starts in this process and moves what remains
to a pool only when the measured work left would pay for starting the pool, so
the default is never slower than one worker.

Loss-free resumption: the lines of a trial (one per mode) are appended with one
``write`` call on a file opened with ``O_APPEND``, so a killed or interrupted
run leaves whole trials only; on restart anything else is dropped (and
reported) and only the missing trials run.
"""

from __future__ import annotations

import contextlib
import json
import logging
import math
import os
import re
import sys
import tempfile
import time
from collections.abc import Callable, Generator, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pacs.core.config import Clock, PlanningConfig
from pacs.core.modes import MODES
from pacs.core.resources import typed_line
from pacs.core.scheduler import Domain
from pacs.core.sim import TrialCache, run_trial
from pacs.domains import make_domain, parse_scenario, vary
from pacs.experiments.store import (
    CONFIG_FILE,
    TRIALS_FILE,
    ExperimentConfig,
    ExperimentError,
    Store,
    TrialKey,
    cell_digest,
    load_trials,
    make_config,
    record_key,
)
from pacs.experiments.summary import (
    PAPER_TABLE1,
    SWEEP_COLUMNS,
    TABLE1_COLUMNS,
    Stat,
    stat,
    summarise,
    sweep_markdown,
    table1_markdown,
    write_sweep,
    write_table1,
)
from pacs.experiments.workers import WorkerDied, WorkerPool

__all__ = [
    "CONFIG_FILE",
    "PAPER_TABLE1",
    "SWEEP_COLUMNS",
    "TABLE1_COLUMNS",
    "TRIALS_FILE",
    "ExperimentConfig",
    "ExperimentError",
    "Stat",
    "load_trials",
    "make_config",
    "run_experiment",
    "stat",
    "summarise",
    "sweep_markdown",
    "table1_markdown",
    "write_sweep",
    "write_table1",
]

log = logging.getLogger(__name__)

#: Seeds per task (local workers stream each trial as it finishes; Dask returns a task).
SEEDS_PER_TASK = 25
#: CPU seconds a worker process takes to start (interpreter, imports, kernels): the
#: automatic choice moves work to a pool only if that pays for it.
POOL_STARTUP = 2.5
#: Least share of a core this process must get for a pool to be worth it (below, the
#: machine is saturated and more processes would only compete).
MIN_CPU_SHARE = 0.8
#: Wall seconds of in-process work measured before the automatic choice is made.
MEASURE_WINDOW = 0.5
#: Default wait (s) to reach a Dask scheduler and for it to have a worker.
DASK_TIMEOUT = 10.0
_ADDRESS = re.compile(r"(tcp|tls|ws|wss)://(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9_.-]+):(\d{1,5})")


def usable_cores() -> int:
    """CPUs this process may run on."""
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


# -- work done in workers ------------------------------------------------------------

_WORKER: dict[
    tuple[str, PlanningConfig, float, str | None, bool],
    tuple[Domain[Any, Any, Any], dict[str, TrialCache]],
] = {}
#: Cells a process keeps (domain tables and episode caches), the most recently used.
#: Tasks come cell by cell, so two lose no reuse in order; a cell's tables can be
#: a gigabyte (``building``), and a sweep has many cells.
KEPT_CELLS = 2


#: Model text → the file this process wrote it to (a domain loads its model from a file).
_MODEL_FILES: dict[str, str] = {}
_MODEL_DIR: list[tempfile.TemporaryDirectory[str]] = []


def _model_file(model: str | None) -> str | None:
    """A file holding the learned model's JSON ``model`` (written once per process)."""
    if model is None:
        return None
    path = _MODEL_FILES.get(model)
    if path is None:
        if not _MODEL_DIR:  # removed when the process exits
            _MODEL_DIR.append(tempfile.TemporaryDirectory(prefix="pacs-model-"))
        path = os.path.join(_MODEL_DIR[0].name, f"model-{len(_MODEL_FILES)}.json")
        Path(path).write_text(model, "utf-8")
        _MODEL_FILES[model] = path
    return path


def _domain(scenario: Any, planning: PlanningConfig, model: str | None) -> Domain[Any, Any, Any]:
    """The domain of a scenario, with the experiment's learned model if it has one."""
    return make_domain(scenario, planning, model=_model_file(model))


def _cell(
    scenario: str,
    planning: PlanningConfig,
    p0: float,
    model: str | None = None,
    keep_moving: bool = False,
) -> tuple[Domain[Any, Any, Any], dict[str, TrialCache]]:
    """The domain of a cell (its swept parameter set) and one episode cache per mode.

    Its episodes are those of a robot that keeps moving or not (``keep_moving``):
    the two never share a cache.
    """
    key = (scenario, planning, p0, model, keep_moving)
    got = _WORKER.pop(key, None)
    if got is None:
        log.debug("pid %d: preparing cell node_time %g p0 %g", os.getpid(), planning.node_time, p0)
        s = vary(parse_scenario(scenario), p0)
        got = (_domain(s, planning, model), {m: TrialCache() for m in MODES})
    _WORKER[key] = got  # last = most recently used
    while len(_WORKER) > KEPT_CELLS:
        del _WORKER[next(iter(_WORKER))]
    return got


def run_trials(
    scenario: str,
    planning: PlanningConfig,
    p0: float,
    seeds: Sequence[int],
    model: str | None = None,
    modes: Sequence[str] = tuple(MODES),
    keep_moving: bool = False,
) -> Iterator[tuple[TrialKey, bytes]]:
    """Run the trials of one task, yielding per seed one JSON line per mode as one block.

    ``planning`` is the cell's (``ExperimentConfig.planning_config``: its clock and
    ``τ``); ``model`` is the learned model's JSON text (``ExperimentConfig.model``), sent with
    the task so that it reaches worker processes and Dask workers on other machines;
    ``modes`` are the experiment's (``ExperimentConfig.modes``), run in that order;
    ``keep_moving`` is ``ExperimentConfig.keep_moving`` (:func:`run_trial`'s).
    """
    tau = planning.node_time
    # which experiment its records are of
    digest = cell_digest(scenario, planning, model, keep_moving)
    if planning.clock == Clock.MODELLED:
        domain, caches = _cell(scenario, planning, p0, model, keep_moving)
        measured = None
    else:
        measured = vary(parse_scenario(scenario), p0)
    for seed in seeds:
        lines = []
        for mode in modes:
            if measured is None:
                cache: TrialCache | None = caches[mode]
            else:
                # A domain keeps the tables its planners fill on first use (the doors
                # world's per-point outcome tables, the gate world's layouts): on the
                # measured clock the run that fills them would pay for the runs after
                # it, so every measured run starts cold, with a domain of its own
                # (make_domain loads the compiled kernels before, once per process).
                domain, cache = _domain(measured, planning, model), None
            t = run_trial(domain, mode, seed, cache=cache, keep_moving=keep_moving)
            rec = {"node_time": tau, "p0": p0, **t.summary(), "experiment": digest}
            lines.append(json.dumps(rec, sort_keys=True))
        yield (tau, p0, seed), ("\n".join(lines) + "\n").encode()


def run_task(
    scenario: str,
    planning: PlanningConfig,
    p0: float,
    seeds: Sequence[int],
    model: str | None = None,
    modes: Sequence[str] = tuple(MODES),
    keep_moving: bool = False,
) -> list[tuple[TrialKey, bytes]]:
    """Run the trials of one task; return, per seed, one JSON line per mode as one block."""
    return list(run_trials(scenario, planning, p0, seeds, model, modes, keep_moving))


# -- where tasks run ---------------------------------------------------------------

#: :func:`run_trials`' arguments: scenario, planning, p0, seeds, model, modes, keep_moving.
Task = tuple[str, PlanningConfig, float, list[int], str | None, tuple[str, ...], bool]


def _tasks(config: ExperimentConfig, done: set[TrialKey], size: int) -> list[Task]:
    tasks: list[Task] = []
    for tau, p0 in config.cells():
        todo = [s for s in config.seeds() if (tau, p0, s) not in done]
        for i in range(0, len(todo), size):
            chunk = todo[i : i + size]
            planning = config.planning_config(tau)
            tasks.append(
                (config.scenario, planning, p0, chunk, config.model, config.modes,
                 config.keep_moving)
            )  # fmt: skip
    return tasks


def _cell_of(task: tuple[Any, ...]) -> tuple[float, float]:
    return (task[1].node_time, task[2])


@dataclass(frozen=True, slots=True)
class Measured:
    """The in-process work measured before choosing a pool.

    Attributes:
        wall: wall seconds spent.
        cpu: CPU seconds this process got meanwhile.
        done: trials finished.
        left: trials left.
        cores: usable cores.
        load: the machine's 1-minute load average (this run included).
    """

    wall: float
    cpu: float
    done: int
    left: int
    cores: int
    load: float


def _pays_for_a_pool(m: Measured) -> int:
    """Workers worth starting for the trials left (0: keep running in this process).

    A pool costs :data:`POOL_STARTUP` CPU seconds per worker and pays only with
    idle cores: none if this process got less than :data:`MIN_CPU_SHARE` of a
    core, or if the load average leaves no core idle; otherwise the workers the
    idle cores allow, if the measured work left outlasts their start.
    """
    if m.done == 0 or m.wall <= 0:
        return 0
    share = m.cpu / m.wall
    idle = m.cores - max(0.0, m.load - 1.0)  # cores not used by others
    workers = min(m.cores, m.left, int(idle + 0.5))
    if workers < 2 or share < MIN_CPU_SHARE:
        return 0
    remaining = m.wall / m.done * m.left
    startup = POOL_STARTUP / min(share, 1.0)
    return workers if remaining > startup * workers / (workers - 1) else 0


def _load() -> float:
    try:
        return os.getloadavg()[0]
    except OSError:  # not available on this system
        return 0.0


def _local(tasks: list[Task], jobs: int | None) -> Generator[tuple[TrialKey, bytes]]:
    """Run ``tasks`` here or in a pool; ``jobs=None`` chooses by the measured work."""
    tasks = list(tasks)
    if jobs is None:
        cores, t0, c0, done = usable_cores(), time.perf_counter(), time.process_time(), 0
        left = sum(len(t[3]) for t in tasks)
        while tasks:
            task = tasks.pop(0)
            for trial in run_trials(*task):
                yield trial
                done, left = done + 1, left - 1
            wall = time.perf_counter() - t0
            if wall < MEASURE_WINDOW or cores < 2:
                continue
            m = Measured(wall, time.process_time() - c0, done, left, cores, _load())
            if jobs := _pays_for_a_pool(m):
                log.info("%d trials left at %.3g s each: %d workers", left, wall / done, jobs)
                break
        if not tasks:
            return
    if jobs is None or jobs <= 1 or len(tasks) <= 1:
        for task in tasks:
            yield from run_trials(*task)
        return
    with WorkerPool(min(jobs, len(tasks))) as pool:
        try:
            yield from pool.run(run_trials, tasks, key=_cell_of)
        except GeneratorExit:
            raise  # the consumer stopped: it takes nothing more
        except WorkerDied as exc:
            yield from pool.kill()
            raise ExperimentError(f"{exc}; the trials done are kept, rerun to resume") from None
        except BaseException as exc:  # a signal (Stopped) or an error: keep what was sent
            yield from pool.kill()
            raise exc


def check_scheduler_address(address: str) -> None:
    """Refuse an address that is not ``tcp://host:port`` or ``tls://host:port``."""
    if address.startswith(("http://", "https://")):
        shown = address if address.isprintable() else repr(address)
        raise ExperimentError(
            f"--scheduler {shown} is a web address (the dashboard?); "
            "give the scheduler's, e.g. tcp://host:8786"
        )
    if address.startswith("inproc://"):  # a cluster inside this process
        return
    m = _ADDRESS.fullmatch(address)
    if m is None or not 0 < int(m.group(3)) < 65536:
        raise ExperimentError(
            f"--scheduler must look like tcp://host:8786 (scheme, host and port), got {address!r}"
        )


def _dask(tasks: list[Task], address: str, timeout: float) -> Generator[tuple[TrialKey, bytes]]:
    check_scheduler_address(address)
    try:
        from distributed import Client
        from distributed import wait as dask_wait
    except ImportError:
        raise ExperimentError(
            "--scheduler needs Dask distributed (pip install distributed, or install the "
            "checkout with its distributed extra: pip install -e '.[distributed]')"
        ) from None
    with _quiet_dask():
        yield from _dask_run(Client, dask_wait, tasks, address, timeout)


@contextlib.contextmanager
def _quiet_dask() -> Iterator[None]:
    """Silence Dask's own loggers (a lost scheduler logs tracebacks); we say it in one line."""
    names = [n for n in logging.root.manager.loggerDict if n.split(".")[0] == "distributed"]
    loggers = [logging.getLogger(n) for n in ["distributed", *names]]
    levels = [lg.level for lg in loggers]
    for lg in loggers:
        lg.setLevel(logging.CRITICAL + 1)
    try:
        yield
    finally:
        for lg, level in zip(loggers, levels, strict=True):
            lg.setLevel(level)


def _dask_run(
    Client: Any, dask_wait: Any, tasks: list[Task], address: str, timeout: float
) -> Generator[tuple[TrialKey, bytes]]:
    try:
        client = Client(address, timeout=timeout)
    except Exception as exc:  # Dask raises many kinds; all mean "unreachable"
        raise ExperimentError(
            f"cannot reach the Dask scheduler at {address} within {timeout:g} s ({typed_line(exc)})"
        ) from None
    try:
        try:
            client.wait_for_workers(1, timeout=timeout)
        except Exception:  # a timeout (or the scheduler gone)
            raise ExperimentError(
                f"the Dask scheduler at {address} has no workers (waited {timeout:g} s)"
            ) from None
        _forward_logs(client)
        pending = {client.submit(run_task, *task, pure=False) for task in tasks}
        while pending:
            try:
                done, pending = dask_wait(pending, timeout=timeout, return_when="FIRST_COMPLETED")
                chunks = [fut.result() for fut in done]
            except TimeoutError:
                if client.status == "running" and client.scheduler_info().get("workers"):
                    continue
                raise ExperimentError(
                    f"the Dask scheduler at {address} lost its workers (none for {timeout:g} s)"
                ) from None
            except Exception as exc:  # the scheduler died, a task failed
                raise ExperimentError(
                    f"the Dask run at {address} failed ({typed_line(exc)}); the completed trials "
                    "are kept, the same command resumes"
                ) from None
            for chunk in chunks:
                yield from chunk
    finally:
        with contextlib.suppress(Exception):
            client.close(timeout=min(timeout, 0.5))


def _set_log_level(name: str, level: int) -> None:
    """Set logger ``name``'s level (run on each Dask worker)."""
    logging.getLogger(name).setLevel(level)


def _forward_logs(client: Any) -> None:
    """Show the workers' ``pacs`` records here, at this process's level (``-v``: debug).

    The level is set on the workers present now (one that joins later keeps its
    own, warnings by default); their records are handled by this process's
    ``pacs`` logger, as a local pool's are.
    """
    level = logging.getLogger("pacs").getEffectiveLevel()
    client.run(_set_log_level, "pacs", level)
    client.forward_logging("pacs", level)


def run_experiment(
    config: ExperimentConfig,
    out: str | Path,
    jobs: int | None = 1,
    scheduler: str | None = None,
    progress: bool | None = None,
    on_trial: Callable[[int], None] | None = None,
    scheduler_timeout: float = DASK_TIMEOUT,
    on_start: Callable[[int], None] | None = None,
) -> list[dict[str, Any]]:
    """Run every missing trial of ``config`` into ``out``; return all records.

    The directory is locked for the run. If it is not writable but holds every
    trial, the records are returned without writing.

    Args:
        config: the experiment.
        out: its directory (created, or resumed if it holds the same experiment).
        jobs: local worker processes (ignored with ``scheduler``); ``None`` runs in
            this process until the measured work left pays for a pool of up to all
            cores.
        scheduler: a Dask scheduler address such as ``tcp://host:8786``.
        progress: show a progress bar (default: when stderr is a terminal).
        on_trial: called with the number of trials written so far (for tests).
        scheduler_timeout: seconds to wait to reach the scheduler and for a worker.
        on_start: called once the directory is open, with the number of trials it
            already holds (resumed, not run again).
    """
    if jobs is not None and jobs < 1:
        raise ExperimentError("--jobs must be at least 1")
    if not (math.isfinite(scheduler_timeout) and scheduler_timeout > 0):
        raise ExperimentError("the scheduler timeout must be a positive number of seconds")
    with Store(Path(out), config) as store:
        if on_start is not None:
            on_start(len(store.records) // len(config.modes))
        if not store.complete:
            _run(store, jobs, scheduler, progress, on_trial, scheduler_timeout)
        elif not store.read_only:
            store.start()  # nothing to run: repair the file, restore a missing config
        records = store.records
    order = list(config.modes)
    return sorted(records, key=lambda r: (*record_key(r), order.index(r["mode"])))


def _run(
    store: Store,
    jobs: int | None,
    scheduler: str | None,
    progress: bool | None,
    on_trial: Callable[[int], None] | None,
    timeout: float,
) -> None:
    config = store.config
    if store.read_only:
        store.start()  # refuses with the reason
    if scheduler:
        results = _dask(_tasks(config, store.done, SEEDS_PER_TASK), scheduler, timeout)
    else:
        results = _local(_tasks(config, store.done, SEEDS_PER_TASK), jobs)
    bar = None
    with contextlib.closing(results):
        first = next(results, None)  # the backend is up (or the work is done)
        store.start()
        if progress if progress is not None else sys.stderr.isatty():
            from tqdm import tqdm

            done = len(store.records) // len(config.modes)
            bar = tqdm(total=config.total, initial=done, unit="trial", desc=config.kind)
        try:
            if first is None:
                return
            for _, block in _chain(first, results):
                store.append(block)
                if bar is not None:
                    bar.update(1)
                if on_trial is not None:
                    on_trial(len(store.records) // len(config.modes))
        finally:
            if bar is not None:
                bar.close()


def _chain(
    first: tuple[TrialKey, bytes], rest: Iterator[tuple[TrialKey, bytes]]
) -> Iterator[tuple[TrialKey, bytes]]:
    yield first
    yield from rest


def parse_floats(text: str, what: str) -> list[float]:
    """``"0.1,0.3"`` → ``[0.1, 0.3]`` with a one-line error naming ``what``."""
    try:
        vals = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise ExperimentError(f"{what} must be a comma-separated list of numbers") from None
    if not vals:
        raise ExperimentError(f"{what} needs at least one value")
    return vals
