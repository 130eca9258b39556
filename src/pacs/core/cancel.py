"""Cancelling a planning step from outside it: cooperative checkpoints (model §9).

A planning step can be asked to stop part-way — planning while acting's step
still running when the action ends. The scheduler runs the step inside
:func:`scope`; a planner calls :func:`checkpoint` now and then between pieces
of its work (a few milliseconds apart at most: between its kernels' calls, or
every few hundred nodes), which raises :class:`StepCancelled` once the scope's
``stop`` says so. A planner that never calls it still works: its step then
runs to its end, and the scheduler abandons it all the same. A cancelled step
leaves its planner half-way through, so the scheduler drops that planner.

The scope is a context variable, so each thread (the live executor's worker,
a worker left finishing an abandoned step) sees its own.
"""

from __future__ import annotations

import contextlib
import contextvars
from collections.abc import Callable, Iterator

_STOP: contextvars.ContextVar[Callable[[], bool] | None] = contextvars.ContextVar(
    "pacs_step_stop", default=None
)


class StepCancelled(Exception):
    """The planning step in progress was cancelled at a :func:`checkpoint`."""


@contextlib.contextmanager
def scope(stop: Callable[[], bool]) -> Iterator[None]:
    """Run a planning step that stops at its next :func:`checkpoint` once ``stop()`` is true."""
    token = _STOP.set(stop)
    try:
        yield
    finally:
        _STOP.reset(token)


def checkpoint() -> None:
    """Called by planners between pieces of a step: raise if the step is cancelled.

    Raises:
        StepCancelled: the enclosing :func:`scope`'s ``stop()`` is true.
    """
    stop = _STOP.get()
    if stop is not None and stop():
        raise StepCancelled
