"""Local worker processes that die with their parent, stop at once and log through it.

* :class:`WorkerPool` — a ``spawn`` process pool whose workers ask the kernel
  to kill them when the parent dies (``prctl(PR_SET_PDEATHSIG)`` on Linux) and
  watch the parent's pid as a portable fallback; once the workers are gone the
  multiprocessing resource tracker sees its pipe close and exits too. Workers
  ignore SIGINT and SIGHUP (the parent decides) and send their log records to
  the parent, which hands them to its own loggers: ``pacs -v`` shows them.
* :func:`stop_on_signals` — SIGINT, SIGTERM and SIGHUP raise :class:`Stopped`
  in the main thread, so a run stops at once and can say so in one line.
"""

from __future__ import annotations

import contextlib
import ctypes
import logging
import logging.handlers
import multiprocessing as mp
import os
import queue
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator
from concurrent.futures import Future, ProcessPoolExecutor
from typing import Any

log = logging.getLogger(__name__)

#: How often a worker checks that its parent is alive (s), where prctl is missing.
WATCHDOG_PERIOD = 0.5
_PR_SET_PDEATHSIG = 1
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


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
def stop_on_signals() -> Iterator[None]:
    """Within the block, SIGINT, SIGTERM and SIGHUP raise :class:`Stopped` (main thread)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum: int, frame: Any) -> None:
        raise Stopped(signum)

    old = {s: signal.signal(s, handler) for s in STOP_SIGNALS}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def die_with_parent(parent_pid: int) -> None:
    """Make this process end when ``parent_pid`` (its parent) ends, even by SIGKILL."""
    if sys.platform.startswith("linux"):
        with contextlib.suppress(OSError, AttributeError):
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    if os.getppid() != parent_pid:  # the parent died before the request took effect
        os._exit(1)

    def watch() -> None:
        while True:
            time.sleep(WATCHDOG_PERIOD)
            if os.getppid() != parent_pid:
                os._exit(1)

    threading.Thread(target=watch, name="pacs-parent-watchdog", daemon=True).start()


def _init_worker(parent_pid: int, levels: dict[str, int], records: Any) -> None:
    die_with_parent(parent_pid)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGHUP, signal.SIG_IGN)
    root = logging.getLogger()
    for h in list(root.handlers):
        root.removeHandler(h)
    root.addHandler(logging.handlers.QueueHandler(records))
    for name, level in levels.items():
        logging.getLogger(name or None).setLevel(level)


class _LogRelay:
    """A thread handing worker log records to the parent's loggers."""

    def __init__(self, records: Any) -> None:
        self.records = records
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="pacs-log-relay", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                rec = self.records.get(timeout=0.1)
            except queue.Empty:
                continue
            except (OSError, EOFError, ValueError):
                return
            logging.getLogger(rec.name).handle(rec)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=1.0)


class WorkerPool:
    """``workers`` spawned processes for :meth:`submit` (use as a context manager).

    Leaving the block normally waits for the workers; leaving it by an
    exception (a signal, an error) kills them at once.
    """

    def __init__(self, workers: int) -> None:
        ctx = mp.get_context("spawn")
        self._records = ctx.Queue()
        levels = {
            "": logging.getLogger().level,
            "pacs": logging.getLogger("pacs").getEffectiveLevel(),
        }
        self._executor = ProcessPoolExecutor(
            max_workers=workers,
            mp_context=ctx,
            initializer=_init_worker,
            initargs=(os.getpid(), levels, self._records),
        )
        self._relay = _LogRelay(self._records)
        self.workers = workers

    def submit(self, fn: Callable[..., Any], *args: Any) -> Future[Any]:
        return self._executor.submit(fn, *args)

    def __enter__(self) -> WorkerPool:
        return self

    def __exit__(self, exc_type: object, exc: object, tb: object) -> None:
        if exc_type is None:
            self._executor.shutdown(wait=True)
        else:
            self.kill()
        self._relay.close()
        self._records.close()
        self._records.cancel_join_thread()

    def kill(self) -> None:
        """Cancel what has not started and kill every worker now."""
        self._executor.shutdown(wait=False, cancel_futures=True)
        procs = list((getattr(self._executor, "_processes", None) or {}).values())
        if hasattr(self._executor, "kill_workers"):  # Python 3.14
            self._executor.kill_workers()
        for p in procs:
            with contextlib.suppress(OSError, AttributeError):
                p.kill()
        for p in procs:
            p.join(timeout=1.0)
