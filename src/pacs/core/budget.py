"""The planning-step budget: refuse a step that would exceed the memory or the time limit.

A planning step — an initial FSS computation or one refinement iteration —
searches a number of nodes that a domain's planner can count exactly before it
searches them (model §5, doors spec §12). :func:`check_step` compares what the
step would cost with two limits *before anything is allocated*:

* memory: ``resident + N·b ≤ memory_limit``, with ``N`` the step's nodes, ``b``
  the domain's bytes per node searched (an upper estimate the domain states and
  measures) and ``resident`` the process's resident memory now;
* time: ``N / r ≤ time_limit``, with ``r`` the search rate measured so far in
  this process (:class:`SearchRate`; :data:`DEFAULT_RATE` before any
  measurement).

A step that does not fit raises :class:`~pacs.core.resources.ResourceLimitError`
(one line, exit 2 in the CLI). The check reads the machine (resident memory,
measured rate) but changes no decision of a step that runs: traces are those of
an unbounded planner.
"""

from __future__ import annotations

import contextlib
import math
import os
from collections.abc import Callable, Iterator
from dataclasses import dataclass

from pacs.core.resources import (
    MEMORY_LIMIT_ENV,
    ResourceLimitError,
    export_limit,
    format_bytes,
    limit_from,
    memory_limit,
)

#: Default bound on one planning step's predicted time (s); raise it with
#: ``--time-limit`` or the environment variable ``PACS_TIME_LIMIT``.
DEFAULT_TIME_LIMIT = 3600.0
TIME_LIMIT_ENV = "PACS_TIME_LIMIT"
#: Search rate assumed before any has been measured (nodes/s): below what one core
#: of a 2020s laptop does with the compiled kernels, so the first step is not
#: under-estimated.
DEFAULT_RATE = 1e5
#: Searches shorter than this many nodes do not change the measured rate.
MIN_RATE_NODES = 10_000

_time_limit: float | None = None
#: Called with (step, nodes, predicted seconds, rate) for every step that passes the
#: check (:func:`set_announcer`): how the command line says what a long step costs.
Announcer = Callable[[str, int, float, float], None]
_announcer: Announcer | None = None


def parse_seconds(text: str) -> float:
    """A positive finite number of seconds (at most a year).

    Raises:
        ValueError: not such a number.
    """
    try:
        value = float(text)
    except (ValueError, OverflowError):
        raise ValueError(f"not a number of seconds: {text!r}") from None
    if not (math.isfinite(value) and 0 < value <= 365 * 86400):
        raise ValueError(f"must be a positive number of seconds (at most a year), got {text!r}")
    return value


def time_limit() -> float:
    """The bound (s) on one planning step's predicted time (set, environment, or default)."""
    return limit_from(_time_limit, TIME_LIMIT_ENV, parse_seconds, DEFAULT_TIME_LIMIT)


def set_announcer(announce: Announcer | None) -> None:
    """Call ``announce(step, nodes, seconds, rate)`` before each step that will run."""
    global _announcer
    _announcer = announce


def set_time_limit(limit: float | None) -> None:
    """Set the bound (s) for this process and the processes it starts; ``None`` resets."""
    global _time_limit
    _time_limit = limit
    export_limit(TIME_LIMIT_ENV, None if limit is None else repr(limit))


def resident_bytes() -> int:
    """The process's resident memory now (bytes; 0 where ``/proc`` is not there)."""
    try:
        with open("/proc/self/statm", encoding="ascii") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, IndexError):
        return 0


@dataclass
class SearchRate:
    """The search rate measured in this process (nodes/s).

    Only searches of at least :data:`MIN_RATE_NODES` count (shorter ones are
    dominated by fixed costs).
    """

    nodes: int = 0
    seconds: float = 0.0

    def add(self, nodes: int, seconds: float) -> None:
        """Count a search of ``nodes`` that took ``seconds`` (wall clock)."""
        if nodes >= MIN_RATE_NODES and seconds > 0.0:
            self.nodes += nodes
            self.seconds += seconds

    def rate(self) -> float:
        """Nodes per second, :data:`DEFAULT_RATE` before any measurement."""
        return self.nodes / self.seconds if self.seconds > 0.0 else DEFAULT_RATE


_fixed_work = 0


@contextlib.contextmanager
def fixed_work() -> Iterator[None]:
    """Inside, planning steps are checked against the memory limit only.

    For work of a fixed, small size whatever the input: the warm-up that loads the
    compiled kernels runs planning steps on a built-in scenario, and must neither
    be refused by a ``--time-limit`` meant for the run nor be announced as the run's.
    """
    global _fixed_work
    _fixed_work += 1
    try:
        yield
    finally:
        _fixed_work -= 1


def check_step(what: str, nodes: int, bytes_per_node: float, rate: float) -> None:
    """Refuse a planning step of ``nodes`` that would exceed the memory or the time limit.

    Args:
        what: the step, for the message (e.g. ``"iteration"``).
        nodes: nodes the step will search (exact count).
        bytes_per_node: the domain's upper estimate of memory per node searched (B).
        rate: search rate to predict the step's time with (nodes/s).

    Raises:
        ResourceLimitError: one line naming the step, its size and the limit.
    """
    need = nodes * bytes_per_node
    limit = memory_limit()
    resident = resident_bytes()
    if resident + need > limit:
        raise ResourceLimitError(
            f"the planner's {what} would search {nodes:,} nodes, about {format_bytes(need)} "
            f"on top of {format_bytes(resident)} in use, more than the memory limit "
            f"{format_bytes(limit)} (raise it with --memory-limit or {MEMORY_LIMIT_ENV})"
        )
    if _fixed_work:  # the warm-up's fixed, tiny steps: memory-checked, never timed or announced
        return
    seconds = nodes / rate
    budget = time_limit()
    if seconds > budget:
        raise ResourceLimitError(
            f"the planner's {what} would search {nodes:,} nodes, about {seconds:.3g} s at "
            f"{rate:.3g} nodes/s, more than the time limit {budget:g} s (raise it with "
            f"--time-limit or {TIME_LIMIT_ENV})"
        )
    if _announcer is not None:
        _announcer(what, nodes, seconds, rate)


__all__ = [
    "DEFAULT_RATE",
    "DEFAULT_TIME_LIMIT",
    "TIME_LIMIT_ENV",
    "SearchRate",
    "check_step",
    "fixed_work",
    "parse_seconds",
    "resident_bytes",
    "set_announcer",
    "set_time_limit",
    "time_limit",
]
