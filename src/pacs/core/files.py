"""Whole files or none: writes through a temporary file and a rename.

Every output pacs writes (traces, figures, recordings, an experiment's
records and configuration) goes through :func:`atomic_path`: a fresh
temporary file beside the target, ``.NAME.PID.XXXXXXXX.SUFFIX``, renamed onto
it once complete, so that a reader never sees half a file and a failure
leaves the old one. The temporary file never outlives its run:

* an exception, ``KeyboardInterrupt`` (SIGINT) or ``SystemExit`` (the CLI's
  SIGTERM and SIGHUP) removes it on the way out;
* a process killed outright (SIGKILL, a power cut) cannot, so the next write of
  the same path removes the temporary files whose process (the ``PID`` in
  their name) no longer exists.
"""

from __future__ import annotations

import contextlib
import os
import re
import tempfile
from collections.abc import Iterator
from pathlib import Path


def _alive(pid: int) -> bool:
    """Whether process ``pid`` exists (on this machine)."""
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's: alive
        return True
    return True


def remove_stale(path: Path) -> list[Path]:
    """Remove the temporary files of ``path`` left by processes that no longer exist.

    Returns:
        The files removed.
    """
    pattern = re.compile(
        re.escape(f".{path.name}.") + r"(\d+)\.[^/]*" + re.escape(path.suffix) + "$"
    )
    gone: list[Path] = []
    try:
        names = os.listdir(path.parent)
    except OSError:
        return gone
    for name in names:
        m = pattern.fullmatch(name)
        if m is None or _alive(int(m[1])):
            continue
        stale = path.parent / name
        with contextlib.suppress(OSError):
            stale.unlink()
            gone.append(stale)
    return gone


@contextlib.contextmanager
def atomic_path(path: Path) -> Iterator[Path]:
    """A fresh temporary file beside ``path`` (``O_EXCL``), renamed onto it on success.

    The stale temporary files of ``path`` are removed first (:func:`remove_stale`).
    """
    remove_stale(path)
    fd, name = tempfile.mkstemp(
        dir=path.parent, prefix=f".{path.name}.{os.getpid()}.", suffix=path.suffix
    )
    os.fchmod(fd, 0o644)
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise


def atomic_write(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through an exclusive temporary file and a rename.

    The rename replaces a symbolic link planted at ``path`` rather than its target.
    """
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
