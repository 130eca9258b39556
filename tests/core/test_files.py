"""Whole files or none: a temporary output file never outlives its run."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from pacs.core.files import atomic_path, atomic_write, remove_stale
from pacs.core.stops import Stopped


def _temps(d: Path) -> list[str]:
    return sorted(p.name for p in d.iterdir() if p.name.startswith("."))


@pytest.mark.parametrize("exc", [RuntimeError("disk"), KeyboardInterrupt(), Stopped(15)])
def test_a_write_that_fails_or_is_stopped_leaves_the_old_file_and_no_temporary(
    tmp_path: Path, exc: BaseException
) -> None:
    out = tmp_path / "r.jsonl"
    out.write_text("old")
    with pytest.raises(type(exc)), atomic_path(out) as tmp:
        tmp.write_text("half")
        raise exc
    assert out.read_text() == "old" and _temps(tmp_path) == []


def _dead_pid() -> int:
    proc = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], check=True,
                          capture_output=True, text=True)  # fmt: skip
    return int(proc.stdout)


def test_the_next_write_removes_a_temporary_left_by_a_killed_process(tmp_path: Path) -> None:
    out = tmp_path / "x.mcap"
    dead = tmp_path / f".x.mcap.{_dead_pid()}.abcd1234.mcap"
    alive = tmp_path / f".x.mcap.{os.getppid()}.efgh5678.mcap"  # a process that runs
    other = tmp_path / f".y.mcap.{_dead_pid()}.abcd1234.mcap"  # another file's
    for p in (dead, alive, other):
        p.write_bytes(b"partial")
    atomic_write(out, b"whole")
    assert out.read_bytes() == b"whole"
    assert not dead.exists() and alive.exists() and other.exists()
    assert remove_stale(out) == []


def test_sigterm_while_writing_removes_the_temporary(tmp_path: Path) -> None:
    """The CLI's SIGTERM is an exception (pacs.core.stops): the write's finally runs."""
    code = (
        "import os, signal, sys\n"
        "from pathlib import Path\n"
        "from pacs.core.files import atomic_path\n"
        "from pacs.core.stops import Stopped, stop_on_signals\n"
        "try:\n"
        "    with stop_on_signals(), atomic_path(Path(sys.argv[1])) as tmp:\n"
        "        tmp.write_text('half')\n"
        "        os.kill(os.getpid(), signal.SIGTERM)\n"
        "        signal.pause()\n"
        "except Stopped as s:\n"
        "    raise SystemExit(s.exit_status)\n"
    )
    proc = subprocess.run([sys.executable, "-c", code, str(tmp_path / "t.png")], timeout=60)
    assert proc.returncode == 128 + signal.SIGTERM
    assert list(tmp_path.iterdir()) == []
