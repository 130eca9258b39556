"""Fixtures: the built-in scenario and a small one (helpers live in tests/helpers.py).

A fresh Numba cache for every test session (docs/testing.md, "Compiled kernels and
Numba's cache"). Numba's on-disk cache checks only a kernel's own source file, so a
kernel that calls a kernel of another module (``pacs.doors.merging`` →
``pacs.doors.rules``) would keep stale machine code after an edit of the callee.
The session therefore compiles into a new temporary directory, set as
``NUMBA_CACHE_DIR`` in ``os.environ`` before anything imports Numba: this file is
imported before the test modules, and the only earlier imports are pytest's plugins
(hypothesis, xdist, platformdirs), none of which imports Numba; the guard below
fails loudly should that change. Subprocesses the tests start (``pacs`` commands,
process pools, Dask workers) inherit ``os.environ`` and with it the directory.

Under pytest-xdist the controller imports this file first (its initial conftests
are loaded before it starts the workers), creates the directory and exports it;
every worker inherits the controller's environment and reuses that one directory
(``PACS_TEST_NUMBA_CACHE_DIR`` marks it as the session's), so a kernel is compiled
once per run, not once per worker (Numba's cache tolerates concurrent writers: it
writes each file under a temporary name and renames it). Only the process that
created the directory removes it, at the end of the session.
"""

from __future__ import annotations

import atexit
import os
import shutil
import sys
import tempfile

_SESSION_CACHE_ENV = "PACS_TEST_NUMBA_CACHE_DIR"


def _fresh_numba_cache() -> str | None:
    """Point ``NUMBA_CACHE_DIR`` at this session's directory; return it if created here."""
    if "numba" in sys.modules:  # pragma: no cover - a plugin imported Numba first
        raise RuntimeError("numba was imported before tests/conftest.py set NUMBA_CACHE_DIR")
    inherited = os.environ.get(_SESSION_CACHE_ENV)
    if os.environ.get("PYTEST_XDIST_WORKER") and inherited and os.path.isdir(inherited):
        os.environ["NUMBA_CACHE_DIR"] = inherited  # a worker: the controller's directory
        return None
    path = tempfile.mkdtemp(prefix="pacs-numba-cache-")
    os.environ["NUMBA_CACHE_DIR"] = os.environ[_SESSION_CACHE_ENV] = path
    return path


_CREATED = _fresh_numba_cache()
if _CREATED is not None:
    atexit.register(shutil.rmtree, _CREATED, ignore_errors=True)

import pytest  # noqa: E402

from helpers import tiny  # noqa: E402
from pacs import Scenario, load_scenario  # noqa: E402


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Under xdist, the ``slow`` tests first (stable otherwise; every worker sorts alike).

    The building model's refit alone takes about half the suite's CPU time: started
    first, it runs on one worker while the others share the rest (``--dist worksteal``).
    """
    if os.environ.get("PYTEST_XDIST_WORKER"):
        items.sort(key=lambda item: item.get_closest_marker("slow") is None)


def pytest_unconfigure(config: pytest.Config) -> None:
    """Remove the session's Numba cache (workers leave the controller's alone)."""
    if _CREATED is not None:
        shutil.rmtree(_CREATED, ignore_errors=True)


@pytest.fixture
def base() -> Scenario:
    scenario: Scenario = load_scenario("miura-shirai")
    return scenario


@pytest.fixture
def small() -> Scenario:
    return tiny(grid_spacing=50.0)
