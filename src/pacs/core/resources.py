"""Generic resource guards: errors with one-line messages, the memory bound, bounded reads.

Every domain validates its inputs with these: a problem with a file or a value
raises :class:`ScenarioError` (one line, exit 2 in the CLI); planning that would
need more memory than :func:`memory_limit` raises :class:`ResourceLimitError`
before anything is allocated.
"""

from __future__ import annotations

import functools
import importlib.resources
import math
import numbers
import os
import tomllib
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, TypeVar

from pacs.core.watchdog import StepOverran

#: Default bound on the planner's tables (bytes); raise it with ``--memory-limit``
#: or the environment variable ``PACS_MEMORY_LIMIT`` (e.g. ``8GiB``).
DEFAULT_MEMORY_LIMIT = 4 << 30
MEMORY_LIMIT_ENV = "PACS_MEMORY_LIMIT"
#: Longest scenario name accepted (characters).
MAX_NAME = 200
#: Largest scenario file read (bytes); a scenario is a few hundred bytes.
MAX_FILE_BYTES = 1 << 20
#: Longest line of a scenario's TOML (characters; a scenario's are under 100). It bounds
#: what tomllib can be made to spend on one line: a dotted key costs it time and memory
#: quadratic in its parts (100 KB of ``a.a.a…`` took 3.6 GB), an integer literal a
#: conversion quadratic in its digits (refused past 4300 digits by Python).
MAX_LINE = 1000
#: The byte-order mark some editors put at the start of UTF-8 files (read as nothing).
BOM = "\ufeff"


class ScenarioError(ValueError):
    """A scenario file or value is invalid (one-line message)."""


class ResourceLimitError(ScenarioError):
    """Planning a scenario would need more memory than the limit (one-line message)."""


def refused_step(reason: str) -> str | None:
    """The message of a step the limits refused or stopped, from a failure's ``"Type: message"``.

    ``None`` when the failure was something else (a planner crash).
    """
    kind, _, message = reason.partition(": ")
    return message if kind in (ResourceLimitError.__name__, StepOverran.__name__) else None


def parse_bytes(text: str) -> int:
    """A byte count such as ``4GiB``, ``512MiB``, ``2e9`` or ``1000000`` (bytes).

    Raises:
        ValueError: not a positive finite size of at most 1 PiB.
    """
    units = {"kib": 1 << 10, "mib": 1 << 20, "gib": 1 << 30, "tib": 1 << 40, "b": 1}
    t = text.strip().lower()
    scale = 1
    for suffix, factor in units.items():
        if t.endswith(suffix):
            t, scale = t[: -len(suffix)].strip(), factor
            break
    try:
        value = float(t) * scale
    except (ValueError, OverflowError):
        raise ValueError(f"not a size: {text!r} (e.g. 4GiB, 512MiB, 2e9)") from None
    if not (math.isfinite(value) and 1 <= value <= 1 << 50):
        raise ValueError(f"size must be between 1 byte and 1 PiB, got {text!r}")
    return int(value)


_memory_limit: int | None = None

_T = TypeVar("_T")


def limit_from(set_value: _T | None, env: str, parse: Callable[[str], _T], default: _T) -> _T:
    """A limit: the value set in this process, else ``$env`` parsed, else ``default``.

    Raises:
        ScenarioError: ``$env`` is set to something ``parse`` refuses (one line).
    """
    if set_value is not None:
        return set_value
    text = os.environ.get(env)
    if text:
        try:
            return parse(text)
        except ValueError as exc:
            raise ScenarioError(f"{env}: {exc}") from None
    return default


def memory_limit() -> int:
    """The bound (bytes) on the planner's memory: set, from the environment, or the default."""
    return limit_from(_memory_limit, MEMORY_LIMIT_ENV, parse_bytes, DEFAULT_MEMORY_LIMIT)


def set_memory_limit(limit: int | None) -> None:
    """Set the bound (bytes) for this process and the processes it starts; ``None`` resets.

    The value is also exported as :data:`MEMORY_LIMIT_ENV` so that worker
    processes validate scenarios against the same limit.
    """
    global _memory_limit
    _memory_limit = limit
    export_limit(MEMORY_LIMIT_ENV, None if limit is None else str(limit))


def export_limit(env: str, text: str | None) -> None:
    """Export a limit set in this process to the processes it starts (``None``: unset)."""
    if text is None:
        os.environ.pop(env, None)
    else:
        os.environ[env] = text


def format_bytes(n: float) -> str:
    """``n`` bytes as a short human size (GiB/MiB/KiB)."""
    for unit, size in (("GiB", 1 << 30), ("MiB", 1 << 20), ("KiB", 1 << 10)):
        if n >= size:
            return f"{n / size:.3g} {unit}"
    return f"{n:.0f} B"


