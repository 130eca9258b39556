"""The commands that run one trial or one planner: ``plan``, ``run``, ``live``,
``scenario`` and ``learn``."""

from __future__ import annotations

import argparse
import logging
import math
import os
import signal
import sys
import threading
import time
from pathlib import Path
from typing import Any

from pacs.cli.common import (
    MAX_CASES,
    MAX_ITERATIONS,
    UsageError,
    _domain,
    _dumps,
    _fixed_truth,
    _fmt_point,
    _scenario,
    key_values,
)
from pacs.cli.reports import (
    NOISE_NOTE,
    _animation_module,
    _check_outputs,
    _check_seed,
    _check_trial_args,
    _fmt_cases,
    _fmt_p0,
    _header,
    _p0,
    _plotting_module,
    _print_trial,
    _recording_module,
    _unset_as_null,
    _write_outputs,
    within_noise,
)
from pacs.core.config import Clock
from pacs.core.files import atomic_path
from pacs.core.legs import LegTime
from pacs.core.modes import MODES
from pacs.core.planning import plan_steps
from pacs.core.protocols import checked_legs
from pacs.core.registry import spec_of
from pacs.core.resources import (
    refused_step,
)
from pacs.core.scheduler import ActionKind
from pacs.core.sim import run_trial
from pacs.core.stops import signals_set
from pacs.core.strict import RuleBroken, strict
from pacs.core.trace import Trial, reduction
from pacs.domains import (
    builtin_scenarios,
    builtin_text,
    learn,
    n_points,
    override,
    override_options,
)
from pacs.experiments.config import KEEP_MOVING_NEEDS_LIMITS
from pacs.robots.executor import NoScene
from pacs.robots.irsim import IrSimConfig, IrSimUnavailable, load_irsim
from pacs.robots.registry import LiveRequest, RobotSpec, drive, robot_spec

log = logging.getLogger("pacs")


#: Robot seconds per wall second ``pacs live`` accepts: a run lasts its robot time
#: divided by the scale (the gate world's ≈ 650 s is about 18 h at the lowest).
MIN_TIME_SCALE = 0.01
MAX_TIME_SCALE = 1e6
#: The IR-SIM robot's limit: its simulator steps every 0.1 s of robot time in real
#: time, 10⁴ steps per wall second at this scale, about what one core keeps up with.
MAX_IRSIM_TIME_SCALE = 1e3
#: ``--ramp`` (s): shorter than IR-SIM's step is full speed at once; longer is no robot.
MIN_RAMP, MAX_RAMP = 1e-3, 60.0
#: The longest ``pacs live`` run started (wall s): its always-feasible plan (the route
#: driven when no observation decides anything) at the time scale, a day.
MAX_LIVE_WALL = 86400.0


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
    improvement = spec_of(s).improvement(s)  # the DomainSpec hook: no attribute of a Domain
    x = domain.start()
    planner: Any = domain.planner(x, domain.initial_state())
    steps: list[dict[str, Any]] = []
    open_nodes = getattr(planner, "open_nodes", None)
    if not args.json:
        print(
            f"scenario {s.name}  p0 {_fmt_p0(s)}  improvement {improvement}  "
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
            # optional (AnytimePlanner): a planner without it shows "–", JSON null
            "open_nodes": open_nodes() if open_nodes is not None else None,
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
                f"{st['best_cost']:>11.4f}  {st['candidates']:>5}  "
                f"{'–' if st['open_nodes'] is None else st['open_nodes']:>6}  "
                f"{nodes:>9}  {nxt:>9}  {seconds:>8.4f}  {counting:>8.4f}",
                flush=True,
            )

    for step in plan_steps(planner, x, args.iterations):
        record(step.iteration, step.nodes, step.seconds)
    if args.json:
        doc = {"scenario": s.name, "p0": _p0(s), "improvement": improvement, "steps": steps}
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
def cmd_run(args: argparse.Namespace) -> int:
    """``pacs run``: one simulated trial (or all four modes with ``--compare``)."""
    _check_trial_args(args)
    plotting = _plotting_module(args)
    animation = _animation_module(args)
    recording = _recording_module(args)
    s = _scenario(args)
    truth = _fixed_truth(s, args)
    domain = _domain(s, args)
    if args.keep_moving and domain.body.dynamics.ideal:
        raise UsageError(KEEP_MOVING_NEEDS_LIMITS)
    modes = list(MODES) if args.compare else [args.mode]
    trials: list[Trial] = []
    for m in modes:
        if args.clock != "modelled" and trials:  # measured runs each start cold (tables)
            domain = _domain(s, args)
        trials.append(
            run_trial(domain, m, args.seed, truth, strict=args.strict, keep_moving=args.keep_moving)
        )
    main_trial = trials[-1] if not args.compare else trials[modes.index("both")]
    try:
        return _report_run(args, s, trials)
    finally:
        _write_outputs(args, s, main_trial, plotting, animation, domain.planning, recording)


