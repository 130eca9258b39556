"""What every command shares: the usage error, option types, and the scenario and
domain the options select."""

from __future__ import annotations

import argparse
import json
import logging
import re
import sys
from typing import Any, NoReturn

from pacs.core.budget import (
    Announcer,
    parse_seconds,
    set_time_limit,
    time_limit,
)
from pacs.core.config import PlanningConfig
from pacs.core.registry import truth_from
from pacs.core.resources import (
    memory_limit,
    parse_bytes,
    set_memory_limit,
)
from pacs.core.scheduler import Domain
from pacs.domains import (
    load_scenario,
    make_domain,
    override,
    planning_defaults,
    spec_of,
)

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


def _set_limits(args: argparse.Namespace) -> None:
    """``--memory-limit`` and ``--time-limit`` for this process and the workers it starts."""
    if getattr(args, "memory_limit", None) is not None:
        set_memory_limit(args.memory_limit)
    if getattr(args, "time_limit", None) is not None:
        set_time_limit(args.time_limit)
    # A malformed $PACS_TIME_LIMIT or $PACS_MEMORY_LIMIT is one line and exit 2 in every
    # command, before any work (not a planner failure in a live run's worker).
    time_limit()
    memory_limit()


def _scenario(args: argparse.Namespace) -> Any:
    """The scenario of ``--scenario`` with the options about the world, validated."""
    _set_limits(args)
    s = override(
        load_scenario(args.scenario),
        p0=getattr(args, "p0", None),
        improvement=getattr(args, "improvement", None),
        speed=getattr(args, "speed", None),
        robot=getattr(args, "robot_model", None),
    )
    _planning(s, args)  # the planning options are checked with the scenario, before any work
    return s


def _planning_options(s: Any, args: argparse.Namespace) -> dict[str, bool | int | None]:
    """The command's planning options that set something (``None``: the scenario's default)."""
    workers = getattr(args, "planner_workers", None)
    if workers is not None and not spec_of(s).threads:
        raise UsageError(f"--planner-workers: the {spec_of(s).name} world's planner has none")
    return {
        "workers": workers,
        "share_searches": True if getattr(args, "share_searches", False) else None,
        "prune_by_bound": True if getattr(args, "prune_by_bound", False) else None,
    }


def _planning(s: Any, args: argparse.Namespace, clock: str | None = None) -> PlanningConfig:
    """The run's planning configuration: the scenario file's defaults with the options.

    ``clock`` (default: ``--clock``, else the defaults') and ``--node-time`` set the
    planning clock; ``--planner-workers``, ``--share-searches`` and
    ``--prune-by-bound`` how the planner searches.
    """
    return planning_defaults(s).with_options(
        clock=clock or getattr(args, "clock", None),
        node_time=getattr(args, "node_time", None),
        **_planning_options(s, args),
    )


def _fixed_truth(s: Any, args: argparse.Namespace) -> Any:
    """The truth ``--width`` or ``--truth KEY=VALUE …`` fixes (``None``: drawn), checked."""
    if args.width is not None:
        return args.width
    if not args.truth:
        return None
    return truth_from(s, key_values(args.truth, "--truth"))


def key_values(items: list[str], option: str) -> dict[str, Any]:
    """``KEY=VALUE`` arguments of ``option`` as a mapping (VALUE in JSON, else the text).

    Raises:
        UsageError: an item without ``=`` or a key given twice (one line).
    """
    fields: dict[str, Any] = {}
    for item in items:
        key, sep, text = item.partition("=")
        if not sep or not key:
            raise UsageError(f"{option} takes KEY=VALUE, got {item!r:.60}")
        if key in fields:
            raise UsageError(f"{option} {key!r:.40} is given twice")
        try:
            fields[key] = json.loads(text)
        except (ValueError, RecursionError):  # not JSON: the text itself
            fields[key] = text
    return fields


def _domain(s: Any, args: argparse.Namespace, clock: str | None = None) -> Domain[Any, Any, Any]:
    """The scenario's domain with the run's planning configuration and ``--model``.

    The model is read and checked here, before any trial.
    """
    model = getattr(args, "model", None)
    domain = make_domain(s, _planning(s, args, clock), model=model)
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
