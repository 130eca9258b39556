"""The ``pacs`` command line (thin shell over the library).

Every user error — bad option, malformed scenario, impossible geometry — ends
with one line on standard error, ``pacs COMMAND: what is wrong``, and exit
status 2. A standard output closed before ``pacs`` writes to it ends quietly
with exit status 141 (128 + SIGPIPE, as a Unix filter killed by SIGPIPE), every
file already written: ``pacs run --trace t.jsonl | true; echo ${PIPESTATUS[0]}``
prints 141 (``| head -1`` instead exits 0 when the whole output fits in the
pipe's buffer, 64 KiB on Linux: it is written before ``head`` leaves). ``pacs live``
stopped by SIGINT, SIGTERM or SIGHUP stops the robot, writes the trace and
exits 130, 143 or 129 (128 + the signal's number).
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import os
import re
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any, NoReturn

from pacs.core.budget import (
    DEFAULT_TIME_LIMIT,
    TIME_LIMIT_ENV,
    Announcer,
    parse_seconds,
    set_announcer,
    set_time_limit,
)
from pacs.core.clocks import CLOCKS
from pacs.core.estimators import ESTIMATORS, MAX_MODEL_BYTES, ModelError
from pacs.core.live import run_live
from pacs.core.resources import (
    ScenarioError,
    parse_bytes,
    read_bounded,
    refused_step,
    set_memory_limit,
)
from pacs.core.scheduler import ActionKind, Domain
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
    """A command-line problem reported as one line with exit status 2.

    :func:`main` prefixes the message with ``pacs COMMAND: `` (``prog``, when given,
    is the prefix: the parser that refused the arguments).
    """

    def __init__(self, message: str, prog: str | None = None) -> None:
        super().__init__(message)
        self.prog = prog


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        raise UsageError(message, prog=self.prog)


#: Bounds of the numeric options of ``plan``, ``run`` and ``learn``.
#: ``pacs plan``/``run`` say on stderr what they do before a step predicted this long (s).
PLAN_SPEAKS_AFTER = 1.0
MAX_ITERATIONS = 100_000
MAX_CASES = 1_000_000
MAX_SEED = 2**63 - 1
MAX_WIDTH = 1e6  # cm, as [robot] width


def _time_limit_arg(text: str) -> float:
    try:
        return parse_seconds(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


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


#: Sphinx roles (``:class:`~pacs.x.Y```) and reStructuredText literals (````x````) in help.
_ROLE = re.compile(r":(?:[a-z]+:)?[a-z]+:`(~?)([^`]+)`")
_LITERAL = re.compile(r"``([^`]+)``")


def plain_text(text: str) -> str:
    """``text`` without reStructuredText markup, as a terminal shows help.

    ````pacs```` becomes ``pacs``; ``:class:`~pacs.core.trace.Trial``` becomes
    ``Trial`` (``~`` keeps the last component, as Sphinx does) and
    ``:func:`pacs.core.sim.run_trial``` the full name.
    """
    text = _ROLE.sub(lambda m: m[2].rsplit(".", 1)[-1] if m[1] else m[2], text)
    return _LITERAL.sub(r"\1", text)


class _HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """Keeps the examples' line breaks, shows every option's default, plain text only."""

    def format_help(self) -> str:
        return plain_text(super().format_help())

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


def _set_limits(args: argparse.Namespace) -> None:
    """``--memory-limit`` and ``--time-limit`` for this process and the workers it starts."""
    if getattr(args, "memory_limit", None) is not None:
        set_memory_limit(args.memory_limit)
    if getattr(args, "time_limit", None) is not None:
        set_time_limit(args.time_limit)


def _scenario(args: argparse.Namespace) -> Scenario:
    """The scenario of ``--scenario`` with the option overrides, validated (memory included)."""
    _set_limits(args)
    s = override(
        load_scenario(args.scenario),
        p0=getattr(args, "p0", None),
        improvement=getattr(args, "improvement", None),
        node_time=getattr(args, "node_time", None),
        share_searches=getattr(args, "share_searches", False),
        prune_by_bound=getattr(args, "prune_by_bound", False),
        speed=getattr(args, "speed", None),
    )
    workers = getattr(args, "planner_workers", None)
    if workers is not None:
        if not isinstance(s, DoorsScenario):
            raise UsageError("--planner-workers is for doors scenarios")
        s = s.with_workers(workers)
    return s


def _domain(s: Any, args: argparse.Namespace) -> Domain[Any, Any, Any]:
    """The scenario's domain with ``--model`` (read and checked here, before any trial)."""
    model = getattr(args, "model", None)
    domain = make_domain(s, model=model)
    used = getattr(getattr(domain, "estimator", None), "name", None)
    if model is not None and used != "learned":
        raise UsageError(
            f"--model is for the learned estimator, and this run uses {used!r} "
            "(use --improvement learned, or drop --model)"
        )
    return domain


