"""Third-party plug-ins: loaded within bounds, and their faults told apart from pacs's own.

A plug-in is an entry point of an installed distribution (a domain under
``pacs.domains``). Loading one runs third-party code at import, so
:func:`load_entry_point` bounds it: it runs in a thread given
:data:`LOAD_SECONDS`, what it writes on standard output is caught, and an
exception, a ``sys.exit``, a write to standard output or a hang leaves the
plug-in out with one warning line, so that no plug-in can stop pacs's own
commands.

Once loaded, the plug-in's modules (its distribution's top-level packages)
are remembered: :func:`blame` turns an exception raised in them later into one
line naming the plug-in and the function that failed::

    plug-in domain 'faulty' failed in FaultyPlanner.iterate: RuntimeError: exploded

and, when no frame of the plug-in is in the traceback but a plug-in domain is
in use (it returned something pacs could not use, e.g. ``None`` for a
cost), one line saying so. An exception of pacs's own code with no plug-in in
use is not blamed (``None``): it is a bug of pacs, shown with its traceback.
"""

from __future__ import annotations

import contextlib
import io
import logging
import os
import threading
import traceback
from collections.abc import Callable
from dataclasses import dataclass
from importlib.metadata import EntryPoint, entry_points
from pathlib import Path
from types import TracebackType

from pacs.core.errors import exception_chain
from pacs.core.resources import first_line, typed_line

log = logging.getLogger(__name__)

#: Seconds a plug-in's import may take before it is left out.
LOAD_SECONDS = 5.0
#: Exit status of a command ended by a plug-in's fault (2: a user error; 1: a run's failure).
PLUGIN_FAULT = 3


@dataclass(frozen=True, slots=True)
class Plugin:
    """A loaded plug-in.

    Attributes:
        kind: what it provides (``domain``).
        name: its entry point's name.
        modules: its distribution's top-level module names.
    """

    kind: str
    name: str
    modules: frozenset[str]


#: Top-level module name → the plug-in it belongs to.
_BY_MODULE: dict[str, Plugin] = {}
#: Plug-ins in use in this process (e.g. the domain of the scenario being run), latest last.
_IN_USE: list[Plugin] = []


def _top_level(ep: EntryPoint) -> frozenset[str]:
    """The top-level modules of ``ep``'s distribution (at least the entry point's own)."""
    names = {ep.module.partition(".")[0]}
    dist = ep.dist
    if dist is not None:
        listed = dist.read_text("top_level.txt")
        if listed:
            names |= {line.strip() for line in listed.splitlines() if line.strip()}
        for f in dist.files or ():
            parts = f.parts
            if len(parts) == 1 and parts[0].endswith(".py"):
                names.add(parts[0][:-3])
            elif len(parts) > 1 and parts[-1] == "__init__.py" and len(parts) == 2:
                names.add(parts[0])
    return frozenset(n for n in names if n and n.isidentifier() and n != "pacs")


def load_entry_point(ep: EntryPoint, kind: str, seconds: float = LOAD_SECONDS) -> object | None:
    """``ep.load()`` within bounds, or ``None`` after one warning saying why it is left out.

    Args:
        ep: the entry point.
        kind: what it provides, for messages (``domain``).
        seconds: how long its import may take.
    """
    box: dict[str, object] = {}
    out = io.StringIO()

    def target() -> None:
        try:
            box["object"] = ep.load()
        except BaseException as exc:  # SystemExit and KeyboardInterrupt at import too
            box["error"] = exc

    thread = threading.Thread(target=target, name=f"pacs-load-{ep.name}", daemon=True)
    with contextlib.redirect_stdout(out):
        thread.start()
        thread.join(seconds)
    why = None
    if thread.is_alive():
        why = f"its import did not finish within {seconds:g} s"
    elif "error" in box:
        err = box["error"]
        assert isinstance(err, BaseException)
        why = typed_line(err)
    elif out.getvalue():
        why = "it writes to standard output when imported"
    if why is not None:
        log.warning("pacs: %s plug-in %r left out: %s", kind, ep.name, why)
        return None
    plugin = Plugin(kind, ep.name, _top_level(ep))
    for module in plugin.modules:
        _BY_MODULE.setdefault(module, plugin)
    return box["object"]


