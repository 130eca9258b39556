"""The signals that stop a run, handled one way everywhere.

SIGINT, SIGTERM and SIGHUP (:data:`STOP_SIGNALS`) stop a run; the exit
status is then 128 + the signal's number (130, 143, 129), as a shell expects.
Two ways of stopping, both for the main thread:

* :func:`stop_on_signals` — the signal raises :class:`Stopped` where the
  program stands, so every ``finally`` runs on the way out (a temporary file
  removed, a results directory unlocked, worker processes stopped); every
  command but ``pacs live`` runs inside it;
* :func:`signals_set` — the signal sets an event and is recorded, nothing is
  interrupted: a live run sees the event, stops the robot and writes its
  trace and recording to the last byte before it exits.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator
from typing import Any

#: Signals that stop a run (those this system has).
STOP_SIGNALS = tuple(
    getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, name)
)


class Stopped(BaseException):
    """The run was asked to stop by a signal (a ``BaseException``, like Ctrl-C).

    Attributes:
        signum: the signal number.
    """

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum

    @property
    def name(self) -> str:
        return signal.Signals(self.signum).name

    @property
    def exit_status(self) -> int:
        """The shell's convention: 128 + the signal number (130, 143, 129)."""
        return 128 + self.signum


@contextlib.contextmanager
def _handlers(handler: Any) -> Iterator[None]:
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = {s: signal.signal(s, handler) for s in STOP_SIGNALS}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)


@contextlib.contextmanager
def stop_on_signals() -> Iterator[None]:
    """Within the block, SIGINT, SIGTERM and SIGHUP raise :class:`Stopped` (main thread)."""

    def handler(signum: int, frame: Any) -> None:
        raise Stopped(signum)

    with _handlers(handler):
        yield


@contextlib.contextmanager
def signals_set(cancel: threading.Event) -> Iterator[list[int]]:
    """Within the block, :data:`STOP_SIGNALS` set ``cancel``; yields the signals received."""
    received: list[int] = []

    def handler(signum: int, frame: Any) -> None:
        received.append(signum)
        cancel.set()

    with _handlers(handler):
        yield received