def _report_run(args: argparse.Namespace, s: Any, trials: list[Trial]) -> int:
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


def cmd_live(args: argparse.Namespace) -> int:
    """``pacs live``: the scheduler driving a simulated robot in real time.

    SIGINT, SIGTERM and SIGHUP are handled from the first instruction to the last
    byte written: one received before the run starts cancels it at once, one
    received while the outputs are written lets them finish; the trace (and the
    recording) are written, and the exit status is 128 + the signal's number.
    """
    cancel = threading.Event()
    with signals_set(cancel) as received:
        return _live(args, cancel, received)


def _live(args: argparse.Namespace, cancel: threading.Event, received: list[int]) -> int:
    if not (math.isfinite(args.time_scale) and args.time_scale > 0):
        raise UsageError("--time-scale must be positive")
    if not MIN_TIME_SCALE <= args.time_scale <= MAX_TIME_SCALE:
        # A live run lasts its robot time / time scale of wall time: bounded before it starts.
        raise UsageError(
            f"--time-scale must be in [{MIN_TIME_SCALE:g}, {MAX_TIME_SCALE:g}] robot seconds "
            f"per wall second, got {args.time_scale:g}"
        )
    _check_trial_args(args)
    robot, options = _robot_config(args)
    plotting = _plotting_module(args)
    animation = _animation_module(args)
    recording = _recording_module(args)
    s = _scenario(args)
    truth = _fixed_truth(s, args)
    domain = _domain(s, args, clock=Clock.MEASURED)  # live runs plan on the measured clock
    if args.ramp is not None and math.isfinite(domain.body.dynamics.accel):
        raise UsageError(
            f"--ramp: the scenario gives [robot] accel = {domain.body.dynamics.accel:g} cm/s², "
            "which IR-SIM's robot drives with; drop --ramp or the file's accel"
        )
    if robot.limits is not None:  # the planner charges the robot that drives (model §6.4)
        body = domain.body
        limits = robot.limits(options, body.speed, body.dynamics)
        if limits != body.dynamics and "robot" in override_options(s):
            s = override(s, robot=limits)
            domain = _domain(s, args, clock=Clock.MEASURED)
    _check_duration(domain, args.time_scale)
    if args.strict:
        domain = strict(domain)
    try:
        request = LiveRequest(
            domain, s, args.mode, args.seed, args.time_scale, truth, cancel, options
        )
        trial = drive(robot, request)
    except NoScene as exc:
        raise UsageError(f"--robot {robot.name}: {exc}") from None
    stop = next((e for e in reversed(trial.events) if e["event"] == "cancel"), None)
    if stop is not None:
        # An unfinished run has no complete picture; the trace and the recording are kept.
        plotting = animation = None
        if received:
            stop["signal"] = signal.Signals(received[0]).name
    _write_outputs(args, s, trial, plotting, animation, domain.planning, recording)
    broken = _broken_rule(trial, stop) if args.strict else None
    if broken is not None:
        # A rule broken: the robot fell back (or stopped); the trace is written; the run failed.
        print(f"pacs live: {broken}", file=sys.stderr)
        return 2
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
        if trial.robot:
            print(_robot_line(trial.robot))
    refused = refused_step(trial.fallback) if trial.fallback else None
    if refused is not None:
        # A planning step refused by the limits: the robot took the always-feasible plan
        # (it never waits on a planner that cannot plan), and the command says so.
        print(f"pacs live: {refused}; the robot took the tentative plan", file=sys.stderr)
        return 2
    if not trial.robot.get("within_tolerance", True):  # a robot whose steps are checked
        print(
            f"pacs live: the robot strayed {trial.robot['max_stray']:.3f} cm from a planning "
            f"step's segment (tolerance {trial.robot['stray_tolerance']:g} cm)",
            file=sys.stderr,
        )
        return 1
    if received:  # a signal, even one that came while the outputs were written
        return 128 + received[0]
    if not trial.cancelled:
        return 0
    if reason:  # stopped by the run itself (a collision; memory exhausted outside the planner)
        return 1
    return 128 + (received[0] if received else signal.SIGINT)