def load_group(group: str, kind: str, register: Callable[[EntryPoint, object], str]) -> list[str]:
    """Load every entry point of ``group`` (:func:`load_entry_point`) and register it.

    Args:
        group: the entry-point group (``pacs.domains``, ``pacs.robots``).
        kind: what its plug-ins provide, for messages.
        register: ``register(ep, obj)`` checks and registers a loaded object,
            returning the name registered; any exception leaves the plug-in out
            with one warning.

    Returns:
        The names registered.
    """
    added = []
    for ep in entry_points(group=group):
        obj = load_entry_point(ep, kind)
        if obj is None:
            continue
        try:
            added.append(register(ep, obj))
        except Exception as exc:  # any failure of third-party code: warn and go on
            log.warning("pacs: %s plug-in %r left out: %s", kind, ep.name, typed_line(exc))
    return added


def known(kind: str, name: str) -> Plugin | None:
    """The loaded plug-in ``name`` of ``kind``, if there is one."""
    return next((p for p in _BY_MODULE.values() if p.kind == kind and p.name == name), None)


def in_use(kind: str, name: str) -> None:
    """Note that the plug-in ``name`` of ``kind`` is in use (no-op for pacs's own)."""
    plugin = known(kind, name)
    if plugin is not None and plugin not in _IN_USE:
        _IN_USE.append(plugin)


def _frames(exc: BaseException) -> list[TracebackType]:
    """The traceback entries of ``exc`` and of the exceptions it came from, outermost first."""
    seen: list[TracebackType] = []
    for e in exception_chain(exc):
        tb = e.__traceback__
        while tb is not None:
            seen.append(tb)
            tb = tb.tb_next
    return seen


#: pacs's own package directory: frames of files under it are pacs's.
_PACS = Path(__file__).resolve().parents[1]
#: The standard library's directory: its frames are nobody's in particular.
_STDLIB = Path(os.__file__).resolve().parent


def _first_call_out(exc: BaseException) -> str | None:
    """The function pacs called last outside itself and the standard library, if any.

    For a plug-in whose distribution does not list its modules (no ``RECORD``, no
    ``top_level.txt``), the first frame outside pacs after a frame of pacs, seen
    from the innermost one, is taken as the plug-in's.
    """
    frames = _frames(exc)
    for inner, outer in zip(reversed(frames[1:]), reversed(frames[:-1]), strict=True):
        mine = Path(inner.tb_frame.f_code.co_filename).resolve()
        theirs = Path(outer.tb_frame.f_code.co_filename).resolve()
        if _PACS in theirs.parents and _PACS not in mine.parents and _STDLIB not in mine.parents:
            code = inner.tb_frame.f_code
            return getattr(code, "co_qualname", code.co_name)
    return None


def blame(exc: BaseException) -> str | None:
    """One line blaming a plug-in for ``exc``, or ``None`` if no plug-in is to blame."""
    plugin: Plugin | None = None
    where: str | None = None
    for tb in _frames(exc):
        frame = tb.tb_frame
        plugin = _BY_MODULE.get(str(frame.f_globals.get("__name__", "")).partition(".")[0])
        if plugin is not None:
            where = getattr(frame.f_code, "co_qualname", frame.f_code.co_name)
            break
    if plugin is None and _IN_USE:
        # a module the distribution did not list as its own, or a value pacs cannot use
        plugin, where = _IN_USE[-1], _first_call_out(exc)
    if plugin is None:
        return None
    if where is not None:
        return f"plug-in {plugin.kind} {plugin.name!r} failed in {where}: {typed_line(exc)}"
    last = traceback.extract_tb(exc.__traceback__)[-1:] if exc.__traceback__ else []
    at = f" in {last[0].name}" if last else ""
    return (
        f"plug-in {plugin.kind} {plugin.name!r} gave pacs something it cannot use "
        f"({type(exc).__name__}{at}: {first_line(exc)}); --strict names the rule broken"
    )
