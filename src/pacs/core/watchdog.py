"""A planning step that outlives the time limit ends the run: nothing hangs for ever.

:func:`pacs.core.budget.check_step` refuses a step whose *predicted* time is
beyond the time limit; a step can still run longer than predicted (a
plug-in's ``iterate`` that never returns, a count that was wrong). Every step
runs inside :func:`watched`: one watchdog thread per process keeps each
watched thread's deadline (the step's start plus the time limit plus
:data:`SLACK`, wall clock) and, when one passes,

1. raises :class:`StepOverran` in the step's thread (at its next Python
   instruction; the step ends with one line, exit 2 in the CLI, and a live
   robot is stopped and its trace written as for any error);
2. if the step is still running :data:`GRACE` seconds later (it swallowed the
   exception, or waits inside compiled code), writes that line on standard
   error and ends the process with exit status 2 (``os._exit``: there is no
   other way to stop a thread that does not return).

Entering and leaving a watched section costs a lock and a dictionary entry,
about a microsecond, so the thousands of steps of planning while acting pay
nothing noticeable.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import sys
import threading
import time
from collections.abc import Callable, Iterator

from pacs.core.errors import exception_chain

#: Seconds a step has to end after :class:`StepOverran` was raised in it.
GRACE = 2.0
#: Seconds past the limit before a step is stopped: a step whose predicted time is
#: over the limit is refused first, by the planner's own check, with its size.
SLACK = 0.1


class StepOverran(BaseException):
    """A planning step ran past the time limit (one-line message).

    A :class:`BaseException`, as :class:`KeyboardInterrupt` is, so that a
    plug-in's ``except Exception`` does not swallow it.
    """

    def __init__(self, message: str = "a planning step ran past the time limit") -> None:
        super().__init__(message)


_cond = threading.Condition()
#: Watched thread id → (deadline (monotonic s), the step, its limit (s), raised already).
_due: dict[int, tuple[float, str, float, bool]] = {}
_thread: threading.Thread | None = None


@contextlib.contextmanager
def watched(what: str, limit: Callable[[], float]) -> Iterator[None]:
    """Run the body under a wall-clock deadline of ``limit()`` seconds from now.

    A section inside another of the same thread keeps the outer deadline.

    Args:
        what: the step, for the message (e.g. ``"iteration"``).
        limit: the time limit (s), read when the section starts.

    Raises:
        StepOverran: the body ran past the deadline.
    """
    tid = threading.get_ident()
    with _cond:
        outer = tid in _due
        if not outer:
            seconds = limit()
            _due[tid] = (time.monotonic() + seconds + SLACK, what, seconds, False)
            _start()
            _cond.notify()
    if outer:
        yield
        return
    try:
        yield
    except BaseException as exc:
        # Raised inside a call from compiled code, it may come back wrapped (a
        # SystemError "returned a result with an exception set" caused by it).
        if _overran(exc):
            raise StepOverran(_message(what, seconds)) from None
        raise
    finally:
        with _cond:
            _due.pop(tid, None)


def _message(what: str, seconds: float) -> str:
    """The one line of a step that ran past its limit (written only then: not per step)."""
    return (
        f"a planning {what} ran for more than the time limit {seconds:g} s "
        f"(raise it with --time-limit or PACS_TIME_LIMIT)"
    )


def _overran(exc: BaseException) -> bool:
    """Whether ``exc`` is, or came from, a :class:`StepOverran`."""
    return any(isinstance(e, StepOverran) for e in exception_chain(exc))


def _start() -> None:
    global _thread
    if _thread is None or not _thread.is_alive():
        _thread = threading.Thread(target=_watch, name="pacs-watchdog", daemon=True)
        _thread.start()


def _raise_in(tid: int) -> None:
    ctypes.pythonapi.PyThreadState_SetAsyncExc(ctypes.c_ulong(tid), ctypes.py_object(StepOverran))


def _watch() -> None:
    with _cond:
        while True:
            now = time.monotonic()
            for tid, (deadline, what, seconds, raised) in list(_due.items()):
                if deadline > now:
                    continue
                if not raised:
                    _due[tid] = (now + GRACE, what, seconds, True)
                    _raise_in(tid)
                else:  # it did not stop: end the process, saying why
                    message = _message(what, seconds)
                    sys.stderr.write(f"pacs: {message}; the step did not stop, so pacs exits\n")
                    sys.stderr.flush()
                    os._exit(2)
            wait = min((entry[0] for entry in _due.values()), default=now + 3600.0) - now
            _cond.wait(max(wait, 0.0))
