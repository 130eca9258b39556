"""Numba, when it is there: ``njit`` that degrades gracefully.

Without Numba, :data:`AVAILABLE` is false and ``njit`` returns the plain Python
function (domains then use their NumPy paths). Where Numba finds no writable
cache directory (a service account without a writable home, a read-only
installation), kernels are compiled in memory at every start instead, after one
warning line.
"""

from __future__ import annotations

import logging
from typing import Any

log = logging.getLogger(__name__)

try:  # pragma: no cover - exercised by the import itself
    from numba import njit as _numba_njit

    AVAILABLE = True
except ImportError:  # pragma: no cover
    AVAILABLE = False
    _numba_njit = None  # type: ignore[assignment]

#: Whether compiled kernels are cached on disk (false after the warning).
CACHING = AVAILABLE
_warned = False


def njit(**kwargs: Any) -> Any:
    """``numba.njit(**kwargs)``, without the disk cache if Numba cannot write one."""

    def wrap(f: Any) -> Any:
        global CACHING, _warned
        if _numba_njit is None:  # pragma: no cover
            return f
        if kwargs.get("cache") and CACHING:
            try:
                return _numba_njit(**kwargs)(f)
            except RuntimeError as exc:  # "cannot cache function ...: no locator available"
                CACHING = False
                if not _warned:
                    _warned = True
                    log.warning(
                        "no writable Numba cache directory (%s); compiling the planner "
                        "kernels in memory (set NUMBA_CACHE_DIR to a writable directory)",
                        str(exc).splitlines()[0],
                    )
        return _numba_njit(**{**kwargs, "cache": False})(f)

    return wrap
