"""The ``pacs`` command line (thin shell over the library).

Every user error — bad option, malformed scenario, impossible geometry — ends
with one line on standard error and exit status 2. A closed standard output
(``pacs table1 | head -1``) ends quietly with exit status 141 (128 + SIGPIPE,
as a Unix filter killed by SIGPIPE), every file already written. ``pacs live``
stopped by SIGINT, SIGTERM or SIGHUP stops the robot, writes the trace and
exits 130, 143 or 129 (128 + the signal's number).
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any, NoReturn

from pacs.core.clocks import CLOCKS
from pacs.core.estimators import ESTIMATORS, ModelError
from pacs.core.live import run_live
from pacs.core.resources import ScenarioError, parse_bytes, set_memory_limit
from pacs.core.scheduler import ActionKind
from pacs.core.sim import MODES, run_trial
from pacs.core.trace import Trial, reduction
from pacs.domains import (
    builtin_scenarios,
    builtin_text,
    learn,
    load_scenario,
    make_domain,
    n_points,
    override,
    warm_up,
)
from pacs.doors.scenario import DoorsScenario
from pacs.experiments.run import (
    DASK_TIMEOUT,
    ExperimentConfig,
    ExperimentError,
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
from pacs.experiments.store import atomic_path
from pacs.experiments.workers import Stopped, stop_on_signals
from pacs.gate.scenario import Scenario

log = logging.getLogger("pacs")


class UsageError(Exception):
    """A command-line problem reported as one line with exit status 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        raise UsageError(f"{self.prog}: {message}")


#: Bounds of the numeric options of ``plan``, ``run`` and ``learn``.
MAX_ITERATIONS = 100_000
MAX_CASES = 1_000_000
MAX_SEED = 2**63 - 1
MAX_WIDTH = 1e6  # cm, as [robot] width


