"""Local worker processes that die with their parent, stop at once and log through it.

* :class:`WorkerPool` — ``spawn`` worker processes, one pipe each, whose
  workers ask the kernel to kill them when the parent dies
  (``prctl(PR_SET_PDEATHSIG)`` on Linux) and watch the parent's pid as a
  portable fallback. The pool uses no semaphore, so no multiprocessing
  resource tracker is started to outlive anyone. Workers ignore SIGINT and
  SIGHUP (the parent decides) and send their log records to the parent, which
  hands them to its own loggers at its levels: ``pacs -v`` shows them.
The signals that stop a run are :mod:`pacs.core.stops`'.
"""

from __future__ import annotations

import contextlib
import ctypes
import logging
import logging.handlers
import multiprocessing as mp
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Hashable, Iterable, Iterator
from dataclasses import dataclass
from multiprocessing.connection import Connection, wait
from typing import Any

from pacs.core.stops import STOP_SIGNALS

log = logging.getLogger(__name__)

#: How often a worker checks that its parent is alive (s), where prctl is missing.
WATCHDOG_PERIOD = 0.5
_PR_SET_PDEATHSIG = 1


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


class _Sender:
    """Sends messages to the parent over the worker's pipe, one thread at a time."""

    def __init__(self, conn: Connection) -> None:
        self.conn = conn
        self._lock = threading.Lock()

    def send(self, kind: str, payload: Any) -> None:
        with self._lock:
            self.conn.send((kind, payload))

    def put_nowait(self, record: logging.LogRecord) -> None:  # for QueueHandler
        self.send("log", record)


def _worker_main(conn: Connection, parent_pid: int, levels: dict[str, int]) -> None:
    """A worker: run ``fn(*args)`` for each task received, streaming what it yields."""
    die_with_parent(parent_pid)
    for sig in STOP_SIGNALS:  # the parent decides when to stop (it kills with SIGKILL)
        if sig != signal.SIGTERM:
            signal.signal(sig, signal.SIG_IGN)
    out = _Sender(conn)
    root = logging.getLogger()
    for h in list(root.handlers):
        root.removeHandler(h)
    root.addHandler(logging.handlers.QueueHandler(out))  # type: ignore[arg-type]
    for name, level in levels.items():
        logging.getLogger(name or None).setLevel(level)
    while True:
        try:
            task = conn.recv()
        except (EOFError, OSError):
            return
        if task is None:
            return
        fn, args = task
        try:
            for item in fn(*args):
                out.send("item", item)
        except Exception as exc:
            out.send("error", f"{type(exc).__name__}: {exc}")
        else:
            out.send("done", None)


def _pick(
    todo: list[tuple[Any, ...]],
    key: Callable[[tuple[Any, ...]], Hashable] | None,
    mine: Hashable,
    taken: set[Hashable],
) -> int:
    """Index of the task a free worker takes (see :meth:`WorkerPool.run`)."""
    if key is None:
        return 0
    free = None
    for i, task in enumerate(todo):
        k = key(task)
        if k == mine:
            return i
        if free is None and k not in taken:
            free = i
    return free if free is not None else 0


class WorkerDied(RuntimeError):
    """A worker process ended while it had work (killed, out of memory, or failed)."""


@dataclass(slots=True)
class _Worker:
    process: Any
    conn: Connection


class WorkerPool:
    """``workers`` spawned processes running tasks (use as a context manager).

    Unlike :class:`concurrent.futures.ProcessPoolExecutor`, it can be stopped
    at once: :meth:`kill` (or leaving the block by an exception) kills the
    workers, and nothing (no manager thread, no queue feeder) is left to wait
    for. Each worker streams what its task yields, and :meth:`kill` returns
    what was sent but not yet read, so a stopped run keeps everything a
    worker finished.

    Args:
        workers: processes to start.
    """

    def __init__(self, workers: int) -> None:
        ctx = mp.get_context("spawn")
        pacs_level = logging.getLogger("pacs").getEffectiveLevel()
        levels = {"": logging.getLogger().level, "pacs": pacs_level}
        self._workers: list[_Worker] = []
        try:
            for _ in range(workers):
                mine, theirs = ctx.Pipe()
                proc = ctx.Process(
                    target=_worker_main, args=(theirs, os.getpid(), levels), daemon=True
                )
                proc.start()
                theirs.close()
                self._workers.append(_Worker(proc, mine))
        except BaseException:
            self.kill()
            raise

    def __enter__(self) -> WorkerPool:
        return self

    def __exit__(self, exc_type: object, exc: object, tb: object) -> None:
        if exc_type is None:
            self.close()
        else:
            self.kill()

    def run(
        self,
        fn: Callable[..., Iterable[Any]],
        tasks: Iterable[tuple[Any, ...]],
        key: Callable[[tuple[Any, ...]], Hashable] | None = None,
    ) -> Iterator[Any]:
        """Run ``fn(*task)`` for every task; yield the items as they come, from any worker.

        Args:
            fn: a module-level function (sent by name) returning an iterable.
            tasks: argument tuples.
            key: tasks of one key share a worker's warm state: a worker takes the
                next task of its last key, else of a key nobody works on, else any.

        Raises:
            WorkerDied: a worker ended or its task raised (the message says which).
        """
        todo = list(tasks)
        idle = list(self._workers)
        busy: dict[Connection, _Worker] = {}
        last: dict[Connection, Hashable] = {}
        while todo or busy:
            while idle and todo:
                w = idle.pop()
                task = todo.pop(_pick(todo, key, last.get(w.conn), {last.get(c) for c in busy}))
                if key is not None:
                    last[w.conn] = key(task)
                try:
                    w.conn.send((fn, task))
                except OSError:
                    raise WorkerDied(
                        f"a worker process died (exit status {w.process.exitcode})"
                    ) from None
                busy[w.conn] = w
            sentinels = {w.process.sentinel: w for w in busy.values()}
            for ready in wait([*busy, *sentinels]):
                if ready in sentinels:
                    w = sentinels[ready]
                    raise WorkerDied(f"a worker process died (exit status {w.process.exitcode})")
                if ready not in busy:
                    continue
                try:
                    kind, payload = ready.recv()
                except (EOFError, OSError):
                    continue  # its sentinel tells why
                if kind == "item":
                    yield payload
                elif kind == "log":
                    logging.getLogger(payload.name).handle(payload)
                elif kind == "done":
                    idle.append(busy.pop(ready))
                else:
                    raise WorkerDied(f"a worker failed: {payload}")

    def _drain(self, w: _Worker) -> Iterator[Any]:
        """The items a dead worker sent before it died."""
        while True:
            try:
                if not w.conn.poll():
                    return
                kind, payload = w.conn.recv()
            except (EOFError, OSError):
                return
            if kind == "item":
                yield payload

    def close(self) -> None:
        """Ask every worker to finish, wait for them (briefly), kill any left."""
        for w in self._workers:
            with contextlib.suppress(OSError):
                w.conn.send(None)
        deadline = time.monotonic() + 5.0
        for w in self._workers:
            w.process.join(timeout=max(0.0, deadline - time.monotonic()))
        self.kill()

    def kill(self) -> list[Any]:
        """Kill every worker now; return the items they had sent but not yet read."""
        for w in self._workers:
            with contextlib.suppress(OSError, AttributeError, ValueError):
                w.process.kill()
        items: list[Any] = []
        for w in self._workers:
            with contextlib.suppress(OSError, AttributeError, ValueError):
                w.process.join(timeout=1.0)
                items.extend(self._drain(w))  # whole messages only: a torn one ends it
                w.conn.close()
        self._workers = []
        return items
