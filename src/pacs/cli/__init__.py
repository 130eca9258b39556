"""The ``pacs`` command line (thin shell over the library).

Every user error — bad option, malformed scenario, impossible geometry — ends
with one line on standard error, ``pacs COMMAND: what is wrong``, and exit
status 2. A standard output closed before ``pacs`` writes to it ends quietly
with exit status 141 (128 + SIGPIPE, as a Unix filter killed by SIGPIPE), every
file already written: ``pacs run --trace t.jsonl | true; echo ${PIPESTATUS[0]}``
prints 141 (``| head -1`` instead exits 0 when the whole output fits in the
pipe's buffer, 64 KiB on Linux: it is written before ``head`` leaves). ``pacs live``
stopped by SIGINT, SIGTERM or SIGHUP stops the robot, writes the trace and
exits 130, 143 or 129 (128 + the signal's number); a ``pacs live --robot irsim``
run whose robot touches a wall, or strays from a planning step's segment beyond
the tolerance, writes the trace and exits 1. An exception raised in a plug-in's
code (or a value from a plug-in that pacs cannot use) ends the command with one
line naming the plug-in and what failed, and exit status 3; ``-v`` adds the
traceback (:mod:`pacs.core.plugins`).
"""

from __future__ import annotations

import argparse
import logging
import os
import re
import signal
import sys
import traceback
from collections.abc import Callable, Sequence

from pacs.cli.common import UsageError, _announcer
from pacs.cli.parser import build_parser
from pacs.core import plugins
from pacs.core.budget import set_announcer
from pacs.core.estimators import ModelError
from pacs.core.resources import ScenarioError
from pacs.core.stops import Stopped, stop_on_signals
from pacs.core.strict import RuleBroken
from pacs.core.watchdog import StepOverran
from pacs.experiments.run import ExperimentError

__all__ = ["UsageError", "build_parser", "error_line", "main"]

log = logging.getLogger("pacs")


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
    verbose = False
    try:
        args, extra = parser.parse_known_args(argv)
        where = _command(args)
        if extra:  # named after the command they were given to
            raise UsageError(f"unrecognized arguments: {' '.join(extra)}")
        verbose = bool(args.verbose)
        _configure_logging(verbose)
        func: Callable[[argparse.Namespace], int] | None = getattr(args, "func", None)
        if func is None:
            return _missing_command(parser, args)
        # Long work speaks: the one-process commands say what a long planning step costs.
        set_announcer(_announcer(where) if args.command in ("plan", "run") else None)
        try:
            with stop_on_signals():  # pacs live sets its own inside (they stop the robot)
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
    except (
        UsageError,
        ScenarioError,
        ModelError,
        ExperimentError,
        RuleBroken,
        StepOverran,
        OSError,
    ) as exc:
        # OSError: e.g. a disk full while writing results
        print(error_line(exc, where), file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{where}: interrupted", file=sys.stderr)
        return 130
    except Stopped as stop:  # every finally has run: no temporary file is left
        said = "interrupted" if stop.signum == signal.SIGINT else f"stopped by {stop.name}"
        print(f"{where}: {said}", file=sys.stderr)
        return stop.exit_status
    except Exception as exc:  # a plug-in's fault is said in one line; pacs's own is a bug
        line = plugins.blame(exc)
        if line is None:
            raise
        if verbose:
            traceback.print_exception(exc, file=sys.stderr)
        print(f"{where}: {line}", file=sys.stderr)
        return plugins.PLUGIN_FAULT


if __name__ == "__main__":
    raise SystemExit(main())