def _broken_rule(trial: Trial, stop: dict[str, Any] | None) -> str | None:
    """The strict rule a live run broke, in one line with what the robot did; else ``None``.

    The planner's (a step, planning while acting, a decision) is the trial's
    ``fallback``: the robot took the tentative plan; ``interpret()``'s is the
    ``reason`` of the ``cancel`` event: the robot stopped there.
    """
    tag = f"{RuleBroken.__name__}: "
    if trial.fallback.startswith(tag):
        return f"{trial.fallback.removeprefix(tag)}; the robot took the tentative plan"
    if stop is not None and str(stop.get("reason", "")).startswith(tag):
        return f"{str(stop['reason']).removeprefix(tag)}; robot stopped at {stop['t']:.3f} s"
    return None


def _check_duration(domain: Any, time_scale: float) -> None:
    """Refuse a live run whose always-feasible plan alone outlasts :data:`MAX_LIVE_WALL`.

    The plan drives to the fallback target, observes and takes the fallback route:
    its robot time, each leg ``T(d)`` of the robot the domain plans for (its ramps:
    model §6.4; turns left out), over the time scale, is a lower bound on what the
    run may take (a drive of 10⁹ s at ``--speed 1e-6``, or ramps at 1e-6 cm/s²).
    """
    body = domain.body
    x, target = domain.start(), domain.fallback_target()
    legs = checked_legs(domain.route_legs(target, domain.fallback_route()))
    leg = LegTime.of(body.speed, body.dynamics)
    robot = leg.route(math.dist(x, target), *(d for _, d in legs)) + body.observation_time
    wall = robot / time_scale
    if not wall <= MAX_LIVE_WALL:
        raise UsageError(
            f"this run would take at least {wall:.3g} s of wall time ({robot:.3g} s of robot "
            f"time at --time-scale {time_scale:g}), more than {MAX_LIVE_WALL:g} s: raise "
            "--time-scale or --speed"
        )


def _robot_config(args: argparse.Namespace) -> tuple[RobotSpec, dict[str, Any]]:
    """The robot of ``--robot`` and its options (checked first).

    IR-SIM's are ``--ramp``, ``--render`` and ``--keep-moving`` (``{"config":
    IrSimConfig}``); a plug-in robot's are ``--robot-option KEY=VALUE`` (values in
    JSON, else the text).
    """
    robot = robot_spec(args.robot)
    given = args.robot_option or []
    if robot.name in ("ideal", "irsim") and given:
        raise UsageError("--robot-option is for plug-in robots")
    options = key_values(given, "--robot-option")
    if args.robot != "irsim":
        for option, on in (
            ("--render", args.render),
            ("--keep-moving", args.keep_moving),
            ("--ramp", args.ramp is not None),
        ):
            if on:
                raise UsageError(f"{option} is for --robot irsim")
        return robot, options
    ramp = IrSimConfig().ramp if args.ramp is None else args.ramp
    if not (math.isfinite(ramp) and MIN_RAMP <= ramp <= MAX_RAMP):
        raise UsageError(f"--ramp must be in [{MIN_RAMP:g}, {MAX_RAMP:g}] s, got {ramp:g}")
    if args.time_scale > MAX_IRSIM_TIME_SCALE:
        raise UsageError(
            f"--robot irsim runs at most {MAX_IRSIM_TIME_SCALE:g} robot seconds per wall second "
            f"(its simulator steps every 0.1 s), got --time-scale {args.time_scale:g}"
        )
    if args.render and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise UsageError("--render needs a display (neither DISPLAY nor WAYLAND_DISPLAY is set)")
    try:
        load_irsim(args.render)
    except IrSimUnavailable as exc:
        raise UsageError(str(exc)) from None
    return robot, {
        "config": IrSimConfig(ramp=ramp, render=args.render, keep_moving=args.keep_moving)
    }


def _robot_line(robot: dict[str, Any]) -> str:
    """What the simulated robot did: its stray, the tolerance, the route's two lengths.

    A robot that reports other fields (a plug-in's) has them listed as they are.
    """
    if "max_stray" not in robot:
        rest = {k: v for k, v in robot.items() if k != "name"}
        said = (f"{k} {v:.3g}" if isinstance(v, float) else f"{k} {v}" for k, v in rest.items())
        return f"  robot {robot.get('name', 'plug-in')}: {', '.join(said)}"
    return (
        f"  robot {robot['name']}: max stray {robot['max_stray']:.3g} cm from the segments of "
        f"{robot['steps_checked']} planning steps (tolerance {robot['stray_tolerance']:g} cm); "
        f"route driven {robot['route_driven']:.0f} cm of {robot['route_charged']:.0f} charged"
    )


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
