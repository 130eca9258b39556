"""``pacs table1`` and ``pacs sweep``: campaigns of trials, resumable, local or on Dask."""

from __future__ import annotations

import argparse
import logging
import math
import os
import sys
import time
from pathlib import Path
from typing import Any

from pacs.cli.common import UsageError, _domain, _planning_options, _set_limits
from pacs.cli.reports import _check_seed
from pacs.core.estimators import MAX_MODEL_BYTES, ModelError
from pacs.core.files import atomic_path
from pacs.core.resources import (
    read_bounded,
)
from pacs.core.stops import Stopped, stop_on_signals
from pacs.domains import (
    load_scenario,
    override,
    spec_of,
    warm_up,
)
from pacs.experiments.run import (
    ExperimentConfig,
    check_scheduler_address,
    make_config,
    parse_floats,
    run_experiment,
    summarise,
    sweep_markdown,
    table1_markdown,
    usable_cores,
    write_sweep,
    write_table1,
)

log = logging.getLogger("pacs")


def _jobs(value: int | None) -> int | None:
    """``--jobs``: ``None`` (automatic) or a worker count bounded by the machine."""
    if value is None:
        return None
    limit = 4 * usable_cores()
    if not 1 <= value <= limit:
        raise UsageError(f"--jobs must be between 1 and {limit} (4 × the usable cores)")
    return value


def _experiment(args: argparse.Namespace, kind: str, node_times: list[float] | None) -> int:
    _check_seed(args.seed)
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {args.out} exists and is not a directory")
    timeout = args.scheduler_timeout
    if not (math.isfinite(timeout) and 0 < timeout <= 86400):
        raise UsageError("--scheduler-timeout must be a positive number of seconds (at most a day)")
    _set_limits(args)
    s = load_scenario(args.scenario)
    if args.improvement is not None:
        s = override(s, improvement=args.improvement)
    if args.speed is not None:
        s = override(s, speed=args.speed)
    if args.robot_model is not None:
        s = override(s, robot=args.robot_model)
    p0s = parse_floats(args.p0, "--p0")
    model = None
    if args.model is not None:
        _domain(s, args)  # the model is read and checked here, before any trial
        model = read_bounded(Path(args.model), MAX_MODEL_BYTES, ModelError, "model ")
    modes = [m.strip() for m in args.modes.split(",") if m.strip()]
    config = make_config(
        kind, s, p0s, args.trials, args.seed, node_times, args.clock, model=model, modes=modes,
        planning=_planning_options(s, args), keep_moving=args.keep_moving,
    )  # fmt: skip
    jobs = _jobs(args.jobs)
    if args.scheduler:
        check_scheduler_address(args.scheduler)
    warm_up(s)  # before any trial: the in-process work measured to choose a pool excludes it
    with stop_on_signals():
        try:
            return _run_and_report(args, config, s, out, jobs, timeout)
        except Stopped as stop:
            print(
                f"pacs {args.command}: stopped by {stop.name}; every completed trial is kept "
                f"in {out} (the same command resumes)",
                file=sys.stderr,
            )
            return stop.exit_status


def _run_and_report(
    args: argparse.Namespace,
    config: ExperimentConfig,
    s: Any,
    out: Path,
    jobs: int | None,
    timeout: float,
) -> int:
    t0 = time.perf_counter()
    resumed: list[int] = []
    records = run_experiment(
        config, out, jobs=jobs, scheduler=args.scheduler, scheduler_timeout=timeout,
        on_start=resumed.append,
    )  # fmt: skip
    elapsed = time.perf_counter() - t0
    robot = config.robot()
    rows = summarise(records, paper=spec_of(s).paper)
    table = table1_markdown(rows) if config.kind == "table1" else sweep_markdown(rows)
    if not os.access(out, os.W_OK):
        log.warning("%s is not writable: the tables are printed, not written", out)
    else:
        _write_results(config, s, rows, out, robot)
    sys.stdout.write(table)
    n_modes = len(config.modes)
    summary = _experiment_summary(len(records) // n_modes, n_modes, sum(resumed), elapsed, out)
    print(summary + _robot_words(robot))
    return 0


def _experiment_summary(trials: int, modes: int, resumed: int, elapsed: float, out: Path) -> str:
    """The last line of ``table1``/``sweep``: how many trials ran and how many were resumed."""
    if resumed == 0:
        return f"{trials} trials x {modes} modes in {elapsed:.1f} s -> {out}"
    return (
        f"{trials} trials x {modes} modes: {resumed} resumed from {out}, "
        f"{trials - resumed} computed in {elapsed:.1f} s"
    )


def _robot_words(robot: str) -> str:
    """``ExperimentConfig.robot()`` for the reports: nothing for the paper's robot.

    ``" (robot dynamic)"``, ``" (robot dynamic, keeping moving)"`` (model §6.3).
    """
    return "" if robot == "ideal" else f" (robot {robot})"


def _write_results(
    config: ExperimentConfig, s: Any, rows: list[dict[str, Any]], out: Path, robot: str
) -> None:
    """The tables, and the figure (its title names a driving robot: ``robot``)."""
    if config.kind == "table1":
        write_table1(rows, out)
    else:
        write_sweep(rows, out)
    try:
        from pacs import plotting
    except ImportError:
        log.warning("matplotlib not installed: no figure")
        return
    figure = out / f"{config.kind}.png"
    with atomic_path(figure) as tmp:
        if config.kind == "table1":
            title = f"{config.trials} trials, clock {config.clock}{_robot_words(robot)}"
            plotting.plot_table1(rows, tmp, title, scenario=s)
        else:
            plotting.plot_sweep(rows, tmp, scenario=s, note=_robot_words(robot))


def cmd_table1(args: argparse.Namespace) -> int:
    """``pacs table1``: the paper's Table 1 on common random numbers."""
    return _experiment(args, "table1", None)


def cmd_sweep(args: argparse.Namespace) -> int:
    """``pacs sweep``: gains against planning speed and p0."""
    return _experiment(args, "sweep", parse_floats(args.node_times, "--node-times"))