def _memory_limit_arg(text: str) -> int:
    try:
        return parse_bytes(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _dumps(doc: Any) -> str:
    """``doc`` as strict JSON (no NaN or Infinity, which JSON does not have)."""
    try:
        return json.dumps(doc, allow_nan=False)
    except ValueError:
        raise UsageError("the result has a value that is not finite: no valid JSON") from None


class _HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """Keeps the examples' line breaks and shows every option's default."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        text = action.help or ""
        if "default" in text or action.default is argparse.SUPPRESS or not action.option_strings:
            return text
        if action.nargs == 0:  # a flag
            return f"{text} (default: off)"
        if action.default is None:
            return f"{text} (default: none)"
        return f"{text} (default: %(default)s)"


#: Per subcommand: a short description and an example (shown by ``pacs CMD --help``).
_ABOUT: dict[str, tuple[str, str]] = {
    "plan": (
        "Run the planner at the start: the initial FSS computation, then K refinement "
        "iterations, one row per step (costs in s).",
        "pacs plan --p0 0.7 --iterations 5",
    ),
    "run": (
        "Simulate one trial (times on the modelled or measured planning clock, in s).",
        "pacs run --mode both --seed 3 --trace t.jsonl --plot run.png",
    ),
    "table1": (
        "Reproduce the paper's Table 1 on common random numbers (resumable, parallel).",
        "pacs table1 --trials 20 --out out/quick",
    ),
    "sweep": (
        "Sweep the planning time per node (s) and p0: where parallel scheduling pays.",
        "pacs sweep --trials 10 --node-times 1e-4,1e-2 --p0 0.3,0.7",
    ),
    "live": (
        "Run the scheduler live: the planner in a worker thread, a simulated robot moving in "
        "real time. Ctrl-C, SIGTERM or SIGHUP stop the robot, write the trace and exit "
        "130, 143 or 129.",
        "pacs live --time-scale 20 --trace live.jsonl",
    ),
    "scenario": ("Print or list the built-in scenarios.", "pacs scenario list"),
    "learn": (
        "Fit the learned improvement estimator from simulated planning cases.",
        "pacs learn --cases 2000 --out my-model.json",
    ),
    "show": (
        "Print a built-in scenario as TOML, a starting point for your own.",
        "pacs scenario show miura-shirai > my.toml",
    ),
    "list": ("List the built-in scenario names.", "pacs scenario list"),
}


def _package_version() -> str:
    try:
        return version("pacs")
    except PackageNotFoundError:  # running from a source tree that is not installed
        return "unknown"


def _finish_parsers(parser: argparse.ArgumentParser) -> None:
    """Help format, description, example and ``-v`` on ``parser`` and every subcommand.

    ``-v`` is accepted before and after the subcommand (``pacs -v run``, ``pacs run -v``).
    """
    parser.formatter_class = _HelpFormatter
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                description, example = _ABOUT[name]
                sub.description = description
                sub.epilog = f"example:\n  {example}"
                sub.add_argument(
                    "-v", "--verbose", action="store_true", default=argparse.SUPPRESS,
                    help="log the planner's and scheduler's decisions to stderr",
                )  # fmt: skip
                _finish_parsers(sub)


def _scenario(args: argparse.Namespace) -> Scenario:
    """The scenario of ``--scenario`` with the option overrides, validated (memory included)."""
    if getattr(args, "memory_limit", None) is not None:
        set_memory_limit(args.memory_limit)
    s = override(
        load_scenario(args.scenario),
        p0=getattr(args, "p0", None),
        improvement=getattr(args, "improvement", None),
        node_time=getattr(args, "node_time", None),
        share_searches=getattr(args, "share_searches", False),
        speed=getattr(args, "speed", None),
    )
    workers = getattr(args, "planner_workers", None)
    if workers is not None:
        if not isinstance(s, DoorsScenario):
            raise UsageError("pacs: --planner-workers is for doors scenarios")
        s = s.with_workers(workers)
    return s


def _fmt_point(p: tuple[float, float] | None) -> str:
    return "detour" if p is None else f"({p[0]:g}, {p[1]:g})"


def cmd_plan(args: argparse.Namespace) -> int:
    """``pacs plan``: initial FSS computation and K iterations at the start."""
    if not 0 <= args.iterations <= MAX_ITERATIONS:
        raise UsageError(
            f"pacs plan: --iterations must be non-negative and at most {MAX_ITERATIONS}"
        )
    s = _scenario(args)
    domain: Any = make_domain(s, model=args.model)
    est = domain.estimator
    x = domain.start()
    planner: Any = domain.planner(x, domain.initial_state())
    steps: list[dict[str, Any]] = []

    def record(iteration: int, nodes: int, seconds: float) -> None:
        t0 = time.perf_counter()
        nxt = planner.next_nodes()
        seconds += time.perf_counter() - t0
        action = domain.action(planner, x)
        steps.append(
            {
                "iteration": iteration,
                "best_subgoal": (
                    action.route if action.kind is ActionKind.COMMIT else list(action.target)
                ),
                "best_cost": planner.best_cost(x),
                "candidates": len(planner.fss()),
                "open_nodes": planner.open_nodes(),
                "nodes": nodes,
                "next_nodes": nxt,
                "seconds": seconds,
            }
        )

    t0 = time.perf_counter()
    nodes = planner.generate()
    planner.prune(x)
    record(0, nodes, time.perf_counter() - t0)
    for k in range(1, args.iterations + 1):
        if not planner.has_open():
            break
        t0 = time.perf_counter()
        nodes = planner.iterate()
        planner.prune(x)
        record(k, nodes, time.perf_counter() - t0)
    if args.json:
        doc = {"scenario": s.name, "p0": _p0(s), "improvement": est.name, "steps": steps}
        print(_dumps(doc))
        return 0
    print(
        f"scenario {s.name}  p0 {_fmt_p0(s)}  improvement {est.name}  "
        f"{n_points(domain, s)} observation points"
    )
    header = (
        f"{'iter':>4}  {'best subgoal':>16}  {'best cost s':>11}  {'cands':>5}  "
        f"{'open':>6}  {'nodes':>9}  {'next':>9}  {'seconds':>8}"
    )
    print(header)
    for st in steps:
        sub = st["best_subgoal"]
        print(
            f"{st['iteration']:>4}  {sub if isinstance(sub, str) else _fmt_point(tuple(sub)):>16}  "
            f"{st['best_cost']:>11.4f}  {st['candidates']:>5}  {st['open_nodes']:>6}  "
            f"{st['nodes']:>9}  {st['next_nodes']:>9}  {st['seconds']:>8.4f}"
        )
    total = sum(st["nodes"] for st in steps)
    secs = sum(st["seconds"] for st in steps)
    rate = total / secs / 1e6 if secs > 0 else float("inf")
    print(f"total {total} nodes in {secs:.3f} s ({rate:.2f} M nodes/s)")
    print(
        "(a step's seconds include its query for the next iteration's size: the gate world "
        "searches that iteration ahead, the doors world counts it without searching)"
    )
    return 0


#: Directories of devices and kernel files: no output is written there (as root, a
#: ``--plot /dev/full.png`` would create a file in ``/dev``); ``/dev/shm`` is ordinary.
_SYSTEM_DIRS = (Path("/dev"), Path("/proc"), Path("/sys"))


def _check_outputs(*paths: str | None) -> None:
    """Refuse unwritable output paths before computing anything.

    An output is a regular file (written whole through a temporary file renamed
    onto it): an existing path that is not one (``/dev/full``, a FIFO) is refused,
    and so is a file in a device or kernel directory.
    """
    for p in paths:
        if p is None:
            continue
        path = Path(p)
        parent = path.resolve().parent
        if path.is_dir():
            raise UsageError(f"cannot write {p}: it is a directory")
        if path.exists() and not path.is_file():
            raise UsageError(f"cannot write {p}: not a regular file")
        shm = Path("/dev/shm")
        if any(parent == d or d in parent.parents for d in _SYSTEM_DIRS) and not (
            parent == shm or shm in parent.parents
        ):
            raise UsageError(f"cannot write {p}: {parent} is a device or system directory")
        if not parent.is_dir():
            raise UsageError(f"cannot write {p}: no directory {parent}")
        if not os.access(parent, os.W_OK):
            raise UsageError(f"cannot write {p}: {parent} is not writable")


def _check_trial_args(args: argparse.Namespace) -> None:
    """Seed, fixed width and output paths of ``run`` / ``live``, before computing."""
    if args.width is not None and not (math.isfinite(args.width) and 0 < args.width <= MAX_WIDTH):
        raise UsageError(
            f"pacs {args.command}: --width must be a positive number of cm (at most {MAX_WIDTH:g})"
        )
    _check_seed(args.seed)
    _check_outputs(args.trace, args.plot, args.timing, args.animate)


def _check_seed(seed: int) -> None:
    if seed < 0:
        raise UsageError(f"--seed must be non-negative, got {seed}")
    if seed > MAX_SEED:
        raise UsageError(f"--seed must be at most {MAX_SEED}")


def _plotting_module(args: argparse.Namespace) -> Any:
    """The plotting module if a figure was asked for; formats checked before computing."""
    if not (args.plot or args.timing):
        return None
    try:
        # Optional extra: imported only when a figure is asked for.
        from pacs import plotting
    except ImportError:
        raise UsageError("--plot/--timing need matplotlib (pip install 'pacs[plotting]')") from None
    for option, path in (("--plot", args.plot), ("--timing", args.timing)):
        if path:
            try:
                plotting.check_image_path(path)
            except ValueError as exc:
                raise UsageError(f"pacs {args.command}: {option} {exc}") from None
    return plotting


#: Default and bounds of ``--fps`` (as :mod:`pacs.animation`'s, which needs matplotlib).
DEFAULT_FPS, MAX_FPS = 10, 30


def _animation_module(args: argparse.Namespace) -> Any:
    """The animation module if ``--animate`` was given; path and ``--fps`` checked first."""
    if not 1 <= args.fps <= MAX_FPS:
        raise UsageError(f"pacs {args.command}: --fps must be an integer in [1, {MAX_FPS}]")
    if not args.animate:
        return None
    try:
        # Optional extra: imported only when an animation is asked for.
        from pacs import animation
    except ImportError:
        raise UsageError("--animate needs matplotlib (pip install 'pacs[plotting]')") from None
    try:
        animation.check_animation_path(args.animate)
    except ValueError as exc:
        raise UsageError(f"pacs {args.command}: --animate {exc}") from None
    return animation


def _write_outputs(
    args: argparse.Namespace, s: Scenario, trial: Trial, plotting: Any, animation: Any = None
) -> None:
    clock = getattr(args, "clock", "measured")  # live runs plan on the measured clock
    if args.trace:  # each output whole or not at all (a temporary file renamed onto it)
        with atomic_path(Path(args.trace)) as tmp:
            trial.write_trace(tmp)
    if plotting is not None:
        if args.plot:
            with atomic_path(Path(args.plot)) as tmp:
                plotting.plot_run(s, trial, tmp, clock)
        if args.timing:
            with atomic_path(Path(args.timing)) as tmp:
                plotting.plot_timing(trial, tmp, scenario=s, clock=clock)
    if animation is not None:
        try:
            animation.animate_run(
                trial, args.animate, s, fps=args.fps, clock=clock,
                time_scale=getattr(args, "time_scale", None),
            )  # fmt: skip
        except ValueError as exc:
            raise UsageError(f"pacs {args.command}: --animate {exc}") from None


def _p0(s: Any) -> float | list[float]:
    """The scenario's ``p0``: the gate's, or one per door."""
    if isinstance(s, DoorsScenario):
        return [d.p0 for d in s.doors]
    return float(s.gate_width.p0)


def _fmt_p0(s: Any) -> str:
    p0 = _p0(s)
    return ",".join(f"{p:g}" for p in p0) if isinstance(p0, list) else f"{p0:g}"


def _fmt_truth(truth: dict[str, Any]) -> str:
    """The truth fields of a trial (cm): ``width 61.500 cm`` or ``widths 55.000, 70.000 cm``."""
    parts = []
    for key, v in truth.items():
        vals = v if isinstance(v, list) else [v]
        parts.append(f"{key} {', '.join(f'{x:.3f}' for x in vals)} cm")
    return "  ".join(parts)


def _print_trial(t: Trial) -> None:
    print(
        f"mode {t.mode}  seed {t.seed}  {_fmt_truth(t.truth)}  route {t.route}\n"
        f"  decided at {t.t_decide:.3f} s, arrived at {t.t_arrive:.3f} s\n"
        f"  planning {t.planning_time:.3f} s ({t.nodes} nodes): hidden "
        f"{t.hidden_planning_time:.3f} s, stopped {t.stopped_planning_time:.3f} s\n"
        f"  observations at {', '.join(_fmt_point((o[0], o[1])) for o in t.observations) or '-'}\n"
        f"  AWP cases {t.cases}  PWA {t.pwa}"
    )


def cmd_run(args: argparse.Namespace) -> int:
    """``pacs run``: one simulated trial (or all four modes with ``--compare``)."""
    _check_trial_args(args)
    plotting = _plotting_module(args)
    animation = _animation_module(args)
    s = _scenario(args)
    domain = make_domain(s, model=args.model)
    modes = list(MODES) if args.compare else [args.mode]
    tau = getattr(args, "node_time", None)
    trials: list[Trial] = []
    for m in modes:
        if args.clock != "modelled" and trials:  # measured runs each start cold (tables)
            domain = make_domain(s, model=args.model)
        trials.append(run_trial(domain, m, args.seed, args.width, args.clock, node_time=tau))
    main_trial = trials[-1] if not args.compare else trials[modes.index("both")]
    try:
        return _report_run(args, s, trials)
    finally:
        _write_outputs(args, s, main_trial, plotting, animation)


def _report_run(args: argparse.Namespace, s: Scenario, trials: list[Trial]) -> int:
    main_trial = trials[-1]
    if args.compare:
        seq = trials[0]
        rows = []
        for t in trials:
            row = t.summary()
            row["reduction_decide"] = reduction(seq.t_decide, t.t_decide)
            row["reduction_arrive"] = reduction(seq.t_arrive, t.t_arrive)
            rows.append(row)
        if args.json:
            print(_dumps({"scenario": s.name, "p0": _p0(s), "trials": rows}))
            return 0
        print(
            f"scenario {s.name}  p0 {_fmt_p0(s)}  seed {args.seed}  "
            f"{_fmt_truth(seq.truth)}  clock {args.clock}"
        )
        print(
            f"{'mode':<11} {'route':<7} {'t_decide s':>10} {'reduction':>9} {'t_arrive s':>10} "
            f"{'planning s':>10} {'hidden s':>8} {'stopped s':>9} {'nodes':>7} {'obs':>3}  cases"
        )
        for r in rows:
            c = r["cases"]
            print(
                f"{r['mode']:<11} {r['route']:<7} {r['t_decide']:>10.3f} "
                f"{r['reduction_decide']:>8.2f}% {r['t_arrive']:>10.3f} "
                f"{r['planning_time']:>10.3f} {r['hidden_planning_time']:>8.3f} "
                f"{r['stopped_planning_time']:>9.3f} {r['nodes']:>7} {len(r['observations']):>3}  "
                f"1:{c['1']} 2a:{c['2a']} 2b:{c['2b']} stop:{c['stop']}"
            )
        return 0
    if args.json:
        print(_dumps(main_trial.summary()))
    else:
        _print_trial(main_trial)
    return 0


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
    s = load_scenario(args.scenario)
    if args.improvement is not None:
        s = override(s, improvement=args.improvement)
    if args.speed is not None:
        s = override(s, speed=args.speed)
    p0s = parse_floats(args.p0, "--p0")
    config = make_config(kind, s, p0s, args.trials, args.seed, node_times, args.clock)
    jobs = _jobs(args.jobs)
    if args.scheduler:
        check_scheduler_address(args.scheduler)
    warm_up(s)  # before any trial: the in-process work measured to choose a pool excludes it
    with stop_on_signals():
        try:
            return _run_and_report(args, config, s, out, jobs, timeout)
        except Stopped as stop:
            print(
                f"pacs: stopped by {stop.name}; every completed trial is kept in {out} "
                "(the same command resumes)",
                file=sys.stderr,
            )
            return stop.exit_status


def _run_and_report(
    args: argparse.Namespace,
    config: ExperimentConfig,
    s: Scenario,
    out: Path,
    jobs: int | None,
    timeout: float,
) -> int:
    t0 = time.perf_counter()
    records = run_experiment(
        config, out, jobs=jobs, scheduler=args.scheduler, scheduler_timeout=timeout
    )
    elapsed = time.perf_counter() - t0
    rows = summarise(records, paper=not isinstance(s, DoorsScenario))  # the paper's: the gate
    table = table1_markdown(rows) if config.kind == "table1" else sweep_markdown(rows)
    if not os.access(out, os.W_OK):
        log.warning("%s is not writable: the tables are printed, not written", out)
    else:
        _write_results(config, s, rows, out)
    sys.stdout.write(table)
    print(f"{len(records) // 4} trials x 4 modes in {elapsed:.1f} s -> {out}")
    return 0


def _write_results(
    config: ExperimentConfig, s: Scenario, rows: list[dict[str, Any]], out: Path
) -> None:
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
            title = f"{config.trials} trials, clock {config.clock}"
            plotting.plot_table1(rows, tmp, title, scenario=s)
        else:
            plotting.plot_sweep(rows, tmp, scenario=s)


def cmd_table1(args: argparse.Namespace) -> int:
    """``pacs table1``: the paper's Table 1 on common random numbers."""
    return _experiment(args, "table1", None)


def cmd_sweep(args: argparse.Namespace) -> int:
    """``pacs sweep``: gains against planning speed and p0."""
    return _experiment(args, "sweep", parse_floats(args.node_times, "--node-times"))


def cmd_live(args: argparse.Namespace) -> int:
    """``pacs live``: the scheduler driving a simulated robot in real time."""
    if not (math.isfinite(args.time_scale) and args.time_scale > 0):
        raise UsageError("pacs live: --time-scale must be positive")
    _check_trial_args(args)
    plotting = _plotting_module(args)
    animation = _animation_module(args)
    cancel = threading.Event()
    with _stop_signals(cancel) as received:
        s = _scenario(args)
        trial = run_live(make_domain(s), args.mode, args.seed, args.time_scale, args.width, cancel)
    stop = next((e for e in reversed(trial.events) if e["event"] == "cancel"), None)
    if stop is not None:
        # An unfinished run has no complete picture; the trace is kept.
        plotting = animation = None
        if received:
            stop["signal"] = signal.Signals(received[0]).name
    _write_outputs(args, s, trial, plotting, animation)
    reason = stop.get("reason") if stop is not None and not received else None
    if args.json:
        print(_dumps(_unset_as_null(trial.summary())))  # a cancelled run decided nothing
    elif stop is not None:
        by = f" by {signal.Signals(received[0]).name}" if received else ""
        print(
            f"pacs live: {f'stopped ({reason})' if reason else f'cancelled{by}'} at "
            f"{stop['t']:.3f} s; robot stopped",
            file=sys.stderr,
        )
    else:
        _print_trial(trial)
        if trial.fallback:
            print(f"  planner failed, fell back to the tentative plan: {trial.fallback}")
    if not trial.cancelled:
        return 0
    if reason:  # stopped by the run itself (memory exhausted outside the planner)
        return 1
    return 128 + (received[0] if received else signal.SIGINT)


def _unset_as_null(doc: Any) -> Any:
    """``doc`` with its non-finite numbers (times never reached: NaN) as ``None``."""
    if isinstance(doc, float) and not math.isfinite(doc):
        return None
    if isinstance(doc, dict):
        return {k: _unset_as_null(v) for k, v in doc.items()}
    if isinstance(doc, list):
        return [_unset_as_null(v) for v in doc]
    return doc


#: Signals that stop ``pacs live`` cleanly (Ctrl-C, ``docker stop``/``timeout``, a closed
#: terminal); the exit status is 128 + the signal's number.
STOP_SIGNALS = tuple(
    getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, name)
)