def read_bounded(path: Path, limit: int, error: type[Exception], what: str = "") -> str:
    """The UTF-8 text of ``path``, refusing more than ``limit`` bytes (``/dev/zero`` too).

    ``what`` (e.g. ``"model "``) prefixes the path in messages.

    Raises:
        error: with one line, for an unreadable, oversized or non-UTF-8 file.
    """
    try:
        with path.open("rb") as f:
            data = f.read(limit + 1)
    except OSError as exc:
        raise error(f"cannot read {what}{path}: {exc.strerror or exc}") from None
    if len(data) > limit:
        raise error(f"cannot read {what}{path}: larger than {format_bytes(limit)}")
    try:
        return data.decode("utf-8").removeprefix(BOM)  # an editor's byte-order mark
    except UnicodeDecodeError:
        raise error(f"cannot read {what}{path}: not UTF-8 text") from None


def packaged_text(package: str, file: str) -> str:
    """The UTF-8 text of ``file`` shipped in ``package`` (e.g. a built-in scenario)."""
    return importlib.resources.files(package).joinpath(file).read_text("utf-8")


def packaged_texts(package: str, files: Mapping[str, str]) -> dict[str, Callable[[], str]]:
    """Name → a loader of the text of its file in ``package`` (a domain's built-ins)."""
    return {name: functools.partial(packaged_text, package, file) for name, file in files.items()}


def names_a_file(path: Path) -> bool:
    """Whether ``path`` names something to read: a symlink loop or a dangling link too.

    (:meth:`Path.exists` is false for those; reading them reports the real reason,
    e.g. "Too many levels of symbolic links", instead of "no such file".)
    """
    return path.exists() or path.is_symlink()


def parse_toml(text: str) -> dict[str, Any]:
    """A scenario's TOML ``text`` as a table, at most :data:`MAX_FILE_BYTES` long.

    A leading byte-order mark is ignored. What parsing may cost is bounded first:
    no line may be longer than :data:`MAX_LINE` characters.

    Raises:
        ScenarioError: too long, malformed or nested too deeply (one line).
    """
    if len(text) > MAX_FILE_BYTES:
        raise ScenarioError(f"scenario text larger than {format_bytes(MAX_FILE_BYTES)}")
    text = text.removeprefix(BOM)
    long_line = _first_long_line(text)
    if long_line is not None:
        raise ScenarioError(
            f"malformed TOML: line {long_line} is longer than {MAX_LINE} characters"
        )
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"malformed TOML: {str(exc).splitlines()[0]}") from None
    except RecursionError:
        raise ScenarioError("malformed TOML: nested too deeply") from None
    except ValueError as exc:  # e.g. an integer past Python's digit limit
        raise ScenarioError(f"malformed TOML: {first_line(exc)}") from None
    except MemoryError:
        raise ScenarioError("malformed TOML: too large to parse") from None


def _first_long_line(text: str) -> int | None:
    """The number (from 1) of the first line longer than :data:`MAX_LINE`, if any.

    Lines as TOML has them (ended by a newline); linear in the text's length.
    """
    if len(text) <= MAX_LINE:
        return None
    for number, line in enumerate(text.split("\n"), 1):
        if len(line) > MAX_LINE:
            return number
    return None


def first_line(exc: BaseException, limit: int = 200) -> str:
    """The first line of ``exc``'s message, at most ``limit`` characters."""
    lines = str(exc).splitlines()
    return (lines[0] if lines else type(exc).__name__)[:limit]


def typed_line(exc: BaseException) -> str:
    """``Type: first line`` of ``exc`` (:func:`first_line`), for one-line messages."""
    return f"{type(exc).__name__}: {first_line(exc)}"


def is_number(v: Any) -> bool:
    """Whether ``v`` is a real number: Python's or NumPy's, not a bool."""
    return isinstance(v, numbers.Real) and not isinstance(v, bool)


def finite_number(where: str, value: Any) -> float:
    """``value`` as a finite float, or a one-line :class:`ScenarioError` naming ``where``.

    Booleans are not numbers; an integer too large for a float is refused.
    """
    if not is_number(value):
        raise ScenarioError(f"{where} must be a number, got {str(value)[:40]!r}")
    try:
        x = float(value)
    except OverflowError:
        raise ScenarioError(f"{where} is too large: {str(value)[:20]}...") from None
    if not math.isfinite(x):
        raise ScenarioError(f"{where} must be finite, got {value!r}")
    return x
