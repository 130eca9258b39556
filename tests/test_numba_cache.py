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
    from pacs.domains import load_scenario
    from pacs.doors.model import prior_belief
    from pacs.doors.search import Searcher

    s = load_scenario("building-small")
    assert Searcher(s).search(s.start, prior_belief(s)).nodes > 0
    cached = {p.name.split("-")[0] for p in Path(os.environ["NUMBA_CACHE_DIR"]).rglob("*.nbi")}
    assert {"batch._batch_loop", "rules.bin_classes"} <= cached


def _dispatchers() -> dict[str, int]:
    """Every compiled kernel of both worlds and how many signatures it has compiled."""
    import importlib

    out = {}
    for name in (
        "pacs.gate.kernels",
        "pacs.doors.rules",
        "pacs.doors.tours",
        "pacs.doors.merging",
        "pacs.doors.batch",
        "pacs.doors.counting",
        "pacs.doors.bounds",
        "pacs.doors.tables",
        "pacs.doors.features",
    ):
        module = importlib.import_module(name)
        for attr, fn in vars(module).items():
            if hasattr(fn, "signatures") and hasattr(fn, "py_func"):
                out[f"{name}.{attr}"] = len(fn.signatures)
    return out


def test_the_warm_up_compiles_every_kernel_a_run_uses() -> None:
    """A first run on the measured clock paid seconds of compilation as planning time."""
    import pytest

    from pacs import PlanningConfig, load_scenario, make_domain, run_trial
    from pacs.core.jit import AVAILABLE
    from pacs.domains import warm_up

    if not AVAILABLE:
        pytest.skip("needs Numba")
    for name in ("miura-shirai", "building-small"):
        warm_up(load_scenario(name))
    before = _dispatchers()
    assert sum(before.values()) > 0
    for name in ("miura-shirai", "building-small"):
        s = load_scenario(name)
        for prune in (False, True):
            domain = make_domain(s, PlanningConfig(prune_by_bound=prune))
            for mode in ("both", "overlap"):
                run_trial(domain, mode, 3)
    after = _dispatchers()
    assert after == before, {k: (before.get(k), v) for k, v in after.items() if before.get(k) != v}