@contextmanager
def _stop_signals(cancel: threading.Event) -> Iterator[list[int]]:
    """While inside, :data:`STOP_SIGNALS` set ``cancel``; yields the signals received."""
    received: list[int] = []

    def handler(signum: int, frame: object) -> None:
        received.append(signum)
        cancel.set()

    previous = {sig: signal.signal(sig, handler) for sig in STOP_SIGNALS}
    try:
        yield received
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)


def cmd_scenario_show(args: argparse.Namespace) -> int:
    """``pacs scenario show NAME``: a built-in scenario as TOML."""
    sys.stdout.write(builtin_text(args.name))
    return 0


def cmd_scenario_list(args: argparse.Namespace) -> int:
    """``pacs scenario list``: the built-in scenario names."""
    for name in builtin_scenarios():
        print(name)
    return 0


def cmd_learn(args: argparse.Namespace) -> int:
    """``pacs learn``: fit the learned improvement model from simulated cases."""
    if not 100 <= args.cases <= MAX_CASES:
        raise UsageError(f"pacs learn: --cases must be in [100, {MAX_CASES}]")
    _check_seed(args.seed)
    _check_outputs(args.out)
    s = _scenario(args)
    t0 = time.perf_counter()
    model = learn(s, args.cases, args.seed)
    out = Path(args.out)
    with atomic_path(out) as tmp:
        tmp.write_text(model.to_json(), "utf-8")
    tr = model.meta["training"]
    ho = model.meta["held_out"]
    print(
        f"learned from {tr['train_cases']} cases ({tr['situations']} situations), "
        f"held out {tr['held_out_cases']} in {time.perf_counter() - t0:.1f} s -> {out}"
    )
    if not tr["held_out_cases"]:
        print("no held-out cases (too few situations to hold any out): errors n/a")
        return 0
    print(f"held-out mean rho {ho['mean_rho']:.4f}")
    for name in (k for k in ho if k != "mean_rho"):
        print(f"  {name:<14} MAE {ho[name]['mae']:.4f}  RMSE {ho[name]['rmse']:.4f}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="pacs",
        description=__doc__.splitlines()[0] if __doc__ else None,
        epilog="example:\n  pacs run --compare\n\n'pacs COMMAND --help' describes each command.",
    )
    parser.add_argument(
        "-v", "--verbose", action="store_true", help="log the planner's and scheduler's decisions"
    )
    parser.add_argument("--version", action="version", version=f"pacs {_package_version()}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    def scenario_opts(p: argparse.ArgumentParser) -> None:
        p.add_argument("--scenario", default="miura-shirai", help="built-in name or TOML file path")
        p.add_argument(
            "--p0",
            type=float,
            help="override gate_width.p0 (doors: every door's p0; default: the scenario's)",
        )
        p.add_argument(
            "--planner-workers",
            type=int,
            metavar="N",
            help="doors: threads sharing each planning step's searches; changes nothing but "
            "speed (default: the scenario's planner.workers, 1)",
        )
        memory_opt(p)

    def memory_opt(p: argparse.ArgumentParser) -> None:
        p.add_argument(
            "--memory-limit",
            type=_memory_limit_arg,
            metavar="SIZE",
            help="bound on the planner's tables, e.g. 8GiB (default 4GiB, or $PACS_MEMORY_LIMIT)",
        )

    p = sub.add_parser("plan", help="run the planner at the start and print each step")
    scenario_opts(p)
    p.add_argument("--iterations", type=int, default=3, help="iterations after step 0")
    p.add_argument(
        "--improvement",
        choices=sorted(ESTIMATORS),
        help="improvement estimator (default: the scenario's)",
    )
    p.add_argument("--model", help="learned-model JSON (default: the shipped model)")
    p.add_argument(
        "--share-searches", action="store_true", help="reuse equal one-step searches (model §5)"
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_plan)

    def trial_opts(p: argparse.ArgumentParser) -> None:
        scenario_opts(p)
        p.add_argument("--mode", choices=list(MODES), default="both", help="scheduling mode")
        p.add_argument("--seed", type=int, default=1, help="trial seed")
        p.add_argument(
            "--width",
            type=float,
            help="fix the true gate width (cm; doors: every door's; default: drawn from the prior)",
        )
        p.add_argument(
            "--improvement",
            choices=sorted(ESTIMATORS),
            help="improvement estimator (default: the scenario's)",
        )
        p.add_argument(
            "--speed", type=float, help="override robot.max_speed (cm/s; default: the scenario's)"
        )

    def output_opts(p: argparse.ArgumentParser) -> None:
        p.add_argument("--json", action="store_true", help="print one JSON object")
        p.add_argument("--trace", help="write the event trace as JSON lines")
        p.add_argument(
            "--plot", help="draw the run (map, FSS, trajectory) to this image (.png, .pdf, .svg…)"
        )
        p.add_argument("--timing", help="draw the timing chart to this image (.png, .pdf, .svg…)")
        p.add_argument(
            "--animate",
            metavar="FILE",
            help="animate the run from its trace to this file (.gif; .mp4 if ffmpeg is installed)",
        )
        p.add_argument(
            "--fps",
            type=int,
            default=DEFAULT_FPS,
            help=f"frames per second of --animate (1–{MAX_FPS}; the run plays in about 12 s)",
        )

    p = sub.add_parser("run", help="simulate one trial")
    trial_opts(p)
    p.add_argument("--clock", choices=list(CLOCKS), default="modelled", help="planning clock")
    p.add_argument("--model", help="learned-model JSON (default: the shipped model)")
    p.add_argument(
        "--node-time",
        type=float,
        help="override planner.node_time (s/node; default: the scenario's)",
    )
    p.add_argument("--compare", action="store_true", help="run all four modes side by side")
    output_opts(p)
    p.set_defaults(func=cmd_run)

    def experiment_opts(p: argparse.ArgumentParser, trials: int, out: str) -> None:
        p.add_argument("--scenario", default="miura-shirai", help="built-in name or TOML path")
        p.add_argument("--trials", type=int, default=trials, help="trials per cell")
        p.add_argument("--p0", default="0.1,0.3,0.5,0.7,0.9", help="comma-separated p0 values")
        p.add_argument("--seed", type=int, default=1, help="base seed")
        p.add_argument(
            "--jobs",
            type=int,
            help="worker processes (default: this process, moving to the idle cores "
            "when the measured work left pays for starting them)",
        )
        p.add_argument(
            "--out",
            default=out,
            help="output directory (resumable; locked while a run writes it; a read-only "
            "finished one is summarised without writing)",
        )
        p.add_argument("--scheduler", help="Dask scheduler address, e.g. tcp://host:8786")
        p.add_argument(
            "--scheduler-timeout",
            type=float,
            default=DASK_TIMEOUT,
            help="seconds (s) to wait to reach the Dask scheduler and for it to have a worker",
        )
        p.add_argument("--clock", choices=list(CLOCKS), default="modelled", help="planning clock")
        p.add_argument("--improvement", choices=sorted(ESTIMATORS), help="improvement estimator")
        p.add_argument(
            "--speed",
            type=float,
            help="override robot.max_speed (cm/s; default: the scenario's); a different "
            "speed is a different experiment, so give it its own --out",
        )

    p = sub.add_parser("table1", help="reproduce the paper's Table 1")
    experiment_opts(p, 100, "out/table1")
    p.set_defaults(func=cmd_table1)

    p = sub.add_parser("sweep", help="sweep planning speed and p0")
    experiment_opts(p, 40, "out/sweep")
    p.add_argument(
        "--node-times",
        default="1e-6,1e-5,1e-4,5e-4,2e-3,1e-2,3e-2",
        help="comma-separated planner.node_time values (s/node)",
    )
    p.set_defaults(func=cmd_sweep)

    p = sub.add_parser("live", help="run the scheduler live with a simulated robot")
    trial_opts(p)
    p.add_argument("--time-scale", type=float, default=20.0, help="robot seconds per wall second")
    output_opts(p)
    p.set_defaults(func=cmd_live)

    p = sub.add_parser("scenario", help="built-in scenarios")
    ssub = p.add_subparsers(dest="scenario_command", required=True, parser_class=_Parser)
    q = ssub.add_parser("show", help="print a built-in scenario as TOML")
    q.add_argument("name", metavar="NAME", help=f"one of: {', '.join(builtin_scenarios())}")
    q.set_defaults(func=cmd_scenario_show)
    q = ssub.add_parser("list", help="list the built-in scenarios")
    q.set_defaults(func=cmd_scenario_list)

    p = sub.add_parser("learn", help="fit the learned improvement estimator")
    p.add_argument("--scenario", default="miura-shirai", help="built-in name or TOML file path")
    p.add_argument("--cases", type=int, default=20000, help="number of planning cases")
    p.add_argument("--seed", type=int, default=0, help="random seed")
    p.add_argument("--out", default="learned-model.json", help="output JSON file")
    memory_opt(p)
    p.set_defaults(func=cmd_learn)
    _finish_parsers(parser)
    return parser


class _StderrHandler(logging.Handler):
    """Writes records to the current ``sys.stderr`` (looked up at each record)."""

    def emit(self, record: logging.LogRecord) -> None:
        try:
            sys.stderr.write(self.format(record) + "\n")
        except Exception:
            self.handleError(record)


def _configure_logging(verbose: bool) -> None:
    """Log records of the ``pacs`` loggers to stderr: warnings, or everything with ``-v``.

    One handler on the ``pacs`` logger, which still propagates (an application or a
    test harness embedding :func:`main` sees the records too); without ``-v`` the
    logger's level is left to the root's.
    """
    logger = logging.getLogger("pacs")
    handler = next((h for h in logger.handlers if isinstance(h, _StderrHandler)), None)
    if handler is None:
        handler = _StderrHandler()
        handler.setFormatter(logging.Formatter("%(levelname)s %(name)s: %(message)s"))
        logger.addHandler(handler)
    handler.setLevel(logging.DEBUG if verbose else logging.WARNING)
    logger.setLevel(logging.DEBUG if verbose else logging.NOTSET)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``pacs``; returns the exit status."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        _configure_logging(args.verbose)
        func: Callable[[argparse.Namespace], int] = args.func
        code = func(args)
        sys.stdout.flush()  # a closed pipe shows here, not at interpreter exit
        return code
    except BrokenPipeError:
        # The reader went away (``pacs table1 | head -1``); files are already written.
        # Python docs recipe: point stdout at devnull so the exit flush cannot fail again.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 128 + signal.SIGPIPE
    except (UsageError, ScenarioError, ModelError, ExperimentError) as exc:
        msg = str(exc)
        print(msg if msg.startswith("pacs") else f"pacs: error: {msg}", file=sys.stderr)
        return 2
    except OSError as exc:  # e.g. a disk full while writing results
        print(
            f"pacs: error: {exc.strerror or exc}: {exc.filename or ''}".rstrip(": "),
            file=sys.stderr,
        )
        return 2
    except KeyboardInterrupt:
        print("pacs: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
