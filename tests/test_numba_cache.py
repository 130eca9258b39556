"""The test session compiles into a fresh Numba cache (tests/conftest.py, docs/testing.md)."""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path

import conftest


def test_the_session_uses_a_fresh_numba_cache_that_subprocesses_inherit() -> None:
    import numba

    cache = os.environ["NUMBA_CACHE_DIR"]
    assert cache == os.environ[conftest._SESSION_CACHE_ENV]
    assert Path(cache).is_dir() and Path(cache).name.startswith("pacs-numba-cache-")
    assert Path(cache).resolve().is_relative_to(Path(tempfile.gettempdir()).resolve())
    numba.core.config.reload_config()
    assert numba.core.config.CACHE_DIR == cache
    code = "import os, numba; print(os.environ['NUMBA_CACHE_DIR'], numba.core.config.CACHE_DIR)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == [cache, cache]
    # one directory per run: an xdist worker reuses the one its controller created
    assert conftest._CREATED == (None if os.environ.get("PYTEST_XDIST_WORKER") else cache)


def test_compiled_kernels_are_cached_in_the_session_directory() -> None:
    from pacs.doors.model import prior_belief
    from pacs.doors.scenario import load_scenario
    from pacs.doors.search import Searcher

    s = load_scenario("building-small")
    assert Searcher(s).search(s.start, prior_belief(s)).nodes > 0
    cached = {p.name.split("-")[0] for p in Path(os.environ["NUMBA_CACHE_DIR"]).rglob("*.nbi")}
    assert {"batch._batch_loop", "kernels.bin_classes"} <= cached
