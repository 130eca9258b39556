"""The ``pacs`` command line (thin shell over the library).

This module is its argument parser: every command, option, default and help text.
"""

from __future__ import annotations

import argparse
import logging
from importlib.metadata import PackageNotFoundError, version

from pacs.cli.campaigns import cmd_sweep, cmd_table1
from pacs.cli.commands import (
    cmd_learn,
    cmd_live,
    cmd_plan,
    cmd_run,
    cmd_scenario_list,
    cmd_scenario_show,
)
from pacs.cli.common import _memory_limit_arg, _Parser, _time_limit_arg, plain_text
from pacs.cli.reports import DEFAULT_FPS, MAX_FPS
from pacs.core.budget import (
    DEFAULT_TIME_LIMIT,
    TIME_LIMIT_ENV,
)
from pacs.core.clocks import CLOCKS
from pacs.core.estimators import ESTIMATORS
from pacs.core.modes import MODES
from pacs.core.motion import ROBOT_MODELS
from pacs.domains import builtin_scenarios
from pacs.experiments.run import (
    DASK_TIMEOUT,
)
from pacs.robots.irsim import IrSimConfig
from pacs.robots.registry import robot_names, robot_spec

log = logging.getLogger("pacs")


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
        "real time (the ideal one, or IR-SIM's with --robot irsim). Ctrl-C, SIGTERM or SIGHUP "
        "stop the robot, write the trace and exit 130, 143 or 129; an IR-SIM robot that "
        "touches a wall, or strays from a planning step's segment, fails the run: exit 1.",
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

    def robot_model_opt(p: argparse.ArgumentParser) -> None:
        p.add_argument(
            "--robot",
            dest="robot_model",
            choices=list(ROBOT_MODELS),
            help="the robot simulated: ideal (the paper's: full speed at once, turns in no "
            "time) or dynamic (the scenario's [robot] accel, turn_rate, turn_accel, IR-SIM's "
            "for those it lacks; docs/model.md §6.3) (default: the scenario's limits, none: "
            "ideal)",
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
            "--truth",
            action="append",
            metavar="KEY=VALUE",
            help="fix the hidden truth of any domain: a field of its trials' truth (the gate "
            "world's width, the doors world's widths, a plug-in's own), VALUE in JSON "
            "(e.g. widths=[60,70,45,80,50]); repeatable (default: drawn from the prior)",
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
        p.add_argument(
            "--strict",
            action="store_true",
            help="check the rules the docs require of the domain while it runs (counts, "
            "costs, bounds, predictions, interpretations); the first broken ends the run: "
            "exit 2",
        )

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
            "--record",
            metavar="FILE",
            help="record the run for Foxglove to this MCAP file (.mcap: map, beliefs, poses, "
            "FSS, PWA, log; needs the record extra; pacs run --compare records the both run; "
            "default: no recording)",
        )
        p.add_argument(
            "--fps",
            type=int,
            default=DEFAULT_FPS,
            help=f"frames per second of --animate (1–{MAX_FPS}; the run plays in about 12 s)",
        )

    p = sub.add_parser("run", help="simulate one trial")
    trial_opts(p)
    robot_model_opt(p)
    p.add_argument(
        "--keep-moving",
        action="store_true",
        help="a driving robot (--robot dynamic): do not brake between refinement iterations; "
        "decide each step from where it would come to rest (docs/model.md §6.3)",
    )
    p.add_argument(
        "--clock",
        choices=list(CLOCKS),
        default="modelled",
        help="planning clock; with --compare on the measured clock, a reduction within the "
        "clock's noise is marked * (the same nodes and observation points as sequential, "
        "and no more time gained than their planning and waits differ by)",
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
        robot_model_opt(p)
        p.add_argument(
            "--keep-moving",
            action="store_true",
            help="a driving robot (--robot dynamic): do not brake between refinement iterations; "
            "decide each step from where it would come to rest (docs/model.md §6.3); kept with "
            "the results: the other choice needs another --out",
        )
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
    p.add_argument(
        "--time-scale",
        type=float,
        default=20.0,
        help="robot seconds per wall second, in [0.01, 1e6] (--robot irsim: at most 1e3); "
        "a run whose always-feasible plan alone would take more than a day of wall time is "
        "refused",
    )
    robots = "; ".join(f"{n}: {robot_spec(n).summary}" for n in robot_names())
    p.add_argument(
        "--robot",
        metavar="NAME",
        default="ideal",
        help=f"the robot ({robots}; or a plug-in's, entry-point group pacs.robots)",
    )
    p.add_argument(
        "--robot-option",
        action="append",
        metavar="KEY=VALUE",
        help="an option of a plug-in robot (VALUE in JSON, else the text); repeatable "
        "(default: the robot's own)",
    )
    p.add_argument(
        "--ramp",
        type=float,
        default=None,
        help="--robot irsim: seconds (s) from rest to full speed, braking alike, in "
        f"[0.001, 60] (acceleration = speed / ramp, for a scenario without [robot] accel; "
        f"default {IrSimConfig().ramp:g})",
    )
    p.add_argument(
        "--keep-moving",
        action="store_true",
        help="--robot irsim: do not brake between refinement iterations; decide each step from "
        "where the robot would come to rest (braking accounted, docs/model.md §6.2)",
    )
    p.add_argument(
        "--render",
        action="store_true",
        help="--robot irsim: show IR-SIM's window (needs a display)",
    )
    output_opts(p)
    p.set_defaults(func=cmd_live)

    p = sub.add_parser("scenario", help="built-in scenarios")
    ssub = p.add_subparsers(dest="scenario_command", parser_class=_Parser)
    q = ssub.add_parser("show", help="print a built-in scenario as TOML")
    # the built-in domains' names only: building the parser loads no plug-in
    builtin = ", ".join(builtin_scenarios(plugins=False))
    q.add_argument(
        "name", metavar="NAME", help=f"one of: {builtin}, or a plug-in's ('pacs scenario list')"
    )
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