def _fmt_point(p: tuple[float, float] | None) -> str:
    return "detour" if p is None else f"({p[0]:g}, {p[1]:g})"


def _announcer(where: str) -> Announcer:
    """Say on stderr, before a planning step predicted to last long, what it costs."""

    def announce(step: str, nodes: int, seconds: float, rate: float) -> None:
        if seconds >= PLAN_SPEAKS_AFTER:
            print(
                f"{where}: the planner's {step} searches {nodes:,} nodes, about "
                f"{seconds:.3g} s at {rate / 1e6:.3g} M nodes/s",
                file=sys.stderr,
                flush=True,
            )

    return announce


def cmd_plan(args: argparse.Namespace) -> int:
    """``pacs plan``: initial FSS computation and K iterations at the start.

    Rows are printed as their steps finish. Before a step predicted to take
    :data:`PLAN_SPEAKS_AFTER` or more the command says on stderr how many nodes
    it will search and about how long that takes at the rate measured so far; a
    step beyond the memory or time limit is refused before it starts
    (:func:`pacs.core.budget.check_step`).
    """
    if not 0 <= args.iterations <= MAX_ITERATIONS:
        raise UsageError(f"--iterations must be non-negative and at most {MAX_ITERATIONS}")
    s = _scenario(args)
    domain: Any = _domain(s, args)
    est = domain.estimator
    x = domain.start()
    planner: Any = domain.planner(x, domain.initial_state())
    steps: list[dict[str, Any]] = []
    if not args.json:
        print(
            f"scenario {s.name}  p0 {_fmt_p0(s)}  improvement {est.name}  "
            f"{n_points(domain, s)} observation points"
        )
        print(
            f"{'iter':>4}  {'best subgoal':>16}  {'best cost s':>11}  {'cands':>5}  "
            f"{'open':>6}  {'nodes':>9}  {'next':>9}  {'search s':>8}  {'count s':>8}",
            flush=True,
        )

    def record(iteration: int, nodes: int, seconds: float) -> None:
        t0 = time.perf_counter()
        nxt: int = planner.next_nodes()
        counting = time.perf_counter() - t0
        action = domain.action(planner, x)
        st = {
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
            "count_seconds": counting,
        }
        steps.append(st)
        if not args.json:
            sub = st["best_subgoal"]
            print(
                f"{iteration:>4}  {sub if isinstance(sub, str) else _fmt_point(tuple(sub)):>16}  "
                f"{st['best_cost']:>11.4f}  {st['candidates']:>5}  {st['open_nodes']:>6}  "
                f"{nodes:>9}  {nxt:>9}  {seconds:>8.4f}  {counting:>8.4f}",
                flush=True,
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
    total = sum(st["nodes"] for st in steps)
    secs = sum(st["seconds"] for st in steps)
    counting = sum(st["count_seconds"] for st in steps)
    speed = total / secs / 1e6 if secs > 0 else float("inf")
    print(
        f"total {total} nodes searched in {secs:.3f} s ({speed:.2f} M nodes/s); "
        f"next-iteration sizes counted in {counting:.3f} s"
    )
    print(
        "(count s: the query for the next iteration's size: the gate world searches that "
        "iteration ahead, so its next iteration's search is mostly done there; the doors "
        "world counts it without searching)"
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
        raise UsageError(f"--width must be a positive number of cm (at most {MAX_WIDTH:g})")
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
        raise UsageError(
            "--plot/--timing need matplotlib (pip install matplotlib, or install the "
            "checkout with its plotting extra: pip install -e '.[plotting]')"
        ) from None
    for option, path in (("--plot", args.plot), ("--timing", args.timing)):
        if path:
            try:
                plotting.check_image_path(path)
            except ValueError as exc:
                raise UsageError(f"{option} {exc}") from None
    return plotting


#: Default and bounds of ``--fps`` (as :mod:`pacs.animation`'s, which needs matplotlib).
DEFAULT_FPS, MAX_FPS = 10, 30


def _animation_module(args: argparse.Namespace) -> Any:
    """The animation module if ``--animate`` was given; path and ``--fps`` checked first."""
    if not 1 <= args.fps <= MAX_FPS:
        raise UsageError(f"--fps must be an integer in [1, {MAX_FPS}]")
    if not args.animate:
        return None
    try:
        # Optional extra: imported only when an animation is asked for.
        from pacs import animation
    except ImportError:
        raise UsageError(
            "--animate needs matplotlib (pip install matplotlib, or install the checkout "
            "with its plotting extra: pip install -e '.[plotting]')"
        ) from None
    try:
        animation.check_animation_path(args.animate)
    except ValueError as exc:
        raise UsageError(f"--animate {exc}") from None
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
            raise UsageError(f"--animate {exc}") from None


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


def _header(s: Any, seed: int, truth: dict[str, Any], clock: str, extra: str = "") -> str:
    """``scenario NAME  p0 P  seed N  width W cm  clock C``: what a trial ran."""
    return (
        f"scenario {s.name}  p0 {_fmt_p0(s)}  seed {seed}  {_fmt_truth(truth)}  "
        f"clock {clock}{extra}"
    )


def _fmt_cases(cases: dict[str, int]) -> str:
    """``1:4 2a:0 2b:0 stop:0``: the AWP case counts under the trace's names (model §6)."""
    return " ".join(f"{key}:{n}" for key, n in cases.items())  # a Case's str is its value


def _fmt_pwa(pwa: dict[str, int]) -> str:
    """``states predicted 4, options run 11, resumed 1``: the PWA counters."""
    return ", ".join(f"{key.replace('_', ' ')} {n}" for key, n in pwa.items())


def _print_trial(t: Trial, header: str) -> None:
    print(
        f"{header}\n"
        f"mode {t.mode}  route {t.route}\n"
        f"  decided at {t.t_decide:.3f} s, arrived at {t.t_arrive:.3f} s\n"
        f"  planning {t.planning_time:.3f} s ({t.nodes} nodes): hidden "
        f"{t.hidden_planning_time:.3f} s, stopped {t.stopped_planning_time:.3f} s\n"
        f"  observations at {', '.join(_fmt_point((o[0], o[1])) for o in t.observations) or '-'}\n"
        f"  AWP cases {_fmt_cases(t.cases)}  PWA {_fmt_pwa(t.pwa)}"
    )


def within_noise(seq: Trial, t: Trial) -> bool:
    """Whether ``t``'s reduction over ``seq``, timed on the measured clock, is noise.

    Only a mode that did the same work as sequential is judged: the same nodes
    searched, the same observation points, the same route. Its planning time
    then differs from sequential's by the clock's noise alone, ``J = P_seq − P``,
    and what remains of the ``t_decide`` difference once ``J`` is taken out
    (``Δ − J``, the time hidden behind motion and any change of motion: what the
    modelled clock would show) is the gain of acting while planning. The
    reduction is noise when that gain is no larger than ``|J|``, e.g. always
    when nothing was hidden and the robot moved as in sequential.
    """
    if t is seq:
        return False
    if (t.nodes, t.route, t.observations) != (seq.nodes, seq.route, seq.observations):
        return False
    jitter = seq.planning_time - t.planning_time
    gain = (seq.t_decide - t.t_decide) - jitter
    return abs(gain) <= abs(jitter)


#: The footnote of ``pacs run --compare --clock measured`` for a reduction marked ``*``.
NOISE_NOTE = (
    "* within the measured clock's noise: the same nodes and observation points as\n"
    "  sequential, and no more time gained than their planning times differ by"
)


def cmd_run(args: argparse.Namespace) -> int:
    """``pacs run``: one simulated trial (or all four modes with ``--compare``)."""
    _check_trial_args(args)
    plotting = _plotting_module(args)
    animation = _animation_module(args)
    s = _scenario(args)
    domain = _domain(s, args)
    modes = list(MODES) if args.compare else [args.mode]
    tau = getattr(args, "node_time", None)
    trials: list[Trial] = []
    for m in modes:
        if args.clock != "modelled" and trials:  # measured runs each start cold (tables)
            domain = _domain(s, args)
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
        measured = args.clock != "modelled"
        rows = []
        for t in trials:
            row = t.summary()
            row["reduction_decide"] = reduction(seq.t_decide, t.t_decide)
            row["reduction_arrive"] = reduction(seq.t_arrive, t.t_arrive)
            if measured:
                row["within_noise"] = within_noise(seq, t)
            rows.append(row)
        if args.json:
            print(_dumps({"scenario": s.name, "p0": _p0(s), "trials": rows}))
            return 0
        print(_header(s, args.seed, seq.truth, args.clock))
        print(
            f"{'mode':<11} {'route':<7} {'t_decide s':>10} {'reduction':>9}"
            f"{' ' if measured else ''} {'t_arrive s':>10} {'planning s':>10} {'hidden s':>8} "
            f"{'stopped s':>9} {'nodes':>7} {'obs':>3}  cases"
        )
        for r in rows:
            mark = ("*" if r["within_noise"] else " ") if measured else ""
            print(
                f"{r['mode']:<11} {r['route']:<7} {r['t_decide']:>10.3f} "
                f"{r['reduction_decide']:>8.2f}%{mark} {r['t_arrive']:>10.3f} "
                f"{r['planning_time']:>10.3f} {r['hidden_planning_time']:>8.3f} "
                f"{r['stopped_planning_time']:>9.3f} {r['nodes']:>7} {len(r['observations']):>3}  "
                f"{_fmt_cases(r['cases'])}"
            )
        if any(r.get("within_noise") for r in rows):
            print(NOISE_NOTE)
        return 0
    if args.json:
        print(_dumps(main_trial.summary()))
    else:
        _print_trial(main_trial, _header(s, args.seed, main_trial.truth, args.clock))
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
    _set_limits(args)
    s = load_scenario(args.scenario)
    if args.improvement is not None:
        s = override(s, improvement=args.improvement)
    if args.speed is not None:
        s = override(s, speed=args.speed)
    if args.prune_by_bound:
        s = override(s, prune_by_bound=True)
    p0s = parse_floats(args.p0, "--p0")
    model = None
    if args.model is not None:
        _domain(s, args)  # the model is read and checked here, before any trial
        model = read_bounded(Path(args.model), MAX_MODEL_BYTES, ModelError, "model ")
    modes = [m.strip() for m in args.modes.split(",") if m.strip()]
    config = make_config(
        kind, s, p0s, args.trials, args.seed, node_times, args.clock, model=model, modes=modes
    )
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
    s: Scenario,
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
    rows = summarise(records, paper=not isinstance(s, DoorsScenario))  # the paper's: the gate
    table = table1_markdown(rows) if config.kind == "table1" else sweep_markdown(rows)
    if not os.access(out, os.W_OK):
        log.warning("%s is not writable: the tables are printed, not written", out)
    else:
        _write_results(config, s, rows, out)
    sys.stdout.write(table)
    n_modes = len(config.modes)
    print(_experiment_summary(len(records) // n_modes, n_modes, sum(resumed), elapsed, out))
    return 0


def _experiment_summary(trials: int, modes: int, resumed: int, elapsed: float, out: Path) -> str:
    """The last line of ``table1``/``sweep``: how many trials ran and how many were resumed."""
    if resumed == 0:
        return f"{trials} trials x {modes} modes in {elapsed:.1f} s -> {out}"
    return (
        f"{trials} trials x {modes} modes: {resumed} resumed from {out}, "
        f"{trials - resumed} computed in {elapsed:.1f} s"
    )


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
        raise UsageError("--time-scale must be positive")
    _check_trial_args(args)
    plotting = _plotting_module(args)
    animation = _animation_module(args)
    cancel = threading.Event()
    with _stop_signals(cancel) as received:
        s = _scenario(args)
        domain = _domain(s, args)
        trial = run_live(domain, args.mode, args.seed, args.time_scale, args.width, cancel)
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
        # Live runs plan on the measured clock, the robot moving time_scale× faster.
        extra = f"  time scale {args.time_scale:g}"
        _print_trial(trial, _header(s, args.seed, trial.truth, "measured", extra))
        if trial.fallback:
            print(f"  planner failed, fell back to the tentative plan: {trial.fallback}")
    refused = refused_step(trial.fallback) if trial.fallback else None
    if refused is not None:
        # A planning step refused by the limits: the robot took the always-feasible plan
        # (it never waits on a planner that cannot plan), and the command says so.
        print(f"pacs live: {refused}; the robot took the tentative plan", file=sys.stderr)
        return 2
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
        raise UsageError(f"--cases must be in [100, {MAX_CASES}]")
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
    # Not required: main() says what is missing (argparse would name the internal dest).
    sub = parser.add_subparsers(dest="command", parser_class=_Parser)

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
        prune_opt(p)
        memory_opt(p)

    def prune_opt(p: argparse.ArgumentParser) -> None:
        p.add_argument(
            "--prune-by-bound",
            action="store_true",
            help="doors: skip the options an admissible bound proves useless; changes "
            "nothing but the nodes searched (default: the scenario's planner.prune_by_bound, "
            "off)",
        )

    def memory_opt(p: argparse.ArgumentParser) -> None:
        p.add_argument(
            "--memory-limit",
            type=_memory_limit_arg,
            metavar="SIZE",
            help="bound on the planner's memory: its tables, and the process's memory plus "
            "each planning step's estimate, e.g. 8GiB (default 4GiB, or $PACS_MEMORY_LIMIT)",
        )
        p.add_argument(
            "--time-limit",
            type=_time_limit_arg,
            metavar="SECONDS",
            help="bound on one planning step's predicted wall-clock time, at the search rate "
            f"measured so far (default {DEFAULT_TIME_LIMIT:g} s, or ${TIME_LIMIT_ENV})",
        )

    def model_opt(p: argparse.ArgumentParser, experiment: bool = False) -> None:
        stored = "; kept with the results: another model needs another --out"
        p.add_argument(
            "--model",
            metavar="FILE",
            help="learned-model JSON written by 'pacs learn', for the learned estimator "
            f"(default: the shipped model){stored if experiment else ''}",
        )

    p = sub.add_parser("plan", help="run the planner at the start and print each step")
    scenario_opts(p)
    p.add_argument("--iterations", type=int, default=3, help="iterations after step 0")
    p.add_argument(
        "--improvement",
        choices=sorted(ESTIMATORS),
        help="improvement estimator (default: the scenario's)",
    )
    model_opt(p)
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
        model_opt(p)

    def output_opts(p: argparse.ArgumentParser) -> None:
        p.add_argument("--json", action="store_true", help="print one JSON object")
        p.add_argument(
            "--trace", help="write the event trace as JSON lines to this file (default: no trace)"
        )
        p.add_argument(
            "--plot",
            help="draw the run (map, FSS, trajectory) to this image (.png, .pdf, .svg…; "
            "default: no figure)",
        )
        p.add_argument(
            "--timing",
            help="draw the timing chart to this image (.png, .pdf, .svg…; default: no chart)",
        )
        p.add_argument(
            "--animate",
            metavar="FILE",
            help="animate the run from its trace to this file (.gif; .mp4 if ffmpeg is "
            "installed; default: no animation)",
        )
        p.add_argument(
            "--fps",
            type=int,
            default=DEFAULT_FPS,
            help=f"frames per second of --animate (1–{MAX_FPS}; the run plays in about 12 s)",
        )

    p = sub.add_parser("run", help="simulate one trial")
    trial_opts(p)
    p.add_argument(
        "--clock",
        choices=list(CLOCKS),
        default="modelled",
        help="planning clock; with --compare on the measured clock, a reduction within the "
        "clock's noise is marked * (the same nodes and observation points as sequential, "
        "and no more time gained than their planning times differ by)",
    )
    p.add_argument(
        "--node-time",
        type=float,
        help="override planner.node_time (s/node; default: the scenario's)",
    )
    p.add_argument(
        "--compare", action="store_true", help="run every mode side by side, on the same draws"
    )
    output_opts(p)
    p.set_defaults(func=cmd_run)

    def experiment_opts(p: argparse.ArgumentParser, trials: int, out: str) -> None:
        p.add_argument("--scenario", default="miura-shirai", help="built-in name or TOML path")
        p.add_argument("--trials", type=int, default=trials, help="trials per cell")
        p.add_argument("--p0", default="0.1,0.3,0.5,0.7,0.9", help="comma-separated p0 values")
        p.add_argument("--seed", type=int, default=1, help="base seed")
        prune_opt(p)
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
        p.add_argument(
            "--scheduler",
            help="Dask scheduler address, e.g. tcp://host:8786 (default: this machine)",
        )
        p.add_argument(
            "--scheduler-timeout",
            type=float,
            default=DASK_TIMEOUT,
            help="seconds (s) to wait to reach the Dask scheduler and for it to have a worker",
        )
        p.add_argument("--clock", choices=list(CLOCKS), default="modelled", help="planning clock")
        p.add_argument(
            "--modes",
            default=",".join(MODES),
            help="comma-separated modes to run, sequential among them; the paper's four are "
            "sequential,awp,pwa,both (overlap: model §6.1)",
        )
        p.add_argument(
            "--improvement",
            choices=sorted(ESTIMATORS),
            help="improvement estimator (default: the scenario's)",
        )
        model_opt(p, experiment=True)
        p.add_argument(
            "--speed",
            type=float,
            help="override robot.max_speed (cm/s; default: the scenario's); a different "
            "speed is a different experiment, so give it its own --out",
        )
        memory_opt(p)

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
    ssub = p.add_subparsers(dest="scenario_command", parser_class=_Parser)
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


def _command(args: argparse.Namespace) -> str:
    """``pacs COMMAND`` (``pacs scenario show``) of parsed arguments: errors' prefix."""
    words = [getattr(args, "command", None), getattr(args, "scenario_command", None)]
    return " ".join(["pacs", *(w for w in words if w)])


#: A message that already starts with a ``pacs …:`` prefix (raised by the library).
_PREFIX = re.compile(r"^pacs(?: [a-z0-9]+)*: ")


def error_line(exc: BaseException, where: str) -> str:
    """The one line of ``exc`` on stderr: ``pacs COMMAND: message``.

    ``where`` is the command being run (``pacs`` before one is known); a parser's
    refusal names its own command, and a prefix the message already had is replaced.
    """
    if isinstance(exc, UsageError) and exc.prog:
        where = exc.prog
    if isinstance(exc, OSError):
        msg = f"{exc.strerror or exc}: {exc.filename or ''}".rstrip(": ")
    else:
        msg = _PREFIX.sub("", str(exc))
    return f"{where}: {msg}"


def _missing_command(parser: argparse.ArgumentParser, args: argparse.Namespace) -> int:
    """No command (usage and exit 2), or no subcommand of ``pacs scenario`` (one line)."""
    if args.command is None:
        sys.stderr.write(parser.format_usage())
        print("pacs: a command is needed; 'pacs --help' describes them", file=sys.stderr)
        return 2
    raise UsageError("a subcommand is needed: show or list ('pacs scenario --help')")


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``pacs``; returns the exit status.

    Every one-line error starts with ``pacs COMMAND: `` (``pacs: `` before a
    command is known), written here rather than where it is raised.
    """
    parser = build_parser()
    where = "pacs"
    try:
        args, extra = parser.parse_known_args(argv)
        where = _command(args)
        if extra:  # named after the command they were given to
            raise UsageError(f"unrecognized arguments: {' '.join(extra)}")
        _configure_logging(args.verbose)
        func: Callable[[argparse.Namespace], int] | None = getattr(args, "func", None)
        if func is None:
            return _missing_command(parser, args)
        # Long work speaks: the one-process commands say what a long planning step costs.
        set_announcer(_announcer(where) if args.command in ("plan", "run") else None)
        try:
            code = func(args)
        finally:
            set_announcer(None)
        sys.stdout.flush()  # a closed pipe shows here, not at interpreter exit
        return code
    except BrokenPipeError:
        # The reader went away (``pacs run --compare | true``); files are already written.
        # Python docs recipe: point stdout at devnull so the exit flush cannot fail again.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 128 + signal.SIGPIPE
    except (UsageError, ScenarioError, ModelError, ExperimentError, OSError) as exc:
        # OSError: e.g. a disk full while writing results
        print(error_line(exc, where), file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{where}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
